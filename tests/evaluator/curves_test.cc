// avdrl-evaluator curves: grouping runs into seeds of one config, the mean and band against a
// hand-computed one, names, the files written, and errors naming the bad run.
#include "evaluator/curves.h"

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "common/util/csv.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

class CurvesTest : public ::testing::Test {
 protected:
  void SetUp() override {
    root_ = fs::path(::testing::TempDir()) / ("avdrl_curves_" + std::to_string(getpid()));
    fs::remove_all(root_);
  }
  void TearDown() override { fs::remove_all(root_); }

  // A run folder: config.pbtxt (seed and gamma) and a metrics.csv whose return at step k is
  // `offset + k`, PPO steps 2048 k.
  // With `expert`, the run imitated that checkpoint first (each seed its own expert).
  std::string MakeRun(const std::string& name, int seed, double gamma, double offset, int rows,
                      const std::string& expert = "") {
    const fs::path d = root_ / name;
    fs::create_directories(d);
    std::ofstream(d / "config.pbtxt") << "ppo { gamma: " << gamma << " }\ntrain { seed: " << seed
                                      << " total_env_steps: " << 2048 * rows
                                      << (expert.empty() ? "" : " expert_checkpoint: \"" + expert + "\"")
                                      << " }\n";
    std::ofstream m(d / "metrics.csv");
    m << "policy_version,phase,env_steps,imitation_env_steps,ep_return_mean100,crash_rate100\n";
    for (int k = 1; k <= rows; ++k) m << k << ",2," << 2048 * k << ",0," << offset + k << ",nan\n";
    return d.string();
  }

  fs::path root_;
};

TEST_F(CurvesTest, MeanAndBandEqualAHandComputation) {
  // Three runs; the third is shorter, so the points are those all three have.
  const MeanBand b = MeanWithBand({{1, 2, 3}, {1, 2, 3}, {1, 2}}, {{1, 4, 9}, {3, 6, 7}, {2, 8}});
  ASSERT_THAT(b.x, ElementsAre(1, 2));
  EXPECT_DOUBLE_EQ(b.mean[0], 2);
  EXPECT_DOUBLE_EQ(b.stddev[0], std::sqrt(2.0 / 3));
  EXPECT_DOUBLE_EQ(b.mean[1], 6);
  EXPECT_DOUBLE_EQ(b.stddev[1], std::sqrt(8.0 / 3));
  EXPECT_THAT(b.n, ElementsAre(3, 3));
  // NaN values are left out of a point; a point without values is dropped.
  const MeanBand nan = MeanWithBand({{1, 2}, {1, 2}}, {{NAN, 4}, {NAN, 6}});
  ASSERT_THAT(nan.x, ElementsAre(2));
  EXPECT_DOUBLE_EQ(nan.mean[0], 5);
}

TEST_F(CurvesTest, SeedsOfOneConfigFormAGroupAndNamesTellRunsApart) {
  const std::vector<CurveGroup> g = GroupRunsBySeed({"a", "b", "c", "d"}, {"x", "y", "x", "x"});
  ASSERT_EQ(g.size(), 2u);
  EXPECT_THAT(g[0].runs, ElementsAre(0, 2, 3));
  EXPECT_EQ(g[0].label, "a + 2 more seed(s)");
  EXPECT_THAT(g[1].runs, ElementsAre(1));
  EXPECT_EQ(g[1].label, "b");
  EXPECT_THAT(DistinctRunNames({"/s/norm/trials/c0-s0/run", "/s/batch/trials/c0-s0/run", "/s/batch/trials/c0-s1/"}),
              ElementsAre("norm/trials/c0-s0", "batch/trials/c0-s0", "c0-s1"));
  EXPECT_THAT(DistinctRunNames({"runs/a", "runs/a"}), ElementsAre("runs/a", "runs/a#2"));
}

TEST_F(CurvesTest, WritesTheReportTheRunsAndOneFigurePerColumn) {
  // a0 and a1 imitated different experts (their seeds' own): still seeds of one config.
  const std::string a0 = MakeRun("a0", 0, 0.99, 0, 5, "b-s0.pb"), a1 = MakeRun("a1", 1, 0.99, 10, 5, "b-s1.pb");
  const std::string b0 = MakeRun("b0", 0, 0.995, 100, 4);
  CurvesOptions o;
  o.run_dirs = {a0, b0, a1};
  o.out_dir = (root_ / "out").string();
  std::ostringstream out;
  ASSERT_TRUE(CurvesCommand(o, &out).ok());
  EXPECT_THAT(out.str(), HasSubstr("3 run(s), 2 config group(s), 2 figure(s)"));
  // The seeds a0 and a1 (gamma 0.99) are one group: mean of k and 10 + k is 5 + k, band +-5.
  absl::StatusOr<CsvTable> g = ReadNumericCsv(o.out_dir + "/figures/ep_return_mean100-0.csv", true);
  ASSERT_TRUE(g.ok()) << g.status();
  EXPECT_THAT(g->header, ElementsAre("x", "mean", "low", "high", "runs"));
  ASSERT_EQ(g->rows.size(), 5u);
  for (int k = 1; k <= 5; ++k) {
    EXPECT_THAT(g->rows[k - 1], ElementsAre(2048.0 * k, 5.0 + k, k, 10.0 + k, 2.0));
  }
  // b0 alone: its own line.
  absl::StatusOr<CsvTable> b = ReadNumericCsv(o.out_dir + "/figures/ep_return_mean100-1.csv", true);
  ASSERT_TRUE(b.ok()) << b.status();
  ASSERT_EQ(b->rows.size(), 4u);
  EXPECT_THAT(b->rows[3], ElementsAre(2048.0 * 4, 104.0));
  std::ifstream in(o.out_dir + "/runs.csv");
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_THAT(text, HasSubstr("a0," + a0 + ",0,0,5,10240,5\n"));
  EXPECT_THAT(text, HasSubstr("b0," + b0 + ",1,0,4,8192,104\n"));
  std::ifstream html(o.out_dir + "/index.html");
  std::string page((std::istreambuf_iterator<char>(html)), std::istreambuf_iterator<char>());
  EXPECT_THAT(page, HasSubstr("a0 + 1 more seed(s)"));
  EXPECT_THAT(page, HasSubstr("figures/ep_return_mean100"));
  // The page's table rounds for reading (runs.csv above keeps every digit).
  EXPECT_THAT(page, HasSubstr("<td>8192</td><td>104.00</td>"));
}

TEST_F(CurvesTest, ErrorsNameTheRunOrTheColumn) {
  const std::string a = MakeRun("a", 0, 0.99, 0, 3);
  fs::create_directories(root_ / "empty");
  CurvesOptions o;
  o.out_dir = (root_ / "out").string();
  o.run_dirs = {a, (root_ / "empty").string()};
  absl::Status s = CurvesCommand(o, nullptr);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("empty"));
  EXPECT_THAT(std::string(s.message()), HasSubstr("metrics.csv"));
  o.run_dirs = {a};
  o.columns = {"no_such_column"};
  s = CurvesCommand(o, nullptr);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(std::string(s.message()), HasSubstr("no_such_column"));
  o.run_dirs = {};
  EXPECT_EQ(CurvesCommand(o, nullptr).code(), absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace avdrl::evaluator
