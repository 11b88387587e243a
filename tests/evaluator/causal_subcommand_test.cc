// `avdrl-evaluator causal`: the file forms on the worked examples (tests/data/icd) (identical pag.csv), the
// trace form end to end (files, report, the section in the run's report), and every error.
#include "evaluator/causal_subcommand.h"

#include <filesystem>
#include <random>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "common/util/files.h"
#include "evaluator/html_report.h"
#include "evaluator/trace_io.h"
#include "gtest/gtest.h"
#include "tests/evaluator/causal_synthetic.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

std::string IcdExample(const std::string& name) {
  return absl::StrCat(AVDRL_SOURCE_DIR, "/tests/data/icd/", name);
}

std::vector<std::string> Lines(const std::string& text) {
  return absl::StrSplit(text, '\n', absl::SkipEmpty());
}

std::string Read(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  EXPECT_TRUE(text.ok()) << text.status();
  return text.ok() ? *text : std::string();
}

// The node names of an expected PAG file: "# rows/cols: A B C | M[i,j] = ...".
std::vector<std::string> ExpectedNames(const std::string& pag_csv) {
  std::string header = Lines(pag_csv)[0];
  absl::string_view h(header);
  EXPECT_TRUE(absl::ConsumePrefix(&h, "# rows/cols: ")) << header;
  h = h.substr(0, h.find(" |"));
  return absl::StrSplit(h, ' ');
}

// Our pag.csv against the expected one: the "# " + names line, then identical matrix rows.
void ExpectSamePag(const std::string& got_csv, const std::string& expected_csv) {
  const std::vector<std::string> got = Lines(got_csv), want = Lines(expected_csv);
  ASSERT_EQ(got.size(), want.size()) << got_csv;
  EXPECT_EQ(got[0], "# " + absl::StrJoin(ExpectedNames(expected_csv), " "));
  for (size_t i = 1; i < got.size(); ++i) EXPECT_EQ(got[i], want[i]) << "row " << i;
}

class WorkedExample : public ::testing::TestWithParam<std::string> {};

TEST_P(WorkedExample, CorrelationAndDataGiveTheExpectedPag) {
  const std::string name = GetParam();
  const std::string expected = Read(IcdExample(name + "_icd_pag.csv"));
  const std::vector<std::string> names = ExpectedNames(expected);
  // n: the samples behind the matrix, the data file's rows.
  const int64_t n = static_cast<int64_t>(Lines(Read(IcdExample(name + "_data.csv"))).size()) - 1;
  ASSERT_EQ(n, 5000);
  const std::string dir = test::TempDir(name);

  CausalCommandFlags corr;
  corr.corr = IcdExample(name + "_corr.csv");
  corr.n = absl::StrCat(n);
  corr.names = absl::StrJoin(names, ",");
  corr.out = dir + "/corr";
  std::ostringstream out;
  const absl::Status st = CausalCommand(corr, &out);
  ASSERT_TRUE(st.ok()) << st;
  ExpectSamePag(Read(dir + "/corr/pag.csv"), expected);
  EXPECT_NE(out.str().find("causal: wrote pag.csv, pag.txt, pag.dot, pag.svg and tests.json into "),
            std::string::npos);
  EXPECT_NE(out.str().find(Read(dir + "/corr/pag.txt")), std::string::npos);
  for (const char* f : {"pag.txt", "pag.dot", "pag.svg", "tests.json"}) {
    EXPECT_TRUE(fs::exists(fs::path(dir) / "corr" / f)) << f;
  }

  CausalCommandFlags data;
  data.data = IcdExample(name + "_data.csv");
  data.alpha = "0.01";
  data.out = dir + "/data";
  ASSERT_TRUE(CausalCommand(data, nullptr).ok());
  ExpectSamePag(Read(dir + "/data/pag.csv"), expected);
}

INSTANTIATE_TEST_SUITE_P(Shared, WorkedExample,
                         ::testing::Values("w1_chain", "w2_discriminating_path",
                                           "w3_latent_bidirected", "w4_y_structure"));

TEST(CausalCommand, TemporalSeries) {
  const std::string dir = test::TempDir("series");
  std::mt19937_64 rng(5);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::string csv = "X,Y\n";
  double x = 0;
  for (int t = 0; t < 500; ++t) {
    const double prev = x;
    x = 0.8 * prev + normal(rng);
    absl::StrAppend(&csv, x, ",", 0.8 * prev + normal(rng), "\n");
  }
  ASSERT_TRUE(WriteFileAtomic(dir + "/series.csv", csv).ok());
  CausalCommandFlags f;
  f.temporal = true;
  f.series = dir + "/series.csv";
  f.window = "2";
  f.out = dir + "/out";
  ASSERT_TRUE(CausalCommand(f, nullptr).ok());
  EXPECT_EQ(Lines(Read(dir + "/out/pag.csv"))[0], "# X_t Y_t X_t-1 Y_t-1");
  EXPECT_NE(Read(dir + "/out/tests.json").find("\"algorithm\": \"ts-icd\""), std::string::npos);
}

