// TS-ICD: ICD for time series (Rohekar et al., ICML 2023), reproducing IntelLabs/causality-lab's
// `LearnStructTSICD` with one deliberate fix (below).
//
// Nodes are the d variables at each of the `window` time slices t, t-1, ..., t-(window-1), in the
// reversed unrolling: node id = lag * d + variable, so ids 0..d-1 are time t. The learner:
//  - starts from the complete graph with past o-> future edges (arrowhead fixed at the later node)
//    and o-o contemporaneous edges; these marks are re-imposed at every orientation;
//  - tests only pairs with a node at time t: in every iteration all cross-lag pairs (present node p
//    ascending, then past nodes of slice t-1, t-2, ...) before the contemporaneous pairs, with ICD's
//    candidate sets on the whole window graph;
//  - removes the time-shifted copies of a removed pair (homology) while the oldest node among the
//    pair and its separating set stays in the window, each copy with the shifted set;
//  - orients after every iteration from scratch: reset, fixed marks, R0, copy every non-circle mark
//    onto the time-shifted copies of its edge, R1-R4, and when the search is complete R5-R7 and
//    R8-R10 per the flags, then copy marks again.
// The fix: marks are copied only onto time-shifted copies that are still edges. The reference copies
// onto removed pairs too, which recreates one-sided "half edges" and makes its next orientation
// fail an assertion; on every input where the reference does not crash the two agree.
//
// Thread safety: none. The learner borrows the CI test, which must outlive it.
#ifndef AVDRL_COMMON_CAUSAL_TS_ICD_H_
#define AVDRL_COMMON_CAUSAL_TS_ICD_H_

#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/causal/ci_test.h"
#include "common/causal/icd.h"
#include "common/causal/pag.h"
#include "common/causal/sepset.h"

namespace avdrl::causal {

struct TsIcdOptions {
  bool homology = true;  // remove time-shifted copies (marks are always copied, as in the reference)
  bool selection_bias = false;         // R5-R7 (off by default, as in the reference)
  bool tail_completeness = true;       // R8-R10
  bool precompute_candidates = false;  // all candidate sets of an iteration before any removal
};

class TsIcdLearner {
 public:
  // `num_vars` variables per slice, `window` slices. The CI test's ids are the node ids.
  // REQUIRES: ci != nullptr, num_vars >= 1, window >= 2, num_vars * window <= ci->num_vars().
  TsIcdLearner(int num_vars, int window, CiTest* ci, TsIcdOptions options = {});

  // Runs iteration next_r(); true when complete. REQUIRES: !done().
  absl::StatusOr<bool> Iterate();
  absl::Status Run();

  bool done() const { return done_; }
  int next_r() const { return r_; }
  const Pag& pag() const { return pag_; }
  const SeparationSets& sepsets() const { return sepsets_; }
  IcdResult Result() const { return {pag_, sepsets_, r_ - 1}; }

  int num_vars() const { return d_; }
  int window() const { return window_; }
  int Node(int lag, int variable) const { return lag * d_ + variable; }
  int Lag(int node) const { return node / d_; }
  int Variable(int node) const { return node % d_; }

 private:
  // Tests p-q given z and, when independent, removes it and its homologous copies.
  absl::StatusOr<bool> TestAndRemove(int p, int q, const std::vector<int>& z);
  // One sweep of iteration r >= 1 over `pairs`; returns whether no candidate set existed.
  absl::StatusOr<bool> Sweep(int r, const std::vector<std::pair<int, int>>& pairs,
                             const std::vector<std::vector<CandidateSet>>& precomputed);
  void Orient(bool complete);
  void SetFixedMarks();
  void CopyMarksAcrossTime();

  const TsIcdOptions options_;
  CiTest* const ci_;
  const int d_;
  const int window_;
  std::vector<std::pair<int, int>> cross_lag_pairs_;        // (present, past)
  std::vector<std::pair<int, int>> contemporaneous_pairs_;  // (present, present), i < j
  Pag pag_;
  Pag fixed_;  // the initial marks, re-imposed at every orientation
  SeparationSets sepsets_;
  int r_ = 0;
  bool done_ = false;
};

absl::StatusOr<IcdResult> RunTsIcd(int num_vars, int window, CiTest* ci,
                                   const TsIcdOptions& options = {});

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_TS_ICD_H_
