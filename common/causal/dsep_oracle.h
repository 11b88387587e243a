// A perfect CI oracle: d-separation in a known DAG, possibly with latent nodes. For tests.
//
// The DAG has nodes 0..num_nodes-1. A learner runs on the observed nodes 0..k-1 (the latent ones
// are the ids >= k and are never queried), exactly as causality-lab's `DSep` is used with
// `LearnStructICD(set(range(k)), DSep(dag))`. Counters have num_nodes - 1 entries, as there.
#ifndef AVDRL_COMMON_CAUSAL_DSEP_ORACLE_H_
#define AVDRL_COMMON_CAUSAL_DSEP_ORACLE_H_

#include <utility>
#include <vector>

#include "absl/types/span.h"
#include "common/causal/ci_test.h"

namespace avdrl::causal {

class Dag {
 public:
  // REQUIRES: num_nodes >= 1; every edge (parent, child) has valid, distinct ids; no cycle.
  Dag(int num_nodes, const std::vector<std::pair<int, int>>& edges);

  int num_nodes() const { return n_; }
  const std::vector<int>& parents(int v) const { return parents_[v]; }

  // True when x and y are d-separated by z (moralised ancestral graph criterion).
  // REQUIRES: x != y, x and y not in z.
  bool DSeparated(int x, int y, absl::Span<const int> z) const;

 private:
  int n_;
  std::vector<std::vector<int>> parents_;  // parents_[v], ascending
};

class DSeparationOracle : public CiTest {
 public:
  explicit DSeparationOracle(Dag dag) : CiTest(dag.num_nodes()), dag_(std::move(dag)) {}

  const Dag& dag() const { return dag_; }

 protected:
  absl::StatusOr<double> ComputeScore(int x, int y, absl::Span<const int> z) override {
    return dag_.DSeparated(x, y, z) ? 1.0 : 0.0;
  }
  bool Decide(double score) const override { return score > 0.5; }

 private:
  const Dag dag_;
};

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_DSEP_ORACLE_H_
