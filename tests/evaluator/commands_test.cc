#include "evaluator/commands.h"

#include <filesystem>
#include <sstream>

#include "common/rl/checkpoint.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "evaluator/trace_io.h"
#include "gtest/gtest.h"
#include "tests/evaluator/synthetic_trace.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;
using std::chrono::milliseconds;

EvaluationOptions FastEval(int episodes) {
  EvaluationOptions e;
  e.episodes = episodes;
  e.seed = 11;
  e.threads = 2;
  e.progress = false;
  e.gnuplot = "avdrl-no-such-gnuplot";  // figures stay scripts; tests do not depend on gnuplot
  return e;
}

std::string WriteCheckpoint(const std::string& dir, int heads, uint64_t seed) {
  const std::string path = dir + "/checkpoint.pb";
  EXPECT_TRUE(WriteBinaryProtoFile(path, test::MakeCheckpoint(heads, seed)).ok());
  return path;
}

TEST(Commands, RunWritesEveryOutput) {
  const std::string dir = test::TempDir("run");
  RunCommandOptions o;
  o.checkpoint = WriteCheckpoint(dir, 2, 1);
  o.out_dir = dir + "/eval";
  o.eval = FastEval(3);
  o.eval.trace_csv = true;
  o.eval.label = "two-head";
  std::ostringstream out;
  ASSERT_TRUE(RunCommand(o, &out).ok());
  for (const char* f : {"episodes.csv", "summary.json", "run_info.pbtxt", "trace.pb", "trace.csv",
                        "index.html", "metrics.gp", "fig6_metrics.csv", "explain/lane_changes.csv",
                        "explain/head_summary.csv", "explain/spatial_h2.gp"}) {
    EXPECT_TRUE(fs::exists(fs::path(o.out_dir) / f)) << f;
  }
  EXPECT_NE(out.str().find("two-head: 3 episodes"), std::string::npos) << out.str();
  absl::StatusOr<Trace> trace = ReadTrace(o.out_dir + "/trace.pb");
  ASSERT_TRUE(trace.ok()) << trace.status();
  EXPECT_EQ(trace->episodes.size(), 3u);
  EXPECT_EQ(trace->header.attention_heads(), 2);
  EXPECT_EQ(trace->header.seed(), 11u);
  proto::RunInfo info;
  ASSERT_TRUE(ReadTextProtoFile(o.out_dir + "/run_info.pbtxt", &info).ok());
  EXPECT_EQ(info.label(), "two-head");
  EXPECT_EQ(info.checkpoint().policy_version(), 7);
  // explain on the recorded trace reproduces the run's metrics.
  ExplainCommandOptions e;
  e.trace = o.out_dir;
  e.out_dir = dir + "/explained";
  e.gnuplot = "avdrl-no-such-gnuplot";
  ASSERT_TRUE(ExplainCommand(e, nullptr).ok());
  absl::StatusOr<std::string> a = ReadFile(o.out_dir + "/episodes.csv");
  absl::StatusOr<std::string> b = ReadFile(e.out_dir + "/episodes.csv");
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ(*a, *b);
}

TEST(Commands, RunErrorsAreClear) {
  const std::string dir = test::TempDir("err");
  RunCommandOptions o;
  o.out_dir = dir + "/eval";
  o.eval = FastEval(1);
  o.checkpoint = dir + "/missing.pb";
  absl::Status st = RunCommand(o, nullptr);
  EXPECT_EQ(st.code(), absl::StatusCode::kNotFound);
  EXPECT_NE(st.message().find("missing.pb' does not exist"), std::string::npos) << st;

  o.checkpoint = absl::StrCat("tcp://127.0.0.1:", test::FreePort(), "@latest");
  o.timeout = milliseconds(200);
  st = RunCommand(o, nullptr);
  EXPECT_EQ(st.code(), absl::StatusCode::kDeadlineExceeded) << st;

  proto::Checkpoint bad = test::MakeCheckpoint(1);
  bad.mutable_spec()->mutable_tensors(1)->set_offset(3);
  ASSERT_TRUE(WriteBinaryProtoFile(dir + "/bad.pb", bad).ok());
  o.checkpoint = dir + "/bad.pb";
  st = RunCommand(o, nullptr);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("model spec does not validate"), std::string::npos) << st;
  EXPECT_FALSE(fs::exists(o.out_dir + "/episodes.csv"));
}

