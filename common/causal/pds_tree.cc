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
    }
  }
  // set(pds_nodes) - root: the tree's nodes in the order they were added, as a Python set.
  PySet members;
  for (size_t i = 1; i < nodes_.size(); ++i) members.Add(nodes_[i].origin);
  members.Discard(root);
  members_ = members.Elements();
  for (size_t i = 1; i < nodes_.size(); ++i) {
    int& d = min_depth_[nodes_[i].origin];
    if (d < 0 || nodes_[i].depth < d) d = nodes_[i].depth;
  }
  // Root-path bitsets: a child's path is its parent's plus its own origin.
  words_ = (n + 63) / 64;
  occurrences_.resize(n);
  path_bits_.assign(nodes_.size() * words_, 0);
  for (size_t t = 0; t < nodes_.size(); ++t) {
    for (int child : nodes_[t].children) {
      std::copy_n(&path_bits_[t * words_], words_, &path_bits_[child * words_]);
      const int origin = nodes_[child].origin;
      path_bits_[child * words_ + origin / 64] |= std::uint64_t{1} << (origin % 64);
      occurrences_[origin].push_back(child);
    }
  }
}

bool PdsTree::PathWithin(int tree_node, const std::uint64_t* subset_bits) const {
  const std::uint64_t* path = &path_bits_[tree_node * words_];
  for (int w = 0; w < words_; ++w) {
    if ((path[w] & ~subset_bits[w]) != 0) return false;
  }
  return true;
}

bool PdsTree::IsLegalConditioningSet(const std::vector<int>& subset) const {
  // A node of the subset is reachable through subset nodes when one of its tree positions has a
  // root path made of subset nodes only (the reference's recursive is_reachable, as bitsets).
  std::vector<std::uint64_t> bits(words_, 0);
  for (int v : subset) bits[v / 64] |= std::uint64_t{1} << (v % 64);
  for (int v : subset) {
    bool reachable = false;
    for (int t : occurrences_[v]) {
      if (PathWithin(t, bits.data())) {
        reachable = true;
        break;
      }
    }
    if (!reachable) return false;
  }
  return true;
}

std::vector<PdsTree::Subset> PdsTree::LegalSubsets(int size) const {
  return LegalSubsets(size, std::vector<bool>(num_graph_nodes_, true));
}

std::vector<PdsTree::Subset> PdsTree::LegalSubsets(int size, const std::vector<bool>& allowed) const {
  std::vector<int> pool;
  for (int v : members_) {
    if (allowed[v]) pool.push_back(v);
  }
  std::vector<Subset> out;
  std::vector<std::uint64_t> bits(words_, 0);
  ForEachCombination(pool, size, [&](const std::vector<int>& combination) {
    std::fill(bits.begin(), bits.end(), 0);
    for (int v : combination) bits[v / 64] |= std::uint64_t{1} << (v % 64);
    for (int v : combination) {
      bool reachable = false;
      for (int t : occurrences_[v]) {
        if (PathWithin(t, bits.data())) {
          reachable = true;
          break;
        }
      }
      if (!reachable) return;
    }
    int sum = 0;
    for (int v : combination) sum += min_depth_[v];
    out.push_back({combination, sum});
  });
  return out;
}

std::vector<CandidateSet> IcdSepCandidates(const Pag& pag, int x, int y, int r) {
  const PdsTree tree_x(pag, x, r);
  const PdsTree tree_y(pag, y, r);
  std::vector<CandidateSet> out;
  if (static_cast<int>(tree_x.members().size()) < r && static_cast<int>(tree_y.members().size()) < r) {
    return out;
  }
  // The reference filters the legal sets afterwards (no x or y, every node a possible ancestor of x
  // or y); restricting the combinations to allowed nodes first keeps the same sets in the same order.
  const std::vector<bool> ancestor_of_x = PossibleAncestors(pag, x);
  const std::vector<bool> ancestor_of_y = PossibleAncestors(pag, y);
  std::vector<bool> allowed(pag.num_nodes());
  for (int v = 0; v < pag.num_nodes(); ++v) {
    allowed[v] = v != x && v != y && (ancestor_of_x[v] || ancestor_of_y[v]);
  }
  for (const PdsTree* tree : {&tree_x, &tree_y}) {
    for (const PdsTree::Subset& subset : tree->LegalSubsets(r, allowed)) {
      // The reference keeps set(combination) and tests tuple() of it: that set's order.
      out.push_back({PySet::FromSequence(subset.nodes).Elements(), subset.distance_sum});
    }
  }
  std::stable_sort(out.begin(), out.end(), [](const CandidateSet& a, const CandidateSet& b) {
    return a.distance_sum < b.distance_sum;
  });
  return out;
}

std::vector<int> FirstOrderCandidates(const Pag& pag, int x, int y) {
  // find_adjacent_nodes(x) - {y}, then find_adjacent_nodes(y) - {x}, first occurrences.
  std::vector<int> out;
  std::vector<char> seen(pag.num_nodes(), 0);
  for (int end : {x, y}) {
    const int other = end == x ? y : x;
    pag.AdjacentSet(end).Without({other}).ForEach([&](int z) {
      if (seen[z]) return;
      seen[z] = 1;
      out.push_back(z);
    });
  }
  return out;
}

}  // namespace avdrl::causal
