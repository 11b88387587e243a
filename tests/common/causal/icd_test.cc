// ICD on the worked examples (tests/data/icd) and on the perfect-oracle DAG of
// causality-lab's notebook.
#include "common/causal/icd.h"

#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "absl/strings/str_cat.h"
#include "common/causal/correlation.h"
#include "common/causal/dsep_oracle.h"
#include "common/causal/pag_format.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "tests/common/causal/test_util.h"

namespace avdrl::causal {
namespace {

struct Example {
  std::vector<std::string> names;
  std::int64_t n;
  double alpha;
  Eigen::MatrixXi matrix;
  std::vector<std::string> edges;
  std::vector<std::int64_t> counts;
  testing::Json sepsets;
};

Example LoadExample(const std::string& stem) {
  absl::StatusOr<std::string> text = ReadFile(testing::IcdExamplePath(stem + "_icd_pag.json"));
  EXPECT_TRUE(text.ok()) << text.status();
  absl::StatusOr<testing::Json> json = testing::ParseJson(*text);
  EXPECT_TRUE(json.ok()) << json.status();
  Example e;
  for (const testing::Json& v : (*json)["nodes"].array) e.names.push_back(v.string);
  e.n = static_cast<std::int64_t>((*json)["n"].number);
  e.alpha = (*json)["alpha"].number;
  const int p = static_cast<int>(e.names.size());
  e.matrix.resize(p, p);
  for (int i = 0; i < p; ++i) {
    for (int j = 0; j < p; ++j) e.matrix(i, j) = static_cast<int>((*json)["matrix"].array[i].array[j].number);
  }
  for (const testing::Json& v : (*json)["edges"].array) e.edges.push_back(v.string);
  for (const testing::Json& v : (*json)["ci_tests_per_cond_size"].array) {
    e.counts.push_back(static_cast<std::int64_t>(v.number));
  }
  e.sepsets = (*json)["sepsets"];
  return e;
}

Eigen::MatrixXd ToMatrix(const CsvTable& table) {
  Eigen::MatrixXd m(table.rows.size(), table.rows[0].size());
  for (size_t i = 0; i < table.rows.size(); ++i) {
    for (size_t j = 0; j < table.rows[i].size(); ++j) m(i, j) = table.rows[i][j];
  }
  return m;
}

void ExpectMatchesExample(const Example& e, const IcdResult& result, const CiTest& ci,
                          const std::string& what) {
  EXPECT_EQ(result.pag.AdjacencyMatrix(), e.matrix) << what;
  EXPECT_EQ(PagEdgeLines(result.pag, e.names), e.edges) << what;
  EXPECT_EQ(ci.tests_per_size(), e.counts) << what;
  // The separating sets of the removed pairs.
  for (const auto& [key, value] : e.sepsets.object) {
    const size_t bar = key.find('|');
    const auto index = [&](const std::string& name) {
      return static_cast<int>(std::find(e.names.begin(), e.names.end(), name) - e.names.begin());
    };
    const int i = index(key.substr(0, bar));
    const int j = index(key.substr(bar + 1));
    if (result.pag.Adjacent(i, j)) continue;
    std::vector<int> expected;
    for (const testing::Json& v : value.array) expected.push_back(index(v.string));
    std::sort(expected.begin(), expected.end());
    EXPECT_EQ(result.sepsets.Get(i, j), expected) << what << " sepset " << key;
  }
}

class CausalWorkedExampleTest : public ::testing::TestWithParam<std::string> {};

TEST_P(CausalWorkedExampleTest, FromTheCorrelationMatrix) {
  const Example e = LoadExample(GetParam());
  absl::StatusOr<CsvTable> corr =
      ReadNumericCsv(testing::IcdExamplePath(GetParam() + "_corr.csv"), /*has_header=*/false);
  ASSERT_TRUE(corr.ok()) << corr.status();
  const Eigen::MatrixXd r = ToMatrix(*corr);
  ASSERT_TRUE(ValidateCorrelationMatrix(r).ok());
  PartialCorrelationTest ci(r, e.n, e.alpha);
  absl::StatusOr<IcdResult> result = RunIcd(static_cast<int>(r.rows()), &ci);
  ASSERT_TRUE(result.ok()) << result.status();
  ExpectMatchesExample(e, *result, ci, GetParam() + " (correlation)");
}

TEST_P(CausalWorkedExampleTest, FromTheData) {
  const Example e = LoadExample(GetParam());
  absl::StatusOr<CsvTable> data =
      ReadNumericCsv(testing::IcdExamplePath(GetParam() + "_data.csv"), /*has_header=*/true);
  ASSERT_TRUE(data.ok()) << data.status();
  EXPECT_EQ(data->header, e.names);
  ASSERT_EQ(static_cast<std::int64_t>(data->rows.size()), e.n);
  absl::StatusOr<Eigen::MatrixXd> r = PearsonCorrelation(ToMatrix(*data));
  ASSERT_TRUE(r.ok()) << r.status();
  PartialCorrelationTest ci(*r, e.n, e.alpha);
  absl::StatusOr<IcdResult> result = RunIcd(static_cast<int>(r->rows()), &ci);
  ASSERT_TRUE(result.ok()) << result.status();
  ExpectMatchesExample(e, *result, ci, GetParam() + " (data)");
}

INSTANTIATE_TEST_SUITE_P(SharedData, CausalWorkedExampleTest,
                         ::testing::Values("w1_chain", "w2_discriminating_path",
                                           "w3_latent_bidirected", "w4_y_structure"));

// causality-lab's causal_discovery_with_a_perfect_oracle notebook: nodes 0..6, latents {5, 6}.
Dag NotebookDag() {
  return Dag(7, {{5, 1}, {0, 1}, {6, 2}, {0, 2}, {5, 3}, {2, 3}, {6, 4}, {1, 4}});
}

TEST(CausalIcdOracleTest, NotebookDagGivesItsPagCountsAndSepsets) {
  DSeparationOracle oracle(NotebookDag());
  absl::StatusOr<IcdResult> result = RunIcd(5, &oracle);
  ASSERT_TRUE(result.ok()) << result.status();
  EXPECT_EQ(oracle.tests_per_size(), (std::vector<std::int64_t>{10, 24, 3, 1, 0, 0}));
  EXPECT_EQ(oracle.total_tests(), 38);
  const std::vector<std::string> names = {"0", "1", "2", "3", "4"};
  EXPECT_EQ(PagEdgeLines(result->pag, names),
            (std::vector<std::string>{"0 o-> 1", "0 o-> 2", "1 <-> 3", "1 --> 4", "2 --> 3",
                                      "2 <-> 4"}));
  EXPECT_EQ(result->sepsets.Get(0, 3), (std::vector<int>{2}));
  EXPECT_EQ(result->sepsets.Get(0, 4), (std::vector<int>{1}));
  EXPECT_EQ(result->sepsets.Get(1, 2), (std::vector<int>{0}));
  EXPECT_EQ(result->sepsets.Get(3, 4), (std::vector<int>{0, 1, 2}));
  EXPECT_EQ(result->last_r, 4);
}

TEST(CausalIcdOracleTest, IterationsAreAnytime) {
  DSeparationOracle oracle(NotebookDag());
  IcdLearner learner(5, &oracle);
  std::vector<int> edges_after;
  std::vector<std::int64_t> total_after;
  while (!learner.done()) {
    const int r = learner.next_r();
    absl::StatusOr<bool> done = learner.Iterate();
    ASSERT_TRUE(done.ok()) << done.status();
    EXPECT_EQ(learner.next_r(), r + 1);
    edges_after.push_back(learner.pag().NumEdges());
    total_after.push_back(oracle.total_tests());
  }
  // r = 0 removes nothing (every pair is marginally dependent through 0, 5 or 6), r = 1 removes
  // 0-3, 0-4 and 1-2, r = 3 removes 3-4, r = 4 finds no candidates.
  EXPECT_EQ(edges_after, (std::vector<int>{10, 7, 7, 6, 6}));
  EXPECT_EQ(total_after, (std::vector<std::int64_t>{10, 34, 37, 38, 38}));
}

TEST(CausalIcdOracleTest, PrecomputedCandidatesGiveTheSamePag) {
  DSeparationOracle lazy_oracle(NotebookDag());
  DSeparationOracle eager_oracle(NotebookDag());
  IcdOptions eager;
  eager.precompute_candidates = true;
  absl::StatusOr<IcdResult> lazy = RunIcd(5, &lazy_oracle);
  absl::StatusOr<IcdResult> precomputed = RunIcd(5, &eager_oracle, eager);
  ASSERT_TRUE(lazy.ok() && precomputed.ok());
  EXPECT_EQ(precomputed->pag, lazy->pag);
}

// Without latents and with a collider, the oracle PAG has the v-structure and R1's tail.
TEST(CausalIcdOracleTest, YStructure) {
  // X1 -> Y <- X2, Y -> Z.
  DSeparationOracle oracle(Dag(4, {{0, 2}, {1, 2}, {2, 3}}));
  absl::StatusOr<IcdResult> result = RunIcd(4, &oracle);
  ASSERT_TRUE(result.ok());
  EXPECT_EQ(PagEdgeLines(result->pag, {"X1", "X2", "Y", "Z"}),
            (std::vector<std::string>{"X1 o-> Y", "X2 o-> Y", "Y --> Z"}));
}

// A DAG oracle has no selection bias, so R5-R7 must not change its PAG: the flag's two settings agree
// (0 -> 1 -> 2 <- 3 <- 0: a collider at 2, circles elsewhere).
TEST(CausalIcdOracleTest, SelectionBiasRulesLeaveADagOraclePagAlone) {
  const std::vector<std::pair<int, int>> edges = {{0, 1}, {1, 2}, {0, 3}, {3, 2}};
  DSeparationOracle with_oracle(Dag(4, edges));
  DSeparationOracle without_oracle(Dag(4, edges));
  IcdOptions without;
  without.selection_bias = false;
  absl::StatusOr<IcdResult> a = RunIcd(4, &with_oracle);
  absl::StatusOr<IcdResult> b = RunIcd(4, &without_oracle, without);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(a->pag, b->pag);
  EXPECT_EQ(PagEdgeLines(a->pag, {"0", "1", "2", "3"}),
            (std::vector<std::string>{"0 o-o 1", "0 o-o 3", "1 --> 2", "2 <-- 3"}));
}

TEST(CausalIcdErrorTest, CiErrorsPropagate) {
  // Three variables, n = 4: the r = 0 tests work (n - 3 = 1) but r = 1 needs n >= 5.
  Eigen::MatrixXd r(3, 3);
  r << 1, 0.9, 0.9, 0.9, 1, 0.9, 0.9, 0.9, 1;
  PartialCorrelationTest ci(r, 4, 0.5);
  absl::StatusOr<IcdResult> result = RunIcd(3, &ci);
  ASSERT_FALSE(result.ok());
  EXPECT_EQ(result.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(result.status().message().find("too small"), std::string::npos) << result.status();
}

}  // namespace
}  // namespace avdrl::causal
