#include "common/causal/icd.h"

#include <cstdio>
#include <cstdlib>

#include "common/causal/orientation.h"

namespace avdrl::causal {

IcdLearner::IcdLearner(int num_nodes, CiTest* ci, IcdOptions options)
    : options_(options),
      ci_(ci),
      pag_(Pag::Complete(num_nodes, Mark::kCircle)),
      sepsets_(num_nodes) {
  if (ci == nullptr || num_nodes < 1 || num_nodes > ci->num_vars()) {
    std::fprintf(stderr, "IcdLearner: needs a CI test over at least %d variables\n", num_nodes);
    std::abort();
  }
}

absl::StatusOr<bool> IcdLearner::Iterate() {
  if (done_) {
    std::fprintf(stderr, "IcdLearner::Iterate called after the search ended\n");
    std::abort();
  }
  bool done = false;
  if (r_ == 0) {
    if (absl::Status s = Step0(); !s.ok()) return s;
  } else if (r_ == 1) {
    absl::StatusOr<bool> d = Step1();
    if (!d.ok()) return d.status();
    done = *d;
  } else {
    absl::StatusOr<bool> d = StepGeneral(r_);
    if (!d.ok()) return d.status();
    done = *d;
  }
  done_ = done;
  ++r_;
  return done_;
}

absl::Status IcdLearner::Run() {
  while (!done_) {
    absl::StatusOr<bool> d = Iterate();
    if (!d.ok()) return d.status();
  }
  return absl::OkStatus();
}

void IcdLearner::OrientIntermediate() {
  pag_.ResetMarks(Mark::kCircle);
  OrientVStructures(sepsets_, &pag_);
  MaximallyOrient({1, 2, 3, 4}, sepsets_, &pag_);
}

void IcdLearner::OrientCompletion() {
  if (options_.selection_bias) MaximallyOrient({5, 6, 7}, sepsets_, &pag_);
  if (options_.tail_completeness) MaximallyOrient({8, 9, 10}, sepsets_, &pag_);
}

absl::Status IcdLearner::Step0() {
  const int n = pag_.num_nodes();
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      absl::StatusOr<bool> independent = ci_->IsIndependent(i, j, {});
      if (!independent.ok()) return independent.status();
      if (*independent) {
        pag_.RemoveEdge(i, j);
        sepsets_.Set(i, j, {});
      }
    }
  }
  // Every edge is still o-o, so no reset is needed.
  OrientVStructures(sepsets_, &pag_);
  MaximallyOrient({1, 2, 3, 4}, sepsets_, &pag_);
  return absl::OkStatus();
}

absl::StatusOr<bool> IcdLearner::Step1() {
  const int n = pag_.num_nodes();
  bool done = true;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (!pag_.Adjacent(i, j)) continue;
      for (int z : FirstOrderCandidates(pag_, i, j)) {
        done = false;
        const int cond[] = {z};
        absl::StatusOr<bool> independent = ci_->IsIndependent(i, j, cond);
        if (!independent.ok()) return independent.status();
        if (*independent) {
          pag_.RemoveEdge(i, j);
          sepsets_.Set(i, j, {z});
          break;
        }
      }
    }
  }
  OrientIntermediate();
  OrientCompletion();
  return done;
}

absl::StatusOr<bool> IcdLearner::StepGeneral(int r) {
  const int n = pag_.num_nodes();
  std::vector<std::vector<CandidateSet>> precomputed;
  if (options_.precompute_candidates) {
    precomputed.resize(static_cast<size_t>(n) * n);
    for (int i = 0; i < n; ++i) {
      for (int j = i + 1; j < n; ++j) {
        if (pag_.Adjacent(i, j)) precomputed[i * n + j] = IcdSepCandidates(pag_, i, j, r);
      }
    }
  }
  bool done = true;
  for (int i = 0; i < n; ++i) {
    for (int j = i + 1; j < n; ++j) {
      if (!pag_.Adjacent(i, j)) continue;
      const std::vector<CandidateSet> candidates =
          options_.precompute_candidates ? precomputed[i * n + j] : IcdSepCandidates(pag_, i, j, r);
      for (const CandidateSet& candidate : candidates) {
        done = false;
        absl::StatusOr<bool> independent = ci_->IsIndependent(i, j, candidate.nodes);
        if (!independent.ok()) return independent.status();
        if (*independent) {
          pag_.RemoveEdge(i, j);
          sepsets_.Set(i, j, candidate.nodes);
          break;
        }
      }
    }
  }
  if (!done) {
    OrientIntermediate();
  } else {
    OrientCompletion();
  }
  return done;
}

absl::StatusOr<IcdResult> RunIcd(int num_nodes, CiTest* ci, const IcdOptions& options) {
  IcdLearner learner(num_nodes, ci, options);
  if (absl::Status s = learner.Run(); !s.ok()) return s;
  return learner.Result();
}

}  // namespace avdrl::causal
