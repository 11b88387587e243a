// Separating sets: for each unordered pair of nodes, the conditioning set that removed its edge.
//
// Every pair starts with the empty set. Storing a set overwrites the previous one. A pair whose edge
// was never removed keeps the empty set; the orientation rules only look at non-adjacent pairs.
// Sets are stored sorted ascending.
#ifndef AVDRL_COMMON_CAUSAL_SEPSET_H_
#define AVDRL_COMMON_CAUSAL_SEPSET_H_

#include <algorithm>
#include <vector>

namespace avdrl::causal {

class SeparationSets {
 public:
  // REQUIRES: num_nodes >= 0.
  explicit SeparationSets(int num_nodes)
      : n_(num_nodes), sets_(static_cast<size_t>(num_nodes) * num_nodes) {}

  int num_nodes() const { return n_; }

  // REQUIRES: 0 <= u, v < num_nodes(), u != v.
  const std::vector<int>& Get(int u, int v) const { return sets_[Index(u, v)]; }

  void Set(int u, int v, std::vector<int> nodes) {
    std::sort(nodes.begin(), nodes.end());
    sets_[Index(u, v)] = std::move(nodes);
  }

  bool Contains(int u, int v, int node) const {
    const std::vector<int>& s = Get(u, v);
    return std::binary_search(s.begin(), s.end(), node);
  }

 private:
  int Index(int u, int v) const { return u < v ? u * n_ + v : v * n_ + u; }

  int n_;
  std::vector<std::vector<int>> sets_;  // (n x n), only the upper triangle is used
};

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_SEPSET_H_
