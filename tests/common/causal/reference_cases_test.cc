// causality-lab's own answers on random cases: ICD with the d-separation oracle on random DAGs with
// latents, ICD on correlation matrices of simulated linear-Gaussian data, ICD on CLEANN-style
// attention matrices, and TS-ICD on simulated structural VAR series. Each case must give the
// reference's PAG and its CI-test counts per conditioning-set size exactly.
//
// The cases were produced by running causality-lab (commit 812235d, with the half-edge fix of
// spec section 5.6 in TS-ICD) on Python 3.11; see data/README.md.
#include <cstdlib>
#include <memory>
#include <string>

#include "gtest/gtest.h"
#include "common/causal/ci_test.h"
#include "common/causal/correlation.h"
#include "common/causal/dsep_oracle.h"
#include "common/causal/icd.h"
#include "common/causal/pag_format.h"
#include "common/causal/ts_icd.h"
#include "tests/common/causal/test_util.h"

namespace avdrl::causal {
namespace {

std::string CasesPath() {
  // A larger local set can be checked with AVDRL_CAUSAL_REFERENCE_CASES=/path/to/cases.txt.
  if (const char* env = std::getenv("AVDRL_CAUSAL_REFERENCE_CASES")) return env;
  return testing::TestDataPath("reference_cases.txt");
}

std::vector<std::string> NumberNames(int n) {
  std::vector<std::string> names;
  for (int i = 0; i < n; ++i) names.push_back(std::to_string(i));
  return names;
}

struct Outcome {
  Eigen::MatrixXi pag;
  std::vector<std::int64_t> counts;
};

absl::StatusOr<Outcome> RunCase(const testing::ReferenceCase& c) {
  std::unique_ptr<CiTest> ci;
  if (c.kind == "icd_oracle") {
    ci = std::make_unique<DSeparationOracle>(Dag(c.dag_nodes, c.dag_edges));
    IcdOptions options;
    options.selection_bias = c.selection_bias;
    absl::StatusOr<IcdResult> r = RunIcd(c.nodes, ci.get(), options);
    if (!r.ok()) return r.status();
    return Outcome{r->pag.AdjacencyMatrix(), ci->tests_per_size()};
  }
  if (c.kind == "icd_corr") {
    Eigen::MatrixXd corr = c.matrix;
    if (c.matrix_kind == "ATTENTION") {
      absl::StatusOr<Eigen::MatrixXd> r = AttentionCorrelation(c.matrix);
      if (!r.ok()) return r.status();
      corr = *r;
    }
    ci = std::make_unique<PartialCorrelationTest>(corr, c.n, c.alpha);
    absl::StatusOr<IcdResult> r = RunIcd(c.nodes, ci.get());
    if (!r.ok()) return r.status();
    return Outcome{r->pag.AdjacencyMatrix(), ci->tests_per_size()};
  }
  if (c.kind == "tsicd_series") {
    absl::StatusOr<Eigen::MatrixXd> unrolled = UnrollTimeSeries(c.matrix, c.window);
    if (!unrolled.ok()) return unrolled.status();
    absl::StatusOr<Eigen::MatrixXd> corr = PearsonCorrelation(*unrolled);
    if (!corr.ok()) return corr.status();
    ci = std::make_unique<PartialCorrelationTest>(*corr, unrolled->rows(), c.alpha);
    absl::StatusOr<IcdResult> r = RunTsIcd(c.vars, c.window, ci.get());
    if (!r.ok()) return r.status();
    return Outcome{r->pag.AdjacencyMatrix(), ci->tests_per_size()};
  }
  return absl::InvalidArgumentError("unknown case kind " + c.kind);
}

TEST(CausalReferenceCasesTest, EveryCaseGivesCausalityLabsPagAndCounts) {
  absl::StatusOr<std::vector<testing::ReferenceCase>> cases =
      testing::ReadReferenceCases(CasesPath());
  ASSERT_TRUE(cases.ok()) << cases.status();
  ASSERT_FALSE(cases->empty());
  if (std::getenv("AVDRL_CAUSAL_REFERENCE_CASES") == nullptr) {
    ASSERT_GE(cases->size(), 40u);
  }
  int mismatched = 0;
  for (const testing::ReferenceCase& c : *cases) {
    absl::StatusOr<Outcome> got = RunCase(c);
    ASSERT_TRUE(got.ok()) << c.name << ": " << got.status();
    const bool same_pag = got->pag == c.pag;
    const bool same_counts = got->counts == c.counts;
    EXPECT_TRUE(same_pag) << c.name << ": PAG differs\nexpected\n"
                          << PagToText(*Pag::FromAdjacencyMatrix(c.pag), NumberNames(c.pag.rows()))
                          << "got\n"
                          << PagToText(*Pag::FromAdjacencyMatrix(got->pag),
                                       NumberNames(got->pag.rows()));
    EXPECT_EQ(got->counts, c.counts) << c.name << ": CI-test counts differ";
    mismatched += (same_pag && same_counts) ? 0 : 1;
  }
  EXPECT_EQ(mismatched, 0) << "of " << cases->size() << " cases";
}

}  // namespace
}  // namespace avdrl::causal
