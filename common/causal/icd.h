// Iterative Causal Discovery (ICD; Rohekar, Nisimov, Gurwicz, Novik, NeurIPS 2021), reproducing
// IntelLabs/causality-lab's `LearnStructICD` step by step.
//
// Iteration r (r = 0, 1, 2, ...) tests each remaining edge i-j (pairs i < j in lexicographic
// order) against conditioning sets of exactly size r and removes it, in place, at the first set
// that makes i and j independent; that set becomes the pair's separating set. The sets are:
//   r = 0: the empty set;
//   r = 1: each neighbour of i, then of j (no possible-ancestor filter);
//   r >= 2: IcdSepCandidates (PDS-trees of depth r, legal sets, possible-ancestor filter, stable
//           sort by distance sum).
// After r = 0: R0 and R1-R4. After r = 1: reset to circles, R0, R1-R4, then R5-R7 and R8-R10 (per
// the flags), even when the search goes on. After r >= 2 with some candidate tested: reset, R0,
// R1-R4. The first r with no candidate set for any edge ends the search; then R5-R7 and R8-R10 run
// on the marks of the previous iteration. After iteration r the PAG is r-representing (anytime).
//
// Thread safety: none. The learner borrows the CI test, which must outlive it.
#ifndef AVDRL_COMMON_CAUSAL_ICD_H_
#define AVDRL_COMMON_CAUSAL_ICD_H_

#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/causal/ci_test.h"
#include "common/causal/pag.h"
#include "common/causal/pds_tree.h"
#include "common/causal/sepset.h"

namespace avdrl::causal {

struct IcdOptions {
  bool selection_bias = true;          // run R5-R7 (causality-lab's is_selection_bias)
  bool tail_completeness = true;       // run R8-R10 (is_tail_completeness)
  bool precompute_candidates = false;  // all candidate sets of an iteration before any removal
};

struct IcdResult {
  Pag pag{0};
  SeparationSets sepsets{0};
  int last_r = 0;  // the iteration that ended the search (no candidate sets of this size)
};

class IcdLearner {
 public:
  // Learns over nodes 0..num_nodes-1 with `ci` (whose ids are the node ids).
  // REQUIRES: ci != nullptr, 1 <= num_nodes <= ci->num_vars().
  IcdLearner(int num_nodes, CiTest* ci, IcdOptions options = {});

  // Runs iteration next_r(). Returns true when the search is complete. Errors come from the CI
  // test; the graph is then left as it was at the failing test. REQUIRES: !done().
  absl::StatusOr<bool> Iterate();

  // Iterates until done.
  absl::Status Run();

  bool done() const { return done_; }
  int next_r() const { return r_; }
  const Pag& pag() const { return pag_; }
  const SeparationSets& sepsets() const { return sepsets_; }
  IcdResult Result() const { return {pag_, sepsets_, r_ - 1}; }

 private:
  absl::Status Step0();
  absl::StatusOr<bool> Step1();
  absl::StatusOr<bool> StepGeneral(int r);
  void OrientIntermediate();  // reset, R0, R1-R4
  void OrientCompletion();    // R5-R7 and R8-R10 per the options

  const IcdOptions options_;
  CiTest* const ci_;
  Pag pag_;
  SeparationSets sepsets_;
  int r_ = 0;
  bool done_ = false;
};

// Runs ICD to completion.
absl::StatusOr<IcdResult> RunIcd(int num_nodes, CiTest* ci, const IcdOptions& options = {});

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_ICD_H_
