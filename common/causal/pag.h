// Partial ancestral graphs (PAGs): a mixed graph that stores the mark at each end of every edge.
//
// A PAG over nodes 0..n-1 has at most one edge between two nodes, and each edge carries one mark at
// each end: a circle (undetermined), an arrowhead or a tail. The six edge types are o-o, o--, o->,
// -->, <-> and ---. The adjacency-matrix export follows R pcalg's `amat.pag` convention, which is
// also causality-lab's `PAG.get_adj_mat()`: M(i, j) is the mark at node j on the edge i-j, with
// 0 = no edge, 1 = circle, 2 = arrowhead, 3 = tail. So M(i, j) = 2 and M(j, i) = 3 is i --> j.
//
// Besides the marks, a Pag keeps causality-lab's own storage of them (`MixedGraph._graph`): for every
// node v and mark m the Python set of nodes u whose edge u-v has mark m at v, as a PySet that sees
// the same additions and removals as the reference's set does. Iterating those sets (MarkSet,
// AdjacentSet, nodes_set) gives the order in which causality-lab visits nodes, which the orientation
// rules and ICD follow to reproduce its results exactly on graphs of any size. Every mutation below
// is one of the reference's graph operations, with the same effect on those sets.
//
// Thread safety: a const Pag may be read from several threads; mutation needs external locking.
#ifndef AVDRL_COMMON_CAUSAL_PAG_H_
#define AVDRL_COMMON_CAUSAL_PAG_H_

#include <cstdint>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "common/causal/py_set.h"

namespace avdrl::causal {

// The mark at one end of an edge. The numeric values are the adjacency-matrix codes.
enum class Mark : std::uint8_t {
  kNone = 0,    // no edge
  kCircle = 1,  // o: undetermined
  kArrow = 2,   // >: arrowhead (this end is not an ancestor of the other end)
  kTail = 3,    // -: tail (this end is an ancestor of the other end)
};

// The order in which causality-lab's `MixedGraph.edge_mark_types` (a Python set of the strings
// 'o--', '<--', '---') iterates when Python's string hash seed is 0 (PYTHONHASHSEED=0): circle,
// tail, arrowhead. It is the order in which `find_adjacent_nodes` collects a node's neighbours, and
// the only order in the reference that depends on the hash seed; other seeds give other orders (and
// sometimes other answers). To compare with the reference run under another seed, build with
// -DAVDRL_CAUSAL_MARK_ORDER=<that seed's order>, e.g. "Mark::kArrow,Mark::kTail,Mark::kCircle" for
// PYTHONHASHSEED=3 (print list(set(['o--', '<--', '---'])) under the seed to see its order).
#ifndef AVDRL_CAUSAL_MARK_ORDER
#define AVDRL_CAUSAL_MARK_ORDER Mark::kCircle, Mark::kTail, Mark::kArrow
#endif
inline constexpr Mark kReferenceMarkOrder[3] = {AVDRL_CAUSAL_MARK_ORDER};

class Pag {
 public:
  // A graph with `num_nodes` nodes and no edges (`PAG(set(range(num_nodes)))`).
  // REQUIRES: num_nodes >= 0.
  explicit Pag(int num_nodes);

  // The complete graph with `mark` at both ends of every edge (`create_complete_graph`: each node's
  // set for `mark` is nodes_set - {node}). REQUIRES: mark != kNone.
  static Pag Complete(int num_nodes, Mark mark);

  // Builds a PAG from the M(i, j) = mark-at-j encoding (as `init_from_adj_mat`). InvalidArgument if
  // the matrix is not square, holds a code outside 0..3, has a non-zero diagonal, or has an edge
  // with a mark at only one end.
  static absl::StatusOr<Pag> FromAdjacencyMatrix(const Eigen::MatrixXi& matrix);

  int num_nodes() const { return n_; }

  // REQUIRES (all node arguments below): 0 <= node < num_nodes().
  bool Adjacent(int u, int v) const { return marks_[Index(u, v)] != Mark::kNone; }

  // The mark at v on the edge u-v, or kNone when u and v are not adjacent.
  Mark MarkAt(int u, int v) const { return marks_[Index(u, v)]; }

  // True when u-v exists with `at_u` at u and `at_v` at v.
  bool IsEdge(int u, int v, Mark at_u, Mark at_v) const {
    return MarkAt(v, u) == at_u && MarkAt(u, v) == at_v;
  }

  // u --> v: a tail at u and an arrowhead at v.
  bool IsParent(int u, int v) const { return IsEdge(u, v, Mark::kTail, Mark::kArrow); }

  // u is a possible parent of v: adjacent, no arrowhead at u and no tail at v.
  bool IsPossibleParent(int u, int v) const {
    return u != v && Adjacent(u, v) && MarkAt(v, u) != Mark::kArrow && MarkAt(u, v) != Mark::kTail;
  }

  // `add_edge`. REQUIRES: u != v, not Adjacent(u, v), neither mark kNone.
  void AddEdge(int u, int v, Mark at_u, Mark at_v);

  // Removes u-v if it exists (`delete_edge`).
  void RemoveEdge(int u, int v);

  // Sets the mark at v on the existing edge u-v (`replace_edge_mark(u, v, mark)`: u leaves v's set
  // of its old mark and joins v's set of the new one, even when the mark does not change, which
  // can move it within that set's table). REQUIRES: Adjacent(u, v), mark != kNone.
  void SetMark(int u, int v, Mark at_v);

  // Every existing edge gets `mark` at both ends (`reset_orientations`: the pairs i < j in order).
  // REQUIRES: mark != kNone.
  void ResetMarks(Mark mark);

  // Nodes adjacent to v, ascending.
  std::vector<int> Neighbors(int v) const;

  // Nodes u adjacent to v whose edge u-v has `mark` at v, ascending.
  std::vector<int> NodesWithMarkAt(int v, Mark mark) const;

  // --- causality-lab's sets, in its iteration order ---------------------------------------------
  // The node set, {0, ..., n - 1} (ascending).
  const PySet& nodes_set() const { return nodes_set_; }
  // `_graph[v][mark]`: the nodes u whose edge u-v has `mark` at v. REQUIRES: mark != kNone.
  const PySet& MarkSet(int v, Mark mark) const { return mark_sets_[SetIndex(v, mark)]; }
  // `find_adjacent_nodes(v)`: the union of v's three mark sets, built in kReferenceMarkOrder.
  PySet AdjacentSet(int v) const;

  int NumEdges() const;

  // M(i, j) = code of the mark at j on i-j (num_nodes x num_nodes).
  Eigen::MatrixXi AdjacencyMatrix() const;

  // Same nodes and marks (the set layouts are not compared).
  bool operator==(const Pag& other) const { return n_ == other.n_ && marks_ == other.marks_; }

 private:
  int Index(int u, int v) const { return u * n_ + v; }
  static int SetIndex(int v, Mark mark) { return v * 3 + static_cast<int>(mark) - 1; }
  PySet& MutableMarkSet(int v, Mark mark) { return mark_sets_[SetIndex(v, mark)]; }
  // v's sets lose u (the discards of `replace_edge_mark` and `delete_edge`).
  void DiscardFromMarkSets(int v, int u);

  int n_;
  std::vector<Mark> marks_;  // (n x n) row-major: marks_[u * n + v] = mark at v on u-v
  PySet nodes_set_;
  std::vector<PySet> mark_sets_;  // (n x 3): node v, mark code - 1
};

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_PAG_H_