TEST(CausalCommand, FileFlagsBecomeTheLibrarysTypedOptions) {
  CausalCommandFlags f;
  f.corr = "r.csv";
  f.n = "50";
  f.names = "A,B";
  f.alpha = "0.05";
  f.out = "o";
  f.dot = "mydot";
  absl::StatusOr<causal::CausalCommandOptions> o = CausalFileOptions(f);
  ASSERT_TRUE(o.ok()) << o.status();
  EXPECT_EQ(o->corr_path, "r.csv");
  EXPECT_EQ(o->num_samples, 50);
  EXPECT_EQ(o->names, (std::vector<std::string>{"A", "B"}));
  EXPECT_EQ(o->alpha, 0.05);
  EXPECT_EQ(o->out_dir, "o");
  EXPECT_EQ(o->dot_program, "mydot");
  EXPECT_FALSE(o->temporal);
  // The same flags through the argv parser give the same options.
  absl::StatusOr<causal::CausalCommandOptions> p = causal::ParseCausalCommandArgs(
      {"--corr", "r.csv", "--n", "50", "--names", "A,B", "--alpha", "0.05", "--out", "o"});
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->num_samples, o->num_samples);
  EXPECT_EQ(p->names, o->names);
  CausalCommandFlags t;
  t.temporal = true;
  t.series = "s.csv";
  t.window = "3";
  t.out = "o";
  absl::StatusOr<causal::CausalCommandOptions> to = CausalFileOptions(t);
  ASSERT_TRUE(to.ok()) << to.status();
  EXPECT_TRUE(to->temporal);
  EXPECT_EQ(to->window, 3);
  EXPECT_EQ(to->series_path, "s.csv");
  // One set of rules: a bad value or combination is the library's error.
  t.window = "1";
  EXPECT_NE(std::string(CausalFileOptions(t).status().message()).find("--window must be an integer >= 2"),
            std::string::npos);
  t.window = "3";
  t.n = "5";
  EXPECT_NE(std::string(CausalFileOptions(t).status().message()).find("--temporal takes --series and --window"),
            std::string::npos);
  causal::CausalCommandOptions bad;
  bad.out_dir = "o";
  bad.corr_path = "r.csv";
  EXPECT_NE(std::string(causal::CheckCausalCommandOptions(bad).message()).find("--corr needs --n N"),
            std::string::npos);
}

void ExpectError(const CausalCommandFlags& f, absl::StatusCode code, const std::string& text) {
  const absl::Status st = CausalCommand(f, nullptr);
  EXPECT_EQ(st.code(), code) << st;
  EXPECT_NE(st.message().find(text), std::string::npos) << st;
}

TEST(CausalCommand, FileFormErrors) {
  const std::string dir = test::TempDir("ferr");
  CausalCommandFlags f;
  f.out = dir + "/o";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "give exactly one of --data X.csv or --corr R.csv");
  f.data = IcdExample("w1_chain_data.csv");
  f.corr = IcdExample("w1_chain_corr.csv");
  ExpectError(f, absl::StatusCode::kInvalidArgument, "give exactly one of --data X.csv or --corr R.csv");
  f.data.reset();
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--corr needs --n N");
  f.n = "many";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--n must be a positive integer, got 'many'");
  f.n = "5000";
  f.alpha = "2";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--alpha must be a number in (0, 1), got '2'");
  f.alpha.reset();
  f.names = "A,B";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--names has 2 names for a 3-variable matrix");
  f.names.reset();
  f.head = "1";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--head needs --trace");
  f.head.reset();
  f.out.reset();
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--out DIR is required");
  CausalCommandFlags t;
  t.temporal = true;
  t.series = IcdExample("w1_chain_data.csv");
  t.out = dir + "/t";
  ExpectError(t, absl::StatusCode::kInvalidArgument, "--temporal needs --window W");
  t.window = "1";
  ExpectError(t, absl::StatusCode::kInvalidArgument, "--window must be an integer >= 2, got '1'");
  CausalCommandFlags missing;
  missing.data = dir + "/missing.csv";
  missing.out = dir + "/m";
  EXPECT_FALSE(CausalCommand(missing, nullptr).ok());
  // A correlation matrix that is not symmetric.
  ASSERT_TRUE(WriteFileAtomic(dir + "/asym.csv", "1,0.5\n0.4,1\n").ok());
  CausalCommandFlags asym;
  asym.corr = dir + "/asym.csv";
  asym.n = "100";
  asym.out = dir + "/a";
  ExpectError(asym, absl::StatusCode::kInvalidArgument, "symmetric");
  // Without Graphviz: NotFound, the other four files written.
  CausalCommandFlags nodot;
  nodot.corr = IcdExample("w1_chain_corr.csv");
  nodot.n = "5000";
  nodot.out = dir + "/nodot";
  nodot.dot = "avdrl-no-such-dot";
  ExpectError(nodot, absl::StatusCode::kNotFound, "avdrl-no-such-dot");
  EXPECT_TRUE(fs::exists(dir + "/nodot/pag.csv"));
}