TEST(Commands, CompareTwoModelsOnTheSameSeeds) {
  const std::string dir = test::TempDir("cmp");
  std::vector<std::string> runs;
  for (int heads : {0, 2}) {
    RunCommandOptions o;
    o.checkpoint = WriteCheckpoint(dir, heads, 3 + heads);
    o.out_dir = absl::StrCat(dir, "/m", heads);
    o.eval = FastEval(4);
    o.eval.write_trace = false;
    o.eval.explain = false;
    ASSERT_TRUE(RunCommand(o, nullptr).ok());
    runs.push_back(o.out_dir);
  }
  CompareCommandOptions c;
  c.run_dirs = runs;
  c.out_dir = dir + "/compare";
  c.gnuplot = "avdrl-no-such-gnuplot";
  std::ostringstream out;
  ASSERT_TRUE(CompareCommand(c, &out).ok());
  EXPECT_NE(out.str().find("paired differences against baseline@v7"), std::string::npos) << out.str();
  for (const char* f : {"fig6.gp", "fig6_metrics.csv", "compare_summary.csv", "paired_differences.csv", "index.html"}) {
    EXPECT_TRUE(fs::exists(fs::path(c.out_dir) / f)) << f;
  }
  // The paired distance difference is the mean of the per-seed differences.
  absl::StatusOr<std::vector<RunResult>> loaded = [&]() -> absl::StatusOr<std::vector<RunResult>> {
    std::vector<RunResult> v;
    for (const std::string& r : runs) {
      absl::StatusOr<RunResult> x = LoadRunResult(r);
      if (!x.ok()) return x.status();
      v.push_back(*x);
    }
    return v;
  }();
  ASSERT_TRUE(loaded.ok());
  double naive = 0;
  for (int k = 0; k < 4; ++k) naive += (*loaded)[1].episodes[k].distance_m - (*loaded)[0].episodes[k].distance_m;
  naive /= 4;
  absl::StatusOr<std::vector<PairedDifference>> d = PairedDifferences((*loaded)[0], (*loaded)[1], 30);
  ASSERT_TRUE(d.ok());
  EXPECT_NEAR((*d)[static_cast<int>(Metric::kDistance)].diff.mean, naive, 1e-9);
  EXPECT_EQ((*d)[static_cast<int>(Metric::kDistance)].diff.n, 4);
  absl::StatusOr<CsvTable> paired = ReadNumericCsv(c.out_dir + "/fig6_metrics.csv", true);
  ASSERT_TRUE(paired.ok()) << paired.status();
  EXPECT_EQ(paired->rows.size(), 8u);
}

TEST(Commands, CompareRefusesRunsWithoutCommonSeedsAndMissingFolders) {
  const std::string dir = test::TempDir("cmp2");
  std::vector<std::string> runs;
  for (uint64_t seed : {0, 1000}) {
    RunCommandOptions o;
    o.checkpoint = WriteCheckpoint(dir, 0, 1);
    o.out_dir = absl::StrCat(dir, "/s", seed);
    o.eval = FastEval(2);
    o.eval.seed = seed;
    o.eval.write_trace = false;
    o.eval.explain = false;
    ASSERT_TRUE(RunCommand(o, nullptr).ok());
    runs.push_back(o.out_dir);
  }
  CompareCommandOptions c;
  c.run_dirs = runs;
  c.out_dir = dir + "/compare";
  c.gnuplot = "avdrl-no-such-gnuplot";
  absl::Status st = CompareCommand(c, nullptr);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("share no episode seed"), std::string::npos) << st;
  c.run_dirs = {dir + "/nothing"};
  EXPECT_EQ(CompareCommand(c, nullptr).code(), absl::StatusCode::kNotFound);
}

