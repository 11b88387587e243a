#include "common/causal/ts_icd.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>

#include "common/causal/orientation.h"
#include "common/causal/pds_tree.h"

namespace avdrl::causal {

TsIcdLearner::TsIcdLearner(int num_vars, int window, CiTest* ci, TsIcdOptions options)
    : options_(options),
      ci_(ci),
      d_(num_vars),
      window_(window),
      pag_(num_vars * window),
      fixed_(Pag::Complete(num_vars * window, Mark::kCircle)),
      sepsets_(num_vars * window) {
  if (ci == nullptr || num_vars < 1 || window < 2 || num_vars * window > ci->num_vars()) {
    std::fprintf(stderr, "TsIcdLearner: bad num_vars %d, window %d or CI test\n", num_vars, window);
    std::abort();
  }
  const int n = d_ * window_;
  // The reference's initial_pag: complete o-o, then past o-> future.
  for (int u = 0; u < n; ++u) {
    for (int v = 0; v < n; ++v) {
      if (u != v && Lag(u) > Lag(v)) fixed_.SetMark(u, v, Mark::kArrow);
    }
  }
  // Its learner graph is emptied and the initial edges are added pair by pair (i < j in order).
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) pag_.AddEdge(i, j, fixed_.MarkAt(j, i), fixed_.MarkAt(i, j));
  }
  for (int p = 0; p < d_; ++p) {
    for (int q = d_; q < n; ++q) cross_lag_pairs_.emplace_back(p, q);
  }
  for (int i = 0; i < d_; ++i) {
    for (int j = i + 1; j < d_; ++j) contemporaneous_pairs_.emplace_back(i, j);
  }
}

absl::StatusOr<bool> TsIcdLearner::TestAndRemove(int p, int q, const std::vector<int>& z) {
  absl::StatusOr<bool> independent = ci_->IsIndependent(p, q, z);
  if (!independent.ok() || !*independent) return independent;
  pag_.RemoveEdge(p, q);
  sepsets_.Set(p, q, z);
  if (!options_.homology) return true;
  const int lag_q = Lag(q);
  int oldest = lag_q;
  for (int v : z) oldest = std::max(oldest, Lag(v));
  // With an empty set only q has to stay in the window; otherwise the oldest of q and z does.
  for (int shift = 1; oldest + shift < window_; ++shift) {
    const int p_shifted = Node(shift, Variable(p));
    const int q_shifted = Node(lag_q + shift, Variable(q));
    std::vector<int> z_shifted;
    for (int v : z) z_shifted.push_back(Node(Lag(v) + shift, Variable(v)));
    pag_.RemoveEdge(p_shifted, q_shifted);
    sepsets_.Set(p_shifted, q_shifted, std::move(z_shifted));
  }
  return true;
}

void TsIcdLearner::SetFixedMarks() {
  const int n = pag_.num_nodes();
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (!pag_.Adjacent(i, j)) continue;
      pag_.SetMark(i, j, fixed_.MarkAt(i, j));
      pag_.SetMark(j, i, fixed_.MarkAt(j, i));
    }
  }
}

void TsIcdLearner::CopyMarksAcrossTime() {
  struct Invariant {
    int parent;
    int child;
    Mark mark;  // at child
  };
  const int n = pag_.num_nodes();
  std::vector<Invariant> invariants;
  for (int u = 0; u < n; ++u) {
    for (int v = u + 1; v < n; ++v) {
      if (!pag_.Adjacent(u, v)) continue;
      if (pag_.MarkAt(u, v) != Mark::kCircle) invariants.push_back({u, v, pag_.MarkAt(u, v)});
      if (pag_.MarkAt(v, u) != Mark::kCircle) invariants.push_back({v, u, pag_.MarkAt(v, u)});
    }
  }
  for (const Invariant& inv : invariants) {
    const int newest = std::min(Lag(inv.parent), Lag(inv.child));
    const int parent_lag = Lag(inv.parent) - newest;
    const int child_lag = Lag(inv.child) - newest;
    // Shifts 1, 2, ... while both ends stay in the window, then the most recent copy itself; a later
    // write wins, as in the reference.
    const int oldest = std::max(parent_lag, child_lag);
    for (int shift = 1; oldest + shift < window_; ++shift) {
      const int parent = Node(parent_lag + shift, Variable(inv.parent));
      const int child = Node(child_lag + shift, Variable(inv.child));
      if (pag_.Adjacent(parent, child)) pag_.SetMark(parent, child, inv.mark);
    }
    const int parent = Node(parent_lag, Variable(inv.parent));
    const int child = Node(child_lag, Variable(inv.child));
    if (pag_.Adjacent(parent, child)) pag_.SetMark(parent, child, inv.mark);
  }
}

