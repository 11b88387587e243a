#include "common/causal/dsep_oracle.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

namespace avdrl::causal {
namespace {

void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "avdrl::causal::Dag precondition failed: %s\n", what);
    std::abort();
  }
}

}  // namespace

Dag::Dag(int num_nodes, const std::vector<std::pair<int, int>>& edges)
    : n_(num_nodes), parents_(num_nodes) {
  Require(num_nodes >= 1, "num_nodes >= 1");
  for (const auto& [parent, child] : edges) {
    Require(parent >= 0 && child >= 0 && parent < n_ && child < n_ && parent != child,
            "valid, distinct edge ids");
    parents_[child].push_back(parent);
  }
  for (auto& p : parents_) {
    std::sort(p.begin(), p.end());
    p.erase(std::unique(p.begin(), p.end()), p.end());
  }
  // Kahn's algorithm: every node must be removable for the graph to be acyclic.
  std::vector<int> indegree(n_, 0);
  std::vector<std::vector<int>> children(n_);
  for (int v = 0; v < n_; ++v) {
    indegree[v] = static_cast<int>(parents_[v].size());
    for (int p : parents_[v]) children[p].push_back(v);
  }
  std::vector<int> ready;
  for (int v = 0; v < n_; ++v) {
    if (indegree[v] == 0) ready.push_back(v);
  }
  int removed = 0;
  while (!ready.empty()) {
    const int v = ready.back();
    ready.pop_back();
    ++removed;
    for (int c : children[v]) {
      if (--indegree[c] == 0) ready.push_back(c);
    }
  }
  Require(removed == n_, "the DAG is acyclic");
}

bool Dag::DSeparated(int x, int y, absl::Span<const int> z) const {
  // 1. The ancestral set of {x, y} u z.
  std::vector<char> ancestral(n_, 0);
  std::vector<int> stack{x, y};
  stack.insert(stack.end(), z.begin(), z.end());
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    if (ancestral[v]) continue;
    ancestral[v] = 1;
    for (int p : parents_[v]) stack.push_back(p);
  }
  // 2. Moralise it: parent-child edges and edges between parents of a common child.
  std::vector<std::vector<int>> moral(n_);
  for (int v = 0; v < n_; ++v) {
    if (!ancestral[v]) continue;
    const std::vector<int>& ps = parents_[v];
    for (size_t i = 0; i < ps.size(); ++i) {
      moral[ps[i]].push_back(v);
      moral[v].push_back(ps[i]);
      for (size_t j = i + 1; j < ps.size(); ++j) {
        moral[ps[i]].push_back(ps[j]);
        moral[ps[j]].push_back(ps[i]);
      }
    }
  }
  // 3. x and y are separated when every path between them passes through z.
  std::vector<char> blocked(n_, 0);
  for (int v : z) blocked[v] = 1;
  std::vector<char> seen(n_, 0);
  stack.assign(1, x);
  seen[x] = 1;
  while (!stack.empty()) {
    const int v = stack.back();
    stack.pop_back();
    if (v == y) return false;
    for (int w : moral[v]) {
      if (seen[w] || blocked[w]) continue;
      seen[w] = 1;
      stack.push_back(w);
    }
  }
  return true;
}

}  // namespace avdrl::causal