TEST(Commands, FollowEvaluatesEachNewCheckpointOnce) {
  std::atomic<int> latest{3};
  std::atomic<int> served{0};
  test::FakeLearner learner([&](const proto::Envelope& req) -> std::optional<proto::Envelope> {
    proto::Envelope reply;
    if (req.has_get_status()) {
      reply.mutable_status()->set_done(latest.load() >= 5);
      reply.mutable_status()->set_last_checkpoint_version(latest.load());
      return reply;
    }
    // Each poll after the first sees a newer checkpoint, up to version 5.
    const int v = latest.load();
    if (served++ > 0 && v < 5) latest = v + 1;
    *reply.mutable_checkpoint()->mutable_checkpoint() = test::MakeCheckpoint(1, v, v);
    reply.mutable_checkpoint()->set_path(absl::StrCat("ckpt-", v, ".pb"));
    return reply;
  });
  const std::string dir = test::TempDir("follow");
  FollowCommandOptions f;
  f.learner = learner.endpoint();
  f.out_dir = dir;
  f.timeout = milliseconds(5000);
  f.poll = milliseconds(10);
  f.idle_timeout = milliseconds(20000);
  f.eval = FastEval(2);
  f.eval.write_trace = false;
  f.eval.explain = false;
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  absl::StatusOr<CsvTable> curve = ReadNumericCsv(dir + "/curve.csv", true);
  ASSERT_TRUE(curve.ok()) << curve.status();
  EXPECT_EQ(curve->header, CurveColumns());
  std::vector<double> versions;
  for (const auto& row : curve->rows) versions.push_back(row[0]);
  // Every version once, in order, however often the same one was polled.
  EXPECT_EQ(versions, (std::vector<double>{3, 4, 5}));
  EXPECT_TRUE(fs::exists(dir + "/v4/episodes.csv"));
  EXPECT_TRUE(fs::exists(dir + "/index.html"));
  EXPECT_EQ(curve->rows[0][curve->Column("episodes")], 2);

  // A restarted follower keeps the curve and does not evaluate version 5 again.
  f.max_checkpoints = 1;
  f.idle_timeout = milliseconds(300);
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  curve = ReadNumericCsv(dir + "/curve.csv", true);
  ASSERT_TRUE(curve.ok());
  EXPECT_EQ(curve->rows.size(), 3u);
}

// Checkpoints written between two polls are all evaluated, oldest first, from the versions the
// learner's status lists; one pruned before it was pulled is skipped.
TEST(Commands, FollowEvaluatesEveryCheckpointWrittenBetweenPolls) {
  std::atomic<int> latest{2};
  std::atomic<bool> pulled_latest{false};
  test::FakeLearner learner([&](const proto::Envelope& req) -> std::optional<proto::Envelope> {
    proto::Envelope reply;
    if (req.has_get_status()) {
      proto::Status* s = reply.mutable_status();
      // After the first pull the learner writes 4, 6 and 8 before the next poll (and then prunes 4).
      if (pulled_latest.load()) latest = 8;
      for (int v = 2; v <= latest.load(); v += 2) s->add_checkpoint_versions(v);
      s->set_done(latest.load() == 8);
      s->set_last_checkpoint_version(latest.load());
      return reply;
    }
    int v = latest.load();
    if (req.get_checkpoint().has_version()) {
      v = static_cast<int>(req.get_checkpoint().version());
      if (v == 4) {
        reply.mutable_error()->set_code(proto::Error::NOT_FOUND);
        reply.mutable_error()->set_message("no checkpoint of version 4");
        return reply;
      }
    } else {
      pulled_latest = true;
    }
    *reply.mutable_checkpoint()->mutable_checkpoint() = test::MakeCheckpoint(1, v, v);
    reply.mutable_checkpoint()->set_path(absl::StrCat("ckpt-", v, ".pb"));
    return reply;
  });
  const std::string dir = test::TempDir("follow_all");
  FollowCommandOptions f;
  f.learner = learner.endpoint();
  f.out_dir = dir;
  f.timeout = milliseconds(5000);
  f.poll = milliseconds(10);
  f.idle_timeout = milliseconds(20000);
  f.eval = FastEval(1);
  f.eval.write_trace = false;
  f.eval.explain = false;
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  absl::StatusOr<CsvTable> curve = ReadNumericCsv(dir + "/curve.csv", true);
  ASSERT_TRUE(curve.ok()) << curve.status();
  std::vector<double> versions;
  for (const auto& row : curve->rows) versions.push_back(row[0]);
  EXPECT_EQ(versions, (std::vector<double>{2, 6, 8}));
}