// A run folder with a trace (a Y-structure before left changes from the right lane, see
// causality_test.cc) and a stand-in for the run's report.
std::string MakeRunFolder(const std::string& dir, int heads = 2) {
  Trace trace;
  trace.header = test::MakeHeader(heads, 0.2);
  std::mt19937_64 rng(7);
  for (int k = 0; k < 12; ++k) {
    std::vector<int> lanes(81, 1);
    for (int t = 0; t < 50; ++t) lanes[t] = 2;
    proto::EpisodeTrace ep = test::LaneEpisode(k, lanes, heads, 0.2);
    for (int t = 0; t < 80 && heads > 0; ++t) {
      test::SlotWeights e = test::Noise(&rng), w{};
      w[sim::kSlotLeftLeader] = e[sim::kSlotLeftLeader];
      w[sim::kSlotLeftFollower] = e[sim::kSlotLeftFollower];
      w[sim::kSlotEgo] = 0.8 * w[sim::kSlotLeftLeader] + 0.8 * w[sim::kSlotLeftFollower] + e[sim::kSlotEgo];
      w[sim::kSlotLeader] = 0.9 * w[sim::kSlotEgo] + e[sim::kSlotLeader];
      w[sim::kSlotFollower] = e[sim::kSlotFollower];
      test::SetAttention(&ep, t, 0, w);
    }
    trace.episodes.push_back(std::move(ep));
  }
  const std::string run = dir + "/run";
  fs::create_directories(run);
  EXPECT_TRUE(WriteTrace(run + "/" + kTraceFileName, trace).ok());
  HtmlReport report("avdrl evaluation: test");
  report.Section("Driving metrics");
  EXPECT_TRUE(WriteFileAtomic(run + "/index.html", report.Render()).ok());
  return run;
}

TEST(CausalCommand, TraceFormEndToEnd) {
  const std::string dir = test::TempDir("trace");
  const std::string run = MakeRunFolder(dir);
  CausalCommandFlags f;
  f.trace = run;
  f.alpha = "0.0001";
  f.out = run + "/causal";
  std::ostringstream out;
  const absl::Status st = CausalCommand(f, &out);
  ASSERT_TRUE(st.ok()) << st;
  EXPECT_NE(out.str().find(
                "causal: ego-attention v0, 12 episodes, head 1, alpha 0.0001, attention correlation"),
            std::string::npos) << out.str();
  EXPECT_NE(out.str().find("spatial  left_right_to_middle   n = 600    ego --> leader; ego <-o "
                           "left_leader; ego <-o left_follower"),
            std::string::npos) << out.str();
  EXPECT_NE(out.str().find("temporal left_right_to_middle   n = 12     too few samples: 12 lane changes"),
            std::string::npos) << out.str();
  for (const char* file : {"index.html", "causal_summary.csv", "causal_edges.csv",
                           "spatial_left_right_to_middle/pag.csv", "spatial_left_right_to_middle/tests.json",
                           "spatial_left_right_to_middle/correlation.csv"}) {
    EXPECT_TRUE(fs::exists(fs::path(run) / "causal" / file)) << file;
  }
  const std::string report = Read(run + "/causal/index.html");
  EXPECT_NE(report.find("<title>avdrl causality: ego-attention v0</title>"), std::string::npos);
  EXPECT_NE(report.find("ego --&gt; leader"), std::string::npos);
  // The run's report got a section linking the causality report.
  const std::string run_report = Read(run + "/index.html");
  EXPECT_NE(run_report.find(kCausalSectionBegin), std::string::npos);
  EXPECT_NE(run_report.find("href=\"causal/index.html\""), std::string::npos);
  EXPECT_NE(run_report.find("<h2>Driving metrics</h2>"), std::string::npos);
  EXPECT_LT(run_report.find(kCausalSectionEnd), run_report.find("</body>"));
  // Again: the section is replaced, not added.
  ASSERT_TRUE(CausalCommand(f, nullptr).ok());
  const std::string again = Read(run + "/index.html");
  EXPECT_EQ(again, run_report);

  // The spatial graph can be reproduced from its correlation.csv with the file form.
  CausalCommandFlags corr;
  corr.corr = run + "/causal/spatial_left_right_to_middle/correlation.csv";
  corr.n = "600";
  corr.names = "ego,leader,follower,left_leader,left_follower";
  corr.alpha = "0.0001";
  corr.out = dir + "/again";
  ASSERT_TRUE(CausalCommand(corr, nullptr).ok());
  EXPECT_EQ(Read(dir + "/again/pag.csv"), Read(run + "/causal/spatial_left_right_to_middle/pag.csv"));
  EXPECT_EQ(Read(dir + "/again/tests.json"),
            Read(run + "/causal/spatial_left_right_to_middle/tests.json"));

  // Outside the run folder: its report is left alone; a trace file works as well.
  const std::string before = Read(run + "/index.html");
  CausalCommandFlags elsewhere;
  elsewhere.trace = run + "/trace.pb";
  elsewhere.head = "2";
  elsewhere.correlation = "pearson";
  elsewhere.out = dir + "/elsewhere";
  ASSERT_TRUE(CausalCommand(elsewhere, nullptr).ok());
  EXPECT_TRUE(fs::exists(dir + "/elsewhere/index.html"));
  EXPECT_EQ(Read(run + "/index.html"), before);
  EXPECT_NE(Read(dir + "/elsewhere/index.html").find("Pearson correlation of the samples"), std::string::npos);
}

