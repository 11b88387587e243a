// The study over seeds: Welch's test against hand-computed values (p by numerical integration of
// the t density), the hierarchical bootstrap against its limits and the ordinary bootstrap,
// grouping by <model>-s<seed>, and the files against plain means of synthetic runs.
#include "evaluator/study.h"

#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>

#include <unistd.h>

#include "gtest/gtest.h"

namespace avdrl::evaluator {
namespace {

TEST(WelchTest, MatchesTheHandComputedExample) {
  // a = 1..5, b = 2, 4, ..., 10: diff 3, se = sqrt(2.5 / 5 + 10 / 5) = sqrt(2.5),
  // df = 2.5^2 / (0.5^2 / 4 + 2^2 / 4) = 5.8823529..., t = 3 / sqrt(2.5) = 1.8973666...;
  // p = 0.1075312 (twice the t density's tail integral, Simpson's rule).
  const std::vector<double> a = {1, 2, 3, 4, 5}, b = {2, 4, 6, 8, 10};
  const WelchResult w = WelchTest(a, b);
  EXPECT_DOUBLE_EQ(w.diff, 3);
  EXPECT_NEAR(w.se, std::sqrt(2.5), 1e-12);
  EXPECT_NEAR(w.df, 6.25 / 1.0625, 1e-12);
  EXPECT_NEAR(w.t, 1.8973665961010275, 1e-12);
  EXPECT_NEAR(w.p, 0.10753119, 1e-6);
  const double q = StudentTQuantile(0.975, w.df);
  EXPECT_NEAR(w.lo, 3 - q * std::sqrt(2.5), 1e-12);
  EXPECT_NEAR(w.hi, 3 + q * std::sqrt(2.5), 1e-12);
  EXPECT_LT(w.lo, 0);  // p > 0.05: the interval holds 0
  // The other way round flips the sign only.
  const WelchResult r = WelchTest(b, a);
  EXPECT_DOUBLE_EQ(r.diff, -3);
  EXPECT_NEAR(r.p, w.p, 1e-12);
}

TEST(WelchTest, ConstantSamplesAndTooFewSeeds) {
  const std::vector<double> zeros = {0, 0, 0}, ones = {1, 1, 1};
  WelchResult w = WelchTest(zeros, zeros);
  EXPECT_EQ(w.diff, 0);
  EXPECT_EQ(w.p, 1);
  EXPECT_EQ(w.lo, 0);
  EXPECT_EQ(w.hi, 0);
  w = WelchTest(zeros, ones);
  EXPECT_EQ(w.diff, 1);
  EXPECT_TRUE(std::isnan(w.p)) << "no spread: no test";
  w = WelchTest(std::vector<double>{1}, ones);
  EXPECT_TRUE(std::isnan(w.lo));
}

TEST(HierarchicalBootstrapTest, LimitsAndTheOrdinaryBootstrap) {
  // Constant values: the interval is the point.
  const std::vector<std::vector<double>> constant = {{0.5, 0.5}, {0.5}, {0.5, 0.5, 0.5}};
  Interval c = HierarchicalBootstrap(constant, nullptr, 500, 3);
  EXPECT_EQ(c.lo, 0.5);
  EXPECT_EQ(c.hi, 0.5);
  // 0/1 values: inside [0, 1]; all zero: [0, 0].
  std::vector<std::vector<double>> rates = {{0, 0, 1, 0}, {0, 0, 0, 0}, {1, 0, 0, 0}, {0, 0, 0, 1}};
  Interval r = HierarchicalBootstrap(rates, nullptr, 2000, 5);
  EXPECT_GE(r.lo, 0);
  EXPECT_LE(r.hi, 1);
  EXPECT_LT(r.lo, 3.0 / 16);
  EXPECT_GT(r.hi, 3.0 / 16);
  const std::vector<std::vector<double>> none = {{0, 0}, {0, 0, 0}};
  Interval z = HierarchicalBootstrap(none, nullptr, 500, 5);
  EXPECT_EQ(z.lo, 0);
  EXPECT_EQ(z.hi, 0);
  // Deterministic for a seed, different for another.
  Interval again = HierarchicalBootstrap(rates, nullptr, 2000, 5);
  EXPECT_EQ(again.lo, r.lo);
  EXPECT_EQ(again.hi, r.hi);
  // Groups of one value: the ordinary bootstrap of a mean, whose 95% interval for 400 standard
  // normal draws is close to +-1.96 sd / sqrt(n).
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0, 1);
  std::vector<std::vector<double>> single;
  double sum = 0, sq = 0;
  for (int i = 0; i < 400; ++i) {
    const double v = normal(rng);
    single.push_back({v});
    sum += v;
    sq += v * v;
  }
  const double mean = sum / 400, sd = std::sqrt((sq - 400 * mean * mean) / 399);
  Interval b = HierarchicalBootstrap(single, nullptr, 20000, 2);
  const double half = 1.96 * sd / 20;
  EXPECT_NEAR(b.lo, mean - half, 0.1 * half);
  EXPECT_NEAR(b.hi, mean + half, 0.1 * half);
  // A difference of a sample with itself is centred on 0.
  Interval d = HierarchicalBootstrap(rates, &rates, 4000, 9);
  EXPECT_LT(d.lo, 0);
  EXPECT_GT(d.hi, 0);
  EXPECT_NEAR(d.lo, -d.hi, 0.05);
}

RunResult FakeRun(const std::string& label, std::vector<double> returns, std::vector<bool> crashes) {
  RunResult r;
  r.label = label;
  r.dir = "/runs/" + label;
  for (size_t i = 0; i < returns.size(); ++i) {
    EpisodeMetrics e;
    e.episode = static_cast<int>(i);
    e.seed = 1000 + i;
    e.episode_return = returns[i];
    e.crashed = crashes[i];
    e.distance_m = 10 * returns[i];
    e.mean_speed_mps = 20;
    e.min_ttc_s = 5;
    r.episodes.push_back(e);
  }
  return r;
}

TEST(StudyTest, LabelsGroupIntoModelsBySeed) {
  EXPECT_EQ(*ParseSeedLabel("attention2-s3"), std::make_pair(std::string("attention2"), 3));
  EXPECT_EQ(*ParseSeedLabel("my-model-s10"), std::make_pair(std::string("my-model"), 10));
  for (const char* bad : {"baseline", "baseline-s", "-s3", "baseline-sx", "baseline-s1a"}) {
    EXPECT_FALSE(ParseSeedLabel(bad).ok()) << bad;
  }
  std::vector<RunResult> runs = {FakeRun("b-s1", {1}, {false}), FakeRun("a-s2", {1}, {false}),
                                 FakeRun("b-s0", {1}, {false}), FakeRun("a-s0", {1}, {false})};
  absl::StatusOr<std::vector<StudyModel>> m = GroupBySeed(runs);
  ASSERT_TRUE(m.ok()) << m.status();
  ASSERT_EQ(m->size(), 2u);
  EXPECT_EQ((*m)[0].name, "b");  // the order models first appear in
  EXPECT_EQ((*m)[0].seeds, (std::vector<int>{0, 1}));
  EXPECT_EQ((*m)[0].runs[0].label, "b-s0");
  EXPECT_EQ((*m)[1].seeds, (std::vector<int>{0, 2}));
  runs.push_back(FakeRun("a-s2", {1}, {false}));
  absl::StatusOr<std::vector<StudyModel>> dup = GroupBySeed(runs);
  ASSERT_FALSE(dup.ok());
  EXPECT_NE(std::string(dup.status().message()).find("seed 2 of 'a' is given twice"), std::string::npos);
}

TEST(StudyTest, FilesHoldTheSeedMeansAndTheirStatistics) {
  // Reference: seed means of the return 10, 20, 30; the other model 40, 50, 60 (each the mean of
  // two episodes). Crash rates: 0.5, 0, 0 and 0, 0, 0.
  std::vector<RunResult> runs = {
      FakeRun("base-s0", {5, 15}, {true, false}),  FakeRun("base-s1", {20, 20}, {false, false}),
      FakeRun("base-s2", {30, 30}, {false, false}), FakeRun("att-s0", {40, 40}, {false, false}),
      FakeRun("att-s1", {45, 55}, {false, false}),  FakeRun("att-s2", {60, 60}, {false, false})};
  absl::StatusOr<std::vector<StudyModel>> models = GroupBySeed(runs);
  ASSERT_TRUE(models.ok());
  StudyOptions o;
  o.bootstrap_replicates = 2000;
  const SeedStat ret = ComputeSeedStat((*models)[0], Metric::kReturn, o);
  EXPECT_DOUBLE_EQ(ret.mean, 20);
  EXPECT_DOUBLE_EQ(ret.sd, 10);
  EXPECT_STREQ(ret.method, "t");
  EXPECT_NEAR(ret.hi - 20, StudentTQuantile(0.975, 2) * 10 / std::sqrt(3.0), 1e-9);
  const SeedStat crash = ComputeSeedStat((*models)[0], Metric::kCrashRate, o);
  EXPECT_NEAR(crash.mean, 0.5 / 3, 1e-12);
  EXPECT_STREQ(crash.method, "hierarchical_bootstrap");
  EXPECT_GE(crash.lo, 0);
  EXPECT_LE(crash.hi, 1);
  const SeedDifference d = ComputeSeedDifference((*models)[0], (*models)[1], Metric::kReturn, o);
  EXPECT_DOUBLE_EQ(d.welch.diff, 30);
  const WelchResult oracle = WelchTest(std::vector<double>{10, 20, 30}, std::vector<double>{40, 50, 60});
  EXPECT_EQ(d.welch.p, oracle.p);
  EXPECT_EQ(d.lo, oracle.lo);

  const std::string out = ::testing::TempDir() + "/avdrl_study_" + std::to_string(getpid());
  std::filesystem::remove_all(out);
  FigureRenderer renderer("/nonexistent/gnuplot");  // figures are optional
  std::string table;
  ASSERT_TRUE(WriteStudy(*models, std::nullopt, out, o, &renderer, &table).ok());
  std::ifstream in(out + "/seed_means.csv");
  std::string header, first;
  std::getline(in, header);
  std::getline(in, first);
  EXPECT_EQ(header.substr(0, 30), "model,seed,ttc_below_1s_ratio,");
  // TTC ratio 0, min TTC 5, speed 20, distance 100, crash rate 0.5, off-road 0, return 10, lane
  // changes 0: the plain means of base-s0's two episodes.
  EXPECT_EQ(first, "base,0,0,5,20,100,0.5,0,10,0");
  EXPECT_NE(table.find("| base | 3 |"), std::string::npos) << table;
  EXPECT_TRUE(std::filesystem::exists(out + "/seed_differences.csv"));
  EXPECT_TRUE(std::filesystem::exists(out + "/index.html"));

  // Runs on other episodes, and a model with one seed, are refused.
  std::vector<StudyModel> other = *models;
  other[1].runs[0].episodes[0].seed = 77;
  EXPECT_FALSE(WriteStudy(other, std::nullopt, out, o, &renderer, &table).ok());
  std::vector<StudyModel> one = *models;
  one[1].runs.resize(1);
  one[1].seeds.resize(1);
  absl::Status s = WriteStudy(one, std::nullopt, out, o, &renderer, &table);
  EXPECT_NE(std::string(s.message()).find("has 1 seed(s)"), std::string::npos) << s;
  std::filesystem::remove_all(out);
}

TEST(StudyTest, TheTrainingReturnIsTheMeanOverPpoRowsWithTheLaterRowOfAVersion) {
  const std::string dir = ::testing::TempDir() + "/avdrl_study_run_" + std::to_string(getpid());
  std::filesystem::create_directories(dir);
  // Version 1 imitation (left out), 2 PPO before any episode (NaN, left out), 3 and 4 PPO, then a
  // resume that redoes version 4 with another value (the later row wins).
  std::ofstream(dir + "/metrics.csv") << "policy_version,phase,ep_return_mean100\n"
                                         "1,1,50\n2,2,nan\n3,2,10\n4,2,20\n4,2,30\n";
  absl::StatusOr<double> r = MeanTrainingReturn(dir);
  ASSERT_TRUE(r.ok()) << r.status();
  EXPECT_DOUBLE_EQ(*r, 20);  // (10 + 30) / 2
  std::ofstream(dir + "/metrics.csv") << "policy_version,phase\n1,2\n";
  EXPECT_FALSE(MeanTrainingReturn(dir).ok());
  EXPECT_FALSE(MeanTrainingReturn(dir + "/missing").ok());
  std::filesystem::remove_all(dir);
}

TEST(StudyTest, TheTrainingReturnOverSeedsIsWrittenAndShownInThePage) {
  std::vector<RunResult> runs = {
      FakeRun("base-s0", {5, 15}, {false, false}), FakeRun("base-s1", {20, 20}, {false, false}),
      FakeRun("base-s2", {30, 30}, {false, false}), FakeRun("att-s0", {40, 40}, {false, false}),
      FakeRun("att-s1", {45, 55}, {false, false}),  FakeRun("att-s2", {60, 60}, {false, false})};
  absl::StatusOr<std::vector<StudyModel>> models = GroupBySeed(runs);
  ASSERT_TRUE(models.ok());
  const std::string root = ::testing::TempDir() + "/avdrl_study_runs_" + std::to_string(getpid());
  const std::string out = root + "/study";
  std::filesystem::remove_all(root);
  // Training returns: base 100, 110, 120 (mean 110); att 130, 140, 150 (mean 140).
  const std::pair<const char*, int> returns[] = {{"base-s0", 100}, {"base-s1", 110}, {"base-s2", 120},
                                                 {"att-s0", 130},  {"att-s1", 140},  {"att-s2", 150}};
  for (const auto& [name, r] : returns) {
    std::filesystem::create_directories(root + "/" + name);
    std::ofstream(root + "/" + name + "/metrics.csv")
        << "policy_version,phase,ep_return_mean100\n1,2," << r - 5 << "\n2,2," << r + 5 << "\n";
  }
  StudyOptions o;
  o.bootstrap_replicates = 200;
  o.runs_root = root;
  FigureRenderer renderer("/nonexistent/gnuplot");
  std::string table;
  ASSERT_TRUE(WriteStudy(*models, std::nullopt, out, o, &renderer, &table).ok());
  std::ifstream csv(out + "/training_return.csv");
  std::stringstream text;
  text << csv.rdbuf();
  EXPECT_EQ(text.str(),
            "model,seed,mean_training_return\nbase,0,100\nbase,1,110\nbase,2,120\natt,0,130\natt,1,140\n"
            "att,2,150\n");
  const WelchResult w = WelchTest(std::vector<double>{100, 110, 120}, std::vector<double>{130, 140, 150});
  EXPECT_DOUBLE_EQ(w.diff, 30);
  std::ifstream page_in(out + "/index.html");
  std::stringstream page;
  page << page_in.rdbuf();
  EXPECT_NE(page.str().find("Training return over seeds"), std::string::npos);
  EXPECT_NE(page.str().find("training_differences.csv"), std::string::npos);
  // The page's cells are the printed table's.
  const MeanCi base = MeanConfidenceInterval(std::vector<double>{100, 110, 120});
  EXPECT_NE(table.find("| base | 3 | 110 ["), std::string::npos) << table;
  EXPECT_NE(page.str().find("110 ["), std::string::npos);
  EXPECT_DOUBLE_EQ(base.mean, 110);
  // A missing run folder is an error naming it.
  std::filesystem::remove_all(root + "/att-s2");
  const absl::Status s = WriteStudy(*models, std::nullopt, out, o, &renderer, &table);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(std::string(s.message()).find("att-s2"), std::string::npos) << s;
  std::filesystem::remove_all(root);
}

}  // namespace
}  // namespace avdrl::evaluator