TEST(Commands, FollowGivesUpOnAnUnreachableLearnerAfterTheIdleTimeout) {
  FollowCommandOptions f;
  f.learner = absl::StrCat("tcp://127.0.0.1:", test::FreePort());
  f.out_dir = test::TempDir("gone");
  f.timeout = milliseconds(100);
  f.poll = milliseconds(50);
  f.idle_timeout = milliseconds(400);
  f.eval = FastEval(1);
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  EXPECT_FALSE(fs::exists(f.out_dir + "/curve.csv"));
  f.learner = "checkpoint.pb";
  EXPECT_EQ(FollowCommand(f, nullptr).code(), absl::StatusCode::kInvalidArgument);
}

TEST(Commands, LaneChangeRefs) {
  absl::StatusOr<std::pair<int, int>> r = ParseLaneChangeRef("3:41");
  ASSERT_TRUE(r.ok());
  EXPECT_EQ(*r, std::make_pair(3, 41));
  for (const char* bad : {"3", "a:b", "3:0", "-1:4", "1:2:3"}) {
    EXPECT_EQ(ParseLaneChangeRef(bad).status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
}


// A run dir as the learner leaves it: checkpoints/ckpt-<v>.pb for `versions` (the newest kept)
// and latest.pb = the newest; the run's target is `total_env_steps` (MakeCheckpoint gives version
// v 1000 v PPO env steps).
void WriteRunDir(const std::string& run_dir, const std::vector<int>& versions, int64_t total_env_steps) {
  rl::CheckpointStore store(run_dir + "/checkpoints", static_cast<int>(versions.size()));
  for (int v : versions) {
    proto::Checkpoint c = test::MakeCheckpoint(1, v, v);
    c.mutable_config()->mutable_train()->set_total_env_steps(total_env_steps);
    ASSERT_TRUE(store.Save(c, v).ok());
  }
}

std::vector<double> CurveVersions(const std::string& dir) {
  absl::StatusOr<CsvTable> curve = ReadNumericCsv(dir + "/curve.csv", true);
  EXPECT_TRUE(curve.ok()) << curve.status();
  std::vector<double> versions;
  if (curve.ok()) {
    for (const auto& row : curve->rows) versions.push_back(row[0]);
  }
  return versions;
}

TEST(Commands, ListRunDirCheckpoints) {
  const std::string dir = test::TempDir("list");
  absl::StatusOr<RunDirCheckpoints> none = ListRunDirCheckpoints(dir + "/nothing");
  ASSERT_TRUE(none.ok()) << none.status();
  EXPECT_TRUE(none->files.empty());
  EXPECT_FALSE(none->complete);
  WriteRunDir(dir, {3, 6, 9}, 9000);
  absl::StatusOr<RunDirCheckpoints> r = ListRunDirCheckpoints(dir);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->files.size(), 3u);
  EXPECT_EQ(r->files[0].first, 3);
  EXPECT_EQ(r->files[2].first, 9);
  EXPECT_NE(r->files[2].second.find("ckpt-0000000009.pb"), std::string::npos) << r->files[2].second;
  EXPECT_TRUE(r->complete);
  EXPECT_EQ(r->latest_version, 9);
  // Only latest.pb (numbered files pruned or never written) still counts; 9000 steps of 10000: not complete.
  const std::string other = test::TempDir("list_latest");
  WriteRunDir(other, {9}, 10000);
  fs::remove(other + "/checkpoints/ckpt-0000000009.pb");
  r = ListRunDirCheckpoints(other);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(r->files.size(), 1u);
  EXPECT_EQ(r->files[0].first, 9);
  EXPECT_NE(r->files[0].second.find("latest.pb"), std::string::npos);
  EXPECT_FALSE(r->complete);
}

// The learner exits when training is done, usually before the follower pulled its last
// checkpoints: with the run dir, the follower evaluates the files it finds there (every kept
// version not in the curve, the final one included) and stops, since latest.pb shows the run
// complete, without waiting for its idle timeout.
TEST(Commands, FollowEvaluatesTheRunDirsCheckpointsOnceTheLearnerIsGone) {
  const std::string run_dir = test::TempDir("run");
  WriteRunDir(run_dir, {2, 4, 6, 8}, 8000);
  std::atomic<bool> gone{false};
  test::FakeLearner learner([&](const proto::Envelope& req) -> std::optional<proto::Envelope> {
    if (gone.load()) return std::nullopt;  // exited: nobody answers
    proto::Envelope reply;
    if (req.has_get_status()) {  // mid-run: versions 2 and 4 written so far
      reply.mutable_status()->add_checkpoint_versions(2);
      reply.mutable_status()->add_checkpoint_versions(4);
      reply.mutable_status()->set_last_checkpoint_version(4);
      return reply;
    }
    *reply.mutable_checkpoint()->mutable_checkpoint() = test::MakeCheckpoint(1, 4, 4);
    reply.mutable_checkpoint()->set_path("ckpt-4.pb");
    gone = true;  // training ends right after the first pull
    return reply;
  });
  const std::string dir = test::TempDir("curve");
  FollowCommandOptions f;
  f.learner = learner.endpoint();
  f.out_dir = dir;
  f.run_dir = run_dir;
  f.timeout = milliseconds(300);
  f.poll = milliseconds(10);
  f.idle_timeout = milliseconds(30000);
  f.eval = FastEval(1);
  f.eval.write_trace = false;
  f.eval.explain = false;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  EXPECT_LT(std::chrono::steady_clock::now() - t0, std::chrono::seconds(20));  // not the idle timeout
  // Version 4 from the learner; 2 (before it started), 6 and 8 from the files; in version order.
  EXPECT_EQ(CurveVersions(dir), (std::vector<double>{2, 4, 6, 8}));
  for (const char* v : {"v2", "v4", "v6", "v8"}) EXPECT_TRUE(fs::exists(fs::path(dir) / v / "episodes.csv")) << v;
  proto::RunInfo info;
  ASSERT_TRUE(ReadTextProtoFile(dir + "/v8/run_info.pbtxt", &info).ok());
  EXPECT_NE(info.checkpoint().path().find("ckpt-0000000008.pb"), std::string::npos) << info.checkpoint().path();
  // Without the run dir the same follower stops only at its idle timeout, with version 4 alone.
  const std::string bare = test::TempDir("bare");
  gone = false;
  f.out_dir = bare;
  f.run_dir.clear();
  f.idle_timeout = milliseconds(1500);
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  EXPECT_EQ(CurveVersions(bare), (std::vector<double>{4}));
}

// An unfinished run (a stopped or crashed learner): the files are evaluated, but the follower
// keeps waiting for the learner until its idle timeout; a restarted follower continues the curve.
TEST(Commands, FollowWaitsForTheLearnerOfAnUnfinishedRun) {
  const std::string run_dir = test::TempDir("run");
  WriteRunDir(run_dir, {1, 2}, 100000);
  const std::string dir = test::TempDir("curve");
  FollowCommandOptions f;
  f.learner = absl::StrCat("tcp://127.0.0.1:", test::FreePort());
  f.out_dir = dir;
  f.run_dir = run_dir;
  f.timeout = milliseconds(100);
  f.poll = milliseconds(20);
  f.idle_timeout = milliseconds(600);
  f.eval = FastEval(1);
  f.eval.write_trace = false;
  f.eval.explain = false;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  EXPECT_GE(std::chrono::steady_clock::now() - t0, milliseconds(600));
  EXPECT_EQ(CurveVersions(dir), (std::vector<double>{1, 2}));
  // The run goes on (versions 3 and 4, now complete) and a new follower adds only those.
  WriteRunDir(run_dir, {3, 4}, 4000);
  ASSERT_TRUE(FollowCommand(f, nullptr).ok());
  EXPECT_EQ(CurveVersions(dir), (std::vector<double>{1, 2, 3, 4}));
}

// --lane-change EPISODE:STEP naming a lane change that no episode had is an error naming it
// (after the report is written); the follower only warns.
TEST(Commands, MissingLaneChangesAreErrors) {
  const std::string dir = test::TempDir("lc");
  Trace trace;
  trace.header = test::MakeHeader(test::kHeads, test::kDt);
  trace.episodes = test::SyntheticEpisodes();  // changes: ep0 step 30, ep1 steps 10 and 25
  ASSERT_TRUE(WriteTrace(dir + "/trace.pb", trace).ok());
  ExplainCommandOptions e;
  e.trace = dir;
  e.gnuplot = "avdrl-no-such-gnuplot";
  e.out_dir = dir + "/ok";
  e.explain.chosen = {{1, 25}, {0, 30}};
  EXPECT_TRUE(ExplainCommand(e, nullptr).ok());
  e.out_dir = dir + "/missing";
  e.explain.chosen = {{1, 25}, {1, 12}, {2, 5}, {7, 3}};
  absl::Status st = ExplainCommand(e, nullptr);
  EXPECT_EQ(st.code(), absl::StatusCode::kNotFound) << st;
  const std::string m(st.message());
  EXPECT_NE(m.find("--lane-change 1:12: episode 1 has no lane change at step 12 (its lane changes are at "
                   "steps 10, 25)"), std::string::npos) << m;
  EXPECT_NE(m.find("--lane-change 2:5: episode 2 has no lane change"), std::string::npos) << m;
  EXPECT_NE(m.find("--lane-change 7:3: there is no episode 7 (the episodes are 0 to 2)"), std::string::npos) << m;
  EXPECT_EQ(m.find("1:25"), std::string::npos) << m;
  EXPECT_TRUE(fs::exists(e.out_dir + "/index.html"));  // the report is still written

  // run: the same error from a checkpoint's evaluation; a follower's evaluation only warns.
  const std::string ckpt = WriteCheckpoint(dir, 2, 1);
  RunCommandOptions o;
  o.checkpoint = ckpt;
  o.out_dir = dir + "/run";
  o.eval = FastEval(2);
  o.eval.explain_options.chosen = {{1, 999}};
  st = RunCommand(o, nullptr);
  EXPECT_EQ(st.code(), absl::StatusCode::kNotFound) << st;
  EXPECT_NE(st.message().find("--lane-change 1:999: episode 1 has no lane change"), std::string::npos) << st;
  EXPECT_TRUE(fs::exists(o.out_dir + "/summary.json"));
  absl::StatusOr<std::shared_ptr<const EvalPolicy>> policy =
      LoadPolicy(*ParseCheckpointSource(ckpt), milliseconds(100));
  ASSERT_TRUE(policy.ok()) << policy.status();
  o.eval.missing_lane_changes_are_errors = false;
  EXPECT_TRUE(EvaluatePolicy(**policy, o.eval, dir + "/warn", nullptr).ok());
}

}  // namespace
}  // namespace avdrl::evaluator
