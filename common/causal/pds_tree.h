// PDS-trees and ICD-Sep conditioning-set candidates (Rohekar et al., NeurIPS 2021), as
// IntelLabs/causality-lab builds them.
//
// A PDS-tree rooted at x holds the nodes reachable from x over possible-d-separating paths of at most
// `max_depth` edges. It is built breadth-first over the PAG's skeleton, and each skeleton edge is
// used at most once (the reference's edge-consuming search), so a node may appear at several tree
// positions and a rare Possible-D-Sep node can be missed; this is reproduced on purpose.
#ifndef AVDRL_COMMON_CAUSAL_PDS_TREE_H_
#define AVDRL_COMMON_CAUSAL_PDS_TREE_H_

#include <cstdint>
#include <vector>

#include "common/causal/pag.h"
#include "common/causal/py_set.h"

namespace avdrl::causal {

class PdsTree {
 public:
  // Builds the tree of `pag` rooted at `root`; nodes at depth `max_depth` are not expanded.
  // REQUIRES: 0 <= root < pag.num_nodes(), max_depth >= 1.
  PdsTree(const Pag& pag, int root, int max_depth);

  // The graph nodes in the tree other than the root, in the reference's order: the Python set
  // built from the nodes in the order the breadth-first search added them.
  const std::vector<int>& members() const { return members_; }

  // The smallest depth at which `node` occurs (root = 0), or -1 when it does not occur.
  int MinimalDepth(int node) const { return min_depth_[node]; }

  // ICD-Sep condition 2(b): every node of `subset` is reachable from the root through tree nodes
  // whose graph nodes all lie in `subset`.
  bool IsLegalConditioningSet(const std::vector<int>& subset) const;

  struct Subset {
    std::vector<int> nodes;  // in members() order
    int distance_sum;        // sum of MinimalDepth over nodes
  };

  // Every legal `size`-combination of members(), in lexicographic order of positions in members()
  // (itertools.combinations).
  std::vector<Subset> LegalSubsets(int size) const;

  // The same restricted to members with allowed[node] true (the order of the survivors is the
  // same as in LegalSubsets). REQUIRES: allowed.size() == number of graph nodes.
  std::vector<Subset> LegalSubsets(int size, const std::vector<bool>& allowed) const;

 private:
  struct TreeNode {
    int origin;                 // graph node
    int depth;                  // root = 0
    std::vector<int> children;  // indices into nodes_, in insertion order
  };

  // True when the tree node's path from the root (root excluded) uses only nodes of `subset_bits`.
  bool PathWithin(int tree_node, const std::uint64_t* subset_bits) const;

  int num_graph_nodes_;
  int words_;                    // 64-bit words of a node bitset
  std::vector<TreeNode> nodes_;  // nodes_[0] is the root
  std::vector<int> members_;
  std::vector<int> min_depth_;                  // per graph node, -1 when absent
  std::vector<std::vector<int>> occurrences_;   // per graph node, its tree nodes
  std::vector<std::uint64_t> path_bits_;        // (tree nodes x words_): origins on the root path
};

// A candidate conditioning set for one edge and its sum of minimal PDS-tree depths.
struct CandidateSet {
  std::vector<int> nodes;  // in the order the reference passes them to the CI test
  int distance_sum;
};

// ICD-Sep(x, y | r) u ICD-Sep(y, x | r): the legal r-subsets of x's depth-r PDS-tree followed by
// those of y's, without sets containing x or y, without sets with a node that is a possible ancestor
// of neither x nor y, stably sorted by distance_sum. Duplicates from the two trees are kept.
// REQUIRES: x != y, r >= 2.
std::vector<CandidateSet> IcdSepCandidates(const Pag& pag, int x, int y, int r);

// The r = 1 candidates: the neighbours of x other than y, then those of y other than x, each kept at
// its first occurrence (no possible-ancestor filter, as in the reference), in Python's set order.
std::vector<int> FirstOrderCandidates(const Pag& pag, int x, int y);

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_PDS_TREE_H_