void TsIcdLearner::Orient(bool complete) {
  pag_.ResetMarks(Mark::kCircle);
  SetFixedMarks();
  OrientVStructures(sepsets_, &pag_);
  CopyMarksAcrossTime();
  MaximallyOrient({1, 2, 3, 4}, sepsets_, &pag_);
  if (complete) {
    if (options_.selection_bias) MaximallyOrient({5, 6, 7}, sepsets_, &pag_);
    if (options_.tail_completeness) MaximallyOrient({8, 9, 10}, sepsets_, &pag_);
  }
  CopyMarksAcrossTime();
}

absl::StatusOr<bool> TsIcdLearner::Sweep(
    int r, const std::vector<std::pair<int, int>>& pairs,
    const std::vector<std::vector<CandidateSet>>& precomputed) {
  const int n = pag_.num_nodes();
  bool done = true;
  for (const auto& [p, q] : pairs) {
    if (!pag_.Adjacent(p, q)) continue;
    std::vector<std::vector<int>> candidates;
    if (r == 1) {
      for (int z : FirstOrderCandidates(pag_, p, q)) candidates.push_back({z});
    } else {
      const std::vector<CandidateSet> sets =
          precomputed.empty() ? IcdSepCandidates(pag_, p, q, r) : precomputed[p * n + q];
      for (const CandidateSet& s : sets) candidates.push_back(s.nodes);
    }
    for (const std::vector<int>& z : candidates) {
      done = false;
      absl::StatusOr<bool> removed = TestAndRemove(p, q, z);
      if (!removed.ok()) return removed.status();
      if (*removed) break;
    }
  }
  return done;
}

absl::StatusOr<bool> TsIcdLearner::Iterate() {
  if (done_) {
    std::fprintf(stderr, "TsIcdLearner::Iterate called after the search ended\n");
    std::abort();
  }
  bool done = false;
  if (r_ == 0) {
    for (const auto* pairs : {&cross_lag_pairs_, &contemporaneous_pairs_}) {
      for (const auto& [p, q] : *pairs) {
        absl::StatusOr<bool> removed = TestAndRemove(p, q, {});
        if (!removed.ok()) return removed.status();
      }
    }
    Orient(/*complete=*/false);
  } else {
    const int n = pag_.num_nodes();
    std::vector<std::vector<CandidateSet>> precomputed;
    if (options_.precompute_candidates && r_ >= 2) {
      precomputed.resize(static_cast<size_t>(n) * n);
      for (const auto* pairs : {&cross_lag_pairs_, &contemporaneous_pairs_}) {
        for (const auto& [p, q] : *pairs) {
          if (pag_.Adjacent(p, q)) precomputed[p * n + q] = IcdSepCandidates(pag_, p, q, r_);
        }
      }
    }
    absl::StatusOr<bool> done_cross = Sweep(r_, cross_lag_pairs_, precomputed);
    if (!done_cross.ok()) return done_cross.status();
    absl::StatusOr<bool> done_contemporaneous = Sweep(r_, contemporaneous_pairs_, precomputed);
    if (!done_contemporaneous.ok()) return done_contemporaneous.status();
    done = *done_cross && *done_contemporaneous;
    Orient(done);
  }
  done_ = done;
  ++r_;
  return done_;
}

absl::Status TsIcdLearner::Run() {
  while (!done_) {
    absl::StatusOr<bool> d = Iterate();
    if (!d.ok()) return d.status();
  }
  return absl::OkStatus();
}

absl::StatusOr<IcdResult> RunTsIcd(int num_vars, int window, CiTest* ci,
                                   const TsIcdOptions& options) {
  TsIcdLearner learner(num_vars, window, ci, options);
  if (absl::Status s = learner.Run(); !s.ok()) return s;
  return learner.Result();
}

}  // namespace avdrl::causal
