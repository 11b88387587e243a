#include "common/causal/pag.h"

#include <cstdio>
#include <cstdlib>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace avdrl::causal {
namespace {

// Fails fast on a broken precondition in every build type: these are programming errors.
void Require(bool condition, const char* what) {
  if (!condition) {
    std::fprintf(stderr, "avdrl::causal::Pag precondition failed: %s\n", what);
    std::abort();
  }
}

}  // namespace

Pag::Pag(int num_nodes) : n_(num_nodes) {
  Require(num_nodes >= 0, "num_nodes >= 0");
  marks_.assign(static_cast<size_t>(n_) * n_, Mark::kNone);
  for (int v = 0; v < n_; ++v) nodes_set_.Add(v);
  mark_sets_.resize(static_cast<size_t>(n_) * 3);
}

Pag Pag::Complete(int num_nodes, Mark mark) {
  Require(mark != Mark::kNone, "mark != kNone");
  Pag pag(num_nodes);
  for (int u = 0; u < num_nodes; ++u) {
    for (int v = 0; v < num_nodes; ++v) {
      if (u != v) pag.marks_[pag.Index(u, v)] = mark;
    }
  }
  pag.nodes_set_.ForEach(
      [&](int v) { pag.MutableMarkSet(v, mark) = pag.nodes_set_.Without({v}); });
  return pag;
}

absl::StatusOr<Pag> Pag::FromAdjacencyMatrix(const Eigen::MatrixXi& matrix) {
  if (matrix.rows() != matrix.cols()) {
    return absl::InvalidArgumentError(absl::StrCat("PAG matrix is ", matrix.rows(), " x ",
                                                   matrix.cols(), ", not square"));
  }
  const int n = static_cast<int>(matrix.rows());
  Pag pag(n);
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const int code = matrix(i, j);
      if (code < 0 || code > 3) {
        return absl::InvalidArgumentError(
            absl::StrCat("PAG matrix entry (", i, ", ", j, ") = ", code, " is not a mark code 0..3"));
      }
      if (i == j && code != 0) {
        return absl::InvalidArgumentError(absl::StrCat("PAG matrix diagonal (", i, ", ", i,
                                                       ") = ", code, ", expected 0"));
      }
      if ((code == 0) != (matrix(j, i) == 0)) {
        return absl::InvalidArgumentError(absl::StrCat("PAG matrix has a half edge between ", i,
                                                       " and ", j));
      }
      pag.marks_[pag.Index(i, j)] = static_cast<Mark>(code);
      if (code != 0) pag.MutableMarkSet(j, static_cast<Mark>(code)).Add(i);
    }
  }
  return pag;
}

void Pag::AddEdge(int u, int v, Mark at_u, Mark at_v) {
  Require(u != v && !Adjacent(u, v), "AddEdge on distinct, non-adjacent nodes");
  Require(at_u != Mark::kNone && at_v != Mark::kNone, "AddEdge marks are not kNone");
  marks_[Index(v, u)] = at_u;
  marks_[Index(u, v)] = at_v;
  MutableMarkSet(u, at_u).Add(v);
  MutableMarkSet(v, at_v).Add(u);
}

void Pag::DiscardFromMarkSets(int v, int u) {
  // u is in at most one of v's sets; a discard from the others changes nothing.
  const Mark m = marks_[Index(u, v)];
  if (m != Mark::kNone) MutableMarkSet(v, m).Discard(u);
}

void Pag::RemoveEdge(int u, int v) {
  DiscardFromMarkSets(u, v);
  DiscardFromMarkSets(v, u);
  marks_[Index(u, v)] = Mark::kNone;
  marks_[Index(v, u)] = Mark::kNone;
}

void Pag::SetMark(int u, int v, Mark at_v) {
  Require(Adjacent(u, v), "SetMark on an existing edge");
  Require(at_v != Mark::kNone, "SetMark mark is not kNone");
  DiscardFromMarkSets(v, u);
  marks_[Index(u, v)] = at_v;
  MutableMarkSet(v, at_v).Add(u);
}

void Pag::ResetMarks(Mark mark) {
  Require(mark != Mark::kNone, "ResetMarks mark is not kNone");
  for (int x = 0; x < n_; ++x) {
    for (int y = x + 1; y < n_; ++y) {
      if (!Adjacent(x, y)) continue;
      SetMark(x, y, mark);
      SetMark(y, x, mark);
    }
  }
}

PySet Pag::AdjacentSet(int v) const {
  PySet out;
  for (Mark m : kReferenceMarkOrder) out.Update(MarkSet(v, m));
  return out;
}

std::vector<int> Pag::Neighbors(int v) const {
  std::vector<int> out;
  for (int u = 0; u < n_; ++u) {
    if (marks_[Index(u, v)] != Mark::kNone) out.push_back(u);
  }
  return out;
}

std::vector<int> Pag::NodesWithMarkAt(int v, Mark mark) const {
  std::vector<int> out;
  for (int u = 0; u < n_; ++u) {
    if (marks_[Index(u, v)] == mark && mark != Mark::kNone) out.push_back(u);
  }
  return out;
}

int Pag::NumEdges() const {
  int count = 0;
  for (int u = 0; u < n_; ++u) {
    for (int v = u + 1; v < n_; ++v) count += Adjacent(u, v) ? 1 : 0;
  }
  return count;
}

Eigen::MatrixXi Pag::AdjacencyMatrix() const {
  Eigen::MatrixXi m(n_, n_);
  for (int i = 0; i < n_; ++i) {
    for (int j = 0; j < n_; ++j) m(i, j) = static_cast<int>(marks_[Index(i, j)]);
  }
  return m;
}

}  // namespace avdrl::causal
