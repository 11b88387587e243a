// causality-lab's own answers on random cases: ICD with the d-separation oracle on random DAGs with
// latents, ICD on correlation matrices of simulated linear-Gaussian data, ICD on CLEANN-style
// attention matrices, and TS-ICD on simulated structural VAR series. Each case must give the
// reference's PAG and its CI-test counts per conditioning-set size exactly.
//
// The cases were produced by running causality-lab (commit 812235d, with the half-edge fix of
// the TS-ICD fix of docs/causal.md, "Where we differ") on Python 3.11; see data/README.md.
#include <cstdio>
#include <cstdlib>
#include <map>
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
  if (c.kind == "tsicd_corr") {
    ci = std::make_unique<PartialCorrelationTest>(c.matrix, c.n, c.alpha);
    absl::StatusOr<IcdResult> r = RunTsIcd(c.vars, c.window, ci.get());
    if (!r.ok()) return r.status();
    return Outcome{r->pag.AdjacencyMatrix(), ci->tests_per_size()};
  }
  return absl::InvalidArgumentError("unknown case kind " + c.kind);
}

// Runs every case of `path`; prints how many gave the reference's PAG and counts (per kind) and
// returns the number of cases that did not give both.
int CheckCases(const std::string& path, size_t min_cases) {
  absl::StatusOr<std::vector<testing::ReferenceCase>> cases = testing::ReadReferenceCases(path);
  EXPECT_TRUE(cases.ok()) << cases.status();
  if (!cases.ok()) return 1;
  EXPECT_GE(cases->size(), min_cases) << path;
  struct Tally {
    int cases = 0, pags = 0, counts = 0, both = 0;
  };
  std::map<std::string, Tally> tally;
  int mismatched = 0;
  for (const testing::ReferenceCase& c : *cases) {
    absl::StatusOr<Outcome> got = RunCase(c);
    EXPECT_TRUE(got.ok()) << c.name << ": " << got.status();
    if (!got.ok()) {
      ++mismatched;
      continue;
    }
    const bool same_pag = got->pag == c.pag;
    const bool same_counts = got->counts == c.counts;
    EXPECT_TRUE(same_pag) << c.name << ": PAG differs\nexpected\n"
                          << PagToText(*Pag::FromAdjacencyMatrix(c.pag), NumberNames(c.pag.rows()))
                          << "got\n"
                          << PagToText(*Pag::FromAdjacencyMatrix(got->pag),
                                       NumberNames(got->pag.rows()));
    EXPECT_EQ(got->counts, c.counts) << c.name << ": CI-test counts differ";
    for (const std::string& key : {c.kind, std::string("all")}) {
      Tally& t = tally[key];
      ++t.cases;
      t.pags += same_pag ? 1 : 0;
      t.counts += same_counts ? 1 : 0;
      t.both += (same_pag && same_counts) ? 1 : 0;
    }
    mismatched += (same_pag && same_counts) ? 0 : 1;
  }
  std::printf("%s\n", path.c_str());
  for (const auto& [kind, t] : tally) {
    std::printf("  %-13s %4d cases: identical PAG %4d, identical counts %4d, both %4d\n",
                kind.c_str(), t.cases, t.pags, t.counts, t.both);
  }
  return mismatched;
}

// Up to 8 nodes: oracle ICD on DAGs with latents, ICD on simulated data and on 7-row attention,
// TS-ICD on SVAR series (a few as series, the rest as the unrolled window's correlation).
TEST(CausalReferenceCasesTest, SmallGraphsGiveCausalityLabsPagAndCounts) {
  if (std::getenv("AVDRL_CAUSAL_REFERENCE_CASES") != nullptr) GTEST_SKIP();
  EXPECT_EQ(CheckCases(testing::TestDataPath("reference_cases.txt"), 100), 0);
}

// 9-25 nodes, where Python's set order is no longer ascending.
TEST(CausalReferenceCasesTest, LargeGraphsGiveCausalityLabsPagAndCounts) {
  if (std::getenv("AVDRL_CAUSAL_REFERENCE_CASES") != nullptr) GTEST_SKIP();
  EXPECT_EQ(CheckCases(testing::TestDataPath("reference_cases_large.txt"), 50), 0);
}

// A local set: AVDRL_CAUSAL_REFERENCE_CASES=/path/to/cases.txt (see data/README.md).
TEST(CausalReferenceCasesTest, LocalCasesGiveCausalityLabsPagAndCounts) {
  const char* path = std::getenv("AVDRL_CAUSAL_REFERENCE_CASES");
  if (path == nullptr) GTEST_SKIP();
  EXPECT_EQ(CheckCases(path, 1), 0);
}

}  // namespace
}  // namespace avdrl::causal