TEST(CausalCommand, TraceFormErrors) {
  const std::string dir = test::TempDir("terr");
  const std::string run = MakeRunFolder(dir);
  CausalCommandFlags f;
  f.trace = run;
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--out DIR is required");
  f.out = run;
  ExpectError(f, absl::StatusCode::kInvalidArgument, "is the run folder itself");
  f.out = run + "/";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "is the run folder itself");
  f.out = run + "/causal";
  f.data = "x.csv";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--trace analyses a trace; --data belongs to");
  f.data.reset();
  f.temporal = true;
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--temporal belongs to");
  f.temporal = false;
  f.head = "0";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--head must be an integer >= 1, got '0'");
  f.head = "3";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--head 3 is not a head of this model (heads 1..2)");
  f.head.reset();
  f.correlation = "spearman";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--correlation must be 'attention' or 'pearson'");
  f.correlation.reset();
  f.alpha = "x";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--alpha must be a number, got 'x'");
  f.alpha = "0";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--alpha must be in (0, 1), got 0");
  f.alpha.reset();
  f.spatial_window_s = "ten";
  ExpectError(f, absl::StatusCode::kInvalidArgument, "--spatial-window-s must be a number, got 'ten'");
  f.spatial_window_s.reset();
  f.trace = dir + "/nowhere";
  ExpectError(f, absl::StatusCode::kNotFound, "nowhere");
  // A baseline's trace has no attention.
  const std::string baseline = MakeRunFolder(dir + "/baseline", 0);
  f.trace = baseline;
  f.out = baseline + "/causal";
  ExpectError(f, absl::StatusCode::kFailedPrecondition, "no attention weights");
  // A file that is not a trace.
  ASSERT_TRUE(WriteFileAtomic(dir + "/not_a_trace.pb", "hello").ok());
  f.trace = dir + "/not_a_trace.pb";
  f.out = dir + "/x";
  EXPECT_EQ(CausalCommand(f, nullptr).code(), absl::StatusCode::kInvalidArgument);
}

TEST(EmbedCausalSection, InsertsThenReplaces) {
  const std::string page = "<html><body><h2>Run</h2></body></html>";
  const std::string one = absl::StrCat(kCausalSectionBegin, "\nA\n", kCausalSectionEnd, "\n");
  absl::StatusOr<std::string> a = EmbedCausalSection(page, one);
  ASSERT_TRUE(a.ok());
  EXPECT_EQ(*a, absl::StrCat("<html><body><h2>Run</h2>", one, "</body></html>"));
  const std::string two = absl::StrCat(kCausalSectionBegin, "\nB\n", kCausalSectionEnd, "\n");
  absl::StatusOr<std::string> b = EmbedCausalSection(*a, two);
  ASSERT_TRUE(b.ok());
  EXPECT_EQ(*b, absl::StrCat("<html><body><h2>Run</h2>", two, "</body></html>"));
  EXPECT_EQ(EmbedCausalSection("no page", one).status().code(), absl::StatusCode::kFailedPrecondition);
}

}  // namespace
}  // namespace avdrl::evaluator
