// Figures through the real gnuplot: every script the evaluator writes must render. Skipped where
// gnuplot is not installed (scripts/setup.sh installs it).
#include "evaluator/gnuplot.h"

#include <filesystem>

#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "evaluator/commands.h"
#include "evaluator/explain_report.h"
#include "evaluator/html_report.h"
#include "gtest/gtest.h"
#include "tests/evaluator/synthetic_trace.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

TEST(RunProcess, ExitStatusOutputAndTimeout) {
  std::string out;
  EXPECT_TRUE(RunProcess({"sh", "-c", "echo hello; echo err >&2"}, "", milliseconds(5000), &out).ok());
  EXPECT_EQ(out, "hello\nerr\n");
  absl::Status st = RunProcess({"sh", "-c", "echo broken; exit 3"}, "", milliseconds(5000), &out);
  EXPECT_EQ(st.code(), absl::StatusCode::kInternal);
  EXPECT_NE(st.message().find("exit 3"), std::string::npos) << st;
  EXPECT_NE(st.message().find("broken"), std::string::npos) << st;
  st = RunProcess({"sleep", "10"}, "", milliseconds(200), &out);
  EXPECT_EQ(st.code(), absl::StatusCode::kDeadlineExceeded) << st;
  st = RunProcess({"avdrl-no-such-program"}, "", milliseconds(1000), &out);
  EXPECT_FALSE(st.ok());
  const std::string dir = test::TempDir("cwd");
  EXPECT_TRUE(RunProcess({"sh", "-c", "pwd"}, dir, milliseconds(5000), &out).ok());
  EXPECT_EQ(fs::canonical(out.substr(0, out.size() - 1)), fs::canonical(dir));
}

TEST(Gnuplot, Quote) {
  EXPECT_EQ(GnuplotQuote("a'b"), "'a''b'");
  EXPECT_EQ(GnuplotQuote("left_leader"), "'left_leader'");
}

// Every NAME.gp in dir has a non-empty NAME.svg and NAME.png.
void ExpectAllRendered(const std::string& dir) {
  int scripts = 0;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.path().extension() != ".gp") continue;
    ++scripts;
    for (const char* ext : {".svg", ".png"}) {
      fs::path out = entry.path();
      out.replace_extension(ext);
      EXPECT_TRUE(fs::exists(out) && fs::file_size(out) > 1000) << out;
    }
  }
  EXPECT_GT(scripts, 0) << dir;
  absl::StatusOr<std::string> html = ReadFile(dir + "/index.html");
  if (html.ok()) {
    EXPECT_EQ(html->find("was not rendered"), std::string::npos) << dir;
  }
}

class GnuplotFigures : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!FigureRenderer().available()) GTEST_SKIP() << "gnuplot is not installed";
  }
};

TEST_F(GnuplotFigures, ExplainabilityFiguresRender) {
  Explainer ex(test::MakeHeader(test::kHeads, test::kDt), ExplainOptions{});
  for (const proto::EpisodeTrace& ep : test::SyntheticEpisodes()) ex.AddEpisode(ep);
  const std::string dir = test::TempDir("explain");
  FigureRenderer renderer;
  HtmlReport report("explain");
  ASSERT_TRUE(WriteExplainability(ex, dir, &renderer, &report, "").ok());
  ASSERT_TRUE(WriteFileAtomic(dir + "/index.html", report.Render()).ok());
  ExpectAllRendered(dir);
  // Subtypes without data still give a full grid (an empty panel, not a failed script).
  EXPECT_TRUE(fs::exists(dir + "/spatial_h1.png"));
}

TEST_F(GnuplotFigures, RunCompareAndCurveFiguresRender) {
  const std::string dir = test::TempDir("all");
  std::vector<std::string> runs;
  for (int heads : {0, 2}) {
    RunCommandOptions o;
    o.checkpoint = absl::StrCat(dir, "/c", heads, ".pb");
    ASSERT_TRUE(WriteBinaryProtoFile(o.checkpoint, test::MakeCheckpoint(heads, 4)).ok());
    o.out_dir = absl::StrCat(dir, "/m", heads);
    o.eval.episodes = 3;
    o.eval.threads = 1;
    o.eval.progress = false;
    ASSERT_TRUE(RunCommand(o, nullptr).ok());
    ExpectAllRendered(o.out_dir);
    if (heads > 0) ExpectAllRendered(o.out_dir + "/explain");
    runs.push_back(o.out_dir);
  }
  CompareCommandOptions c;
  c.run_dirs = runs;
  c.out_dir = dir + "/compare";
  c.compare.labels = {"base'line", "two heads"};  // a quote must survive into gnuplot
  ASSERT_TRUE(CompareCommand(c, nullptr).ok());
  ExpectAllRendered(c.out_dir);

  test::FakeLearner learner([](const proto::Envelope& req) -> std::optional<proto::Envelope> {
    proto::Envelope reply;
    if (req.has_get_status()) {
      reply.mutable_status()->set_done(true);
      reply.mutable_status()->set_last_checkpoint_version(7);
      return reply;
    }
    *reply.mutable_checkpoint()->mutable_checkpoint() = test::MakeCheckpoint(1);
    return reply;
  });
  FollowCommandOptions f;
  f.learner = learner.endpoint();
  f.out_dir = dir + "/follow";
  f.poll = milliseconds(10);
  f.eval.episodes = 2;
  f.eval.progress = false;
  f.eval.write_trace = false;
  f.eval.explain = false;
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  ExpectAllRendered(f.out_dir);
}

}  // namespace
}  // namespace avdrl::evaluator
