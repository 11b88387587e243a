#include "common/causal/pds_tree.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <deque>

#include "common/causal/orientation.h"

namespace avdrl::causal {
namespace {

// Calls fn(combination) for every `size`-combination of `items` in lexicographic order.
template <typename Fn>
void ForEachCombination(const std::vector<int>& items, int size, Fn&& fn) {
  const int n = static_cast<int>(items.size());
  if (size > n || size < 0) return;
  std::vector<int> index(size);
  for (int i = 0; i < size; ++i) index[i] = i;
  std::vector<int> combination(size);
  while (true) {
    for (int i = 0; i < size; ++i) combination[i] = items[index[i]];
    fn(combination);
    int i = size - 1;
    while (i >= 0 && index[i] == n - size + i) --i;
    if (i < 0) return;
    ++index[i];
    for (int j = i + 1; j < size; ++j) index[j] = index[j - 1] + 1;
  }
}

}  // namespace

PdsTree::PdsTree(const Pag& pag, int root, int max_depth)
    : num_graph_nodes_(pag.num_nodes()), min_depth_(pag.num_nodes(), -1) {
  if (root < 0 || root >= num_graph_nodes_ || max_depth < 1) {
    std::fprintf(stderr, "PdsTree: bad root %d or max_depth %d\n", root, max_depth);
    std::abort();
  }
  const int n = num_graph_nodes_;
  // The skeleton whose edges the search consumes.
  std::vector<char> skeleton(static_cast<size_t>(n) * n, 0);
  for (int u = 0; u < n; ++u) {
    for (int v = 0; v < n; ++v) skeleton[u * n + v] = pag.Adjacent(u, v) ? 1 : 0;
  }
  auto remove = [&](int u, int v) { skeleton[u * n + v] = skeleton[v * n + u] = 0; };
  std::vector<char> member(n, 0);

  struct Item {
    int previous;  // graph node before `tree_node` on the path
    int tree_node;
  };
  std::deque<Item> queue;
  nodes_.push_back({root, 0, {}});
  for (int v = 0; v < n; ++v) {
    if (!skeleton[root * n + v]) continue;
    nodes_.push_back({v, 1, {}});
    const int index = static_cast<int>(nodes_.size()) - 1;
    nodes_[0].children.push_back(index);
    queue.push_back({root, index});
    member[v] = 1;
  }
  for (int v = 0; v < n; ++v) {
    if (skeleton[root * n + v]) remove(root, v);
  }
  while (!queue.empty()) {
    const Item item = queue.front();
    queue.pop_front();
    const int depth = nodes_[item.tree_node].depth;
    if (depth >= max_depth) continue;
    const int v = nodes_[item.tree_node].origin;
    std::vector<int> neighbors;
    for (int w = 0; w < n; ++w) {
      if (skeleton[v * n + w]) neighbors.push_back(w);
    }
    for (int w : neighbors) {
      if (!IsPossibleCollider(pag, item.previous, v, w)) continue;
      remove(v, w);
      nodes_.push_back({w, depth + 1, {}});
      const int index = static_cast<int>(nodes_.size()) - 1;
      nodes_[item.tree_node].children.push_back(index);
      queue.push_back({v, index});
      member[w] = 1;
    }
  }
  member[root] = 0;
  for (int v = 0; v < n; ++v) {
    if (member[v]) members_.push_back(v);
  }
  // Breadth-first insertion means the first occurrence of a node has its minimal depth.
  for (size_t i = 1; i < nodes_.size(); ++i) {
    int& d = min_depth_[nodes_[i].origin];
    if (d < 0 || nodes_[i].depth < d) d = nodes_[i].depth;
  }
}

bool PdsTree::IsLegalConditioningSet(const std::vector<int>& subset) const {
  if (subset.empty()) return true;
  std::vector<char> in_subset(num_graph_nodes_, 0);
  for (int v : subset) in_subset[v] = 1;
  std::vector<char> reached(num_graph_nodes_, 0);
  // Walk the tree through nodes of the subset only; every subset node met on the way is reachable.
  std::vector<int> stack{0};
  while (!stack.empty()) {
    const int t = stack.back();
    stack.pop_back();
    for (int child : nodes_[t].children) {
      const int origin = nodes_[child].origin;
      if (!in_subset[origin]) continue;
      reached[origin] = 1;
      stack.push_back(child);
    }
  }
  for (int v : subset) {
    if (!reached[v]) return false;
  }
  return true;
}

std::vector<PdsTree::Subset> PdsTree::LegalSubsets(int size) const {
  std::vector<Subset> out;
  ForEachCombination(members_, size, [&](const std::vector<int>& combination) {
    if (!IsLegalConditioningSet(combination)) return;
    int sum = 0;
    for (int v : combination) sum += min_depth_[v];
    out.push_back({combination, sum});
  });
  return out;
}

std::vector<CandidateSet> IcdSepCandidates(const Pag& pag, int x, int y, int r) {
  const PdsTree tree_x(pag, x, r);
  const PdsTree tree_y(pag, y, r);
  std::vector<PdsTree::Subset> all = tree_x.LegalSubsets(r);
  std::vector<PdsTree::Subset> from_y = tree_y.LegalSubsets(r);
  all.insert(all.end(), std::make_move_iterator(from_y.begin()),
             std::make_move_iterator(from_y.end()));

  std::vector<bool> ancestor_of_x;
  std::vector<bool> ancestor_of_y;
  std::vector<CandidateSet> out;
  for (PdsTree::Subset& subset : all) {
    const auto& nodes = subset.nodes;
    if (std::find(nodes.begin(), nodes.end(), x) != nodes.end() ||
        std::find(nodes.begin(), nodes.end(), y) != nodes.end()) {
      continue;
    }
    if (ancestor_of_x.empty()) {
      ancestor_of_x = PossibleAncestors(pag, x);
      ancestor_of_y = PossibleAncestors(pag, y);
    }
    bool all_ancestors = true;
    for (int z : nodes) all_ancestors = all_ancestors && (ancestor_of_x[z] || ancestor_of_y[z]);
    if (!all_ancestors) continue;
    out.push_back({std::move(subset.nodes), subset.distance_sum});
  }
  std::stable_sort(out.begin(), out.end(), [](const CandidateSet& a, const CandidateSet& b) {
    return a.distance_sum < b.distance_sum;
  });
  return out;
}

std::vector<int> FirstOrderCandidates(const Pag& pag, int x, int y) {
  std::vector<int> out;
  std::vector<char> seen(pag.num_nodes(), 0);
  for (int end : {x, y}) {
    const int other = end == x ? y : x;
    for (int z : pag.Neighbors(end)) {
      if (z == other || seen[z]) continue;
      seen[z] = 1;
      out.push_back(z);
    }
  }
  return out;
}

}  // namespace avdrl::causal
