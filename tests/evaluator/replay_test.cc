// Episode replays (evaluator/replay.h): the recording against the evaluator's own episode, the
// trace check, the drawing, the page's data, the MP4 (when ffmpeg runs) and the choice of episodes.
#include "evaluator/replay.h"


#include <cstring>
#include <filesystem>

#include "common/util/files.h"
#include "evaluator/episode_runner.h"
#include "evaluator/gnuplot.h"
#include "gtest/gtest.h"
#include "test_util.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

std::shared_ptr<EvalPolicy> Policy(int heads = 2) {
  auto p = EvalPolicy::Create(test::MakeCheckpoint(heads, 3, 7, test::SmallSim(6)), "test");
  EXPECT_TRUE(p.ok()) << p.status();
  return *p;
}

TEST(Replay, RecordsTheEvaluatorsEpisodeAtEverySubStep) {
  const std::shared_ptr<EvalPolicy> policy = Policy();
  const proto::EpisodeTrace trace = RunEpisode(*policy, 2, {.seed = 40});
  absl::StatusOr<Replay> r = RecordReplay(*policy, trace.seed(), 2, "m", 2, &trace);
  ASSERT_TRUE(r.ok()) << r.status();
  ASSERT_EQ(static_cast<int>(r->steps.size()), trace.steps_size());
  const int frames_per_step = static_cast<int>(std::lround(policy->sim().policy_dt_s / policy->sim().dt_s));
  EXPECT_EQ(r->frames.size(), 1 + r->steps.size() * frames_per_step);
  for (int t = 0; t < trace.steps_size(); ++t) {
    EXPECT_EQ(static_cast<float>(r->steps[t].throttle), trace.steps(t).throttle()) << t;
    EXPECT_EQ(static_cast<float>(r->steps[t].steering), trace.steps(t).steering()) << t;
    EXPECT_EQ(r->steps[t].reward, trace.steps(t).reward()) << t;
    ASSERT_EQ(r->steps[t].attention.size(), 14u);
    EXPECT_EQ(r->steps[t].attention[3], trace.steps(t).attention(3));
    // Frame t * frames is the state the policy saw at step t: the ego's x there.
    EXPECT_DOUBLE_EQ(r->frames[t * frames_per_step].ego_x_m, trace.steps(t).ego().x_m()) << t;
    EXPECT_EQ(r->frames[t * frames_per_step].step, t == 0 ? 0 : t - 1);
  }
  EXPECT_DOUBLE_EQ(r->frames.back().ego_x_m, trace.final_ego().x_m());
  EXPECT_EQ(r->episode_return, trace.stats().episode_return());
  EXPECT_EQ(r->crashed, trace.stats().crashed());
  // The ego is in every frame, at dx 0.
  for (const ReplayFrame& f : r->frames) {
    ASSERT_FALSE(f.vehicles.empty());
    EXPECT_EQ(f.vehicles[0].vehicle, 0);
    EXPECT_EQ(f.vehicles[0].dx_m, 0.0f);
  }
}

TEST(Replay, ATraceFromAnotherPolicyIsRefused) {
  const proto::EpisodeTrace trace = RunEpisode(*Policy(), 0, {.seed = 40});
  auto other = EvalPolicy::Create(test::MakeCheckpoint(2, 99, 7, test::SmallSim(6)), "other");
  ASSERT_TRUE(other.ok());
  absl::StatusOr<Replay> r = RecordReplay(**other, trace.seed(), 0, "m", 2, &trace);
  EXPECT_EQ(r.status().code(), absl::StatusCode::kFailedPrecondition) << r.status();
  auto random = EvalPolicy::CreateScripted(ScriptedDriver::kRandom, test::SmallSim(6));
  ASSERT_TRUE(random.ok());
  EXPECT_EQ(RecordReplay(**random, 1, 0, "r").status().code(), absl::StatusCode::kFailedPrecondition);
}

TEST(Replay, TheFrameShowsTheEgoInItsColourAtItsPlace) {
  const std::shared_ptr<EvalPolicy> policy = Policy();
  absl::StatusOr<Replay> r = RecordReplay(*policy, 7, 0, "m");
  ASSERT_TRUE(r.ok());
  const int w = kReplayVideoWidth, h = kReplayVideoHeight;
  std::vector<uint8_t> px(4 * w * h);
  DrawReplayFrame(*r, 0, w, h, px.data());
  // The ego sits at dx 0: column behind * px_per_m, on its lane's row; ARGB32 is native-endian
  // 0xAARRGGBB. Its colour is #1f77b4.
  const double px_per_m = w / (kReplayBehindM + kReplayAheadM);
  const ReplayFrame::Pose& ego = r->frames[0].vehicles[0];
  const int col = static_cast<int>(kReplayBehindM * px_per_m);
  const int row = static_cast<int>(46 + (ego.y_m + r->lane_width_m / 2) * px_per_m);
  uint32_t pixel;
  std::memcpy(&pixel, px.data() + 4 * (row * w + col), 4);
  EXPECT_EQ(pixel & 0xffffff, 0x1f77b4u) << std::hex << pixel;
  // The top-left corner is background (white), the road grey.
  std::memcpy(&pixel, px.data(), 4);
  EXPECT_EQ(pixel & 0xffffff, 0xffffffu);
}

TEST(Replay, ThePageCarriesEveryFrameAndTheControls) {
  const std::shared_ptr<EvalPolicy> policy = Policy();
  absl::StatusOr<Replay> r = RecordReplay(*policy, 7, 3, "model \"<x>\"");
  ASSERT_TRUE(r.ok());
  const std::string html = ReplayHtml(*r);
  const size_t a = html.find("<script id=\"replay-data\" type=\"application/json\">");
  ASSERT_NE(a, std::string::npos);
  const size_t b = html.find("</script>", a);
  const std::string data = html.substr(a, b - a);
  EXPECT_EQ(data.find("<x>"), std::string::npos);  // the label cannot end the script
  // One "[step,egoX,[...]]" entry per frame: count the frame openings after "frames":[.
  const size_t frames = data.find("\"frames\":[");
  ASSERT_NE(frames, std::string::npos);
  int entries = 0, depth = 0;
  for (size_t i = frames + 10; i < data.size(); ++i) {
    if (data[i] == '[') entries += depth++ == 0;
    if (data[i] == ']' && depth-- == 0) break;
  }
  EXPECT_EQ(entries, static_cast<int>(r->frames.size()));
  for (const char* id : {"id=\"play\"", "id=\"scrub\"", "id=\"fwd\"", "id=\"back\"", "id=\"timeline\""}) {
    EXPECT_NE(html.find(id), std::string::npos) << id;
  }
  EXPECT_EQ(html.find("http"), std::string::npos);  // no network
}

TEST(Replay, TheVideoHasOneFramePerSubStep) {
  if (!FfmpegAvailable()) GTEST_SKIP() << "ffmpeg is not installed";
  const std::shared_ptr<EvalPolicy> policy = Policy();
  absl::StatusOr<Replay> r = RecordReplay(*policy, 7, 0, "m");
  ASSERT_TRUE(r.ok());
  const std::string dir = test::TempDir("mp4");
  ASSERT_TRUE(WriteReplayFiles(*r, dir, "episode-0", true).ok());
  std::string out;
  ASSERT_TRUE(RunProcess({"ffprobe", "-v", "error", "-count_frames", "-select_streams", "v:0", "-show_entries",
                          "stream=nb_read_frames,width,height", "-of", "csv=p=0", dir + "/episode-0.mp4"},
                         dir, std::chrono::seconds(60), &out)
                  .ok())
      << out;
  EXPECT_EQ(out.substr(0, out.find_last_not_of("\n") + 1),
            absl::StrCat(kReplayVideoWidth, ",", kReplayVideoHeight, ",", r->frames.size()));
  EXPECT_TRUE(fs::exists(dir + "/episode-0.html"));
  EXPECT_FALSE(fs::exists(dir + "/.frames-episode-0.mp4"));  // the frames are cleaned up
  // A missing ffmpeg is NotFound naming it.
  EXPECT_EQ(WriteReplayMp4(*r, dir + "/x.mp4", "/nonexistent/ffmpeg").code(), absl::StatusCode::kNotFound);
}

proto::EpisodeTrace Lanes(int episode, std::vector<int> lanes, bool crashed = false) {
  proto::EpisodeTrace ep;
  ep.set_episode(episode);
  ep.set_seed(100 + episode);
  for (size_t t = 0; t + 1 < lanes.size(); ++t) ep.add_steps()->mutable_ego()->set_lane(lanes[t]);
  ep.mutable_final_ego()->set_lane(lanes.back());
  ep.mutable_stats()->set_crashed(crashed);
  return ep;
}

TEST(Replay, TheChoiceIsTheFirstOfEachSubtypeAndTheFirstCrash) {
  ReplayChooser c(3, 2);
  c.Add(Lanes(0, {1, 1, 1, 1, 1, 1}));
  c.Add(Lanes(1, {1, 1, 2, 2, 2, 2, 2, 2}));            // right, middle -> right
  c.Add(Lanes(2, {1, 1, 2, 2, 2, 2, 2, 2}, true));      // again, and a crash
  c.Add(Lanes(3, {2, 2, 1, 1, 1, 1, 0, 0, 0, 0, 0}));   // left from the right, left from the middle
  c.Add(Lanes(4, {2, 2, 2}, true));
  ASSERT_EQ(c.choices().size(), 3u);
  EXPECT_EQ(c.choices()[0].episode, 1);
  EXPECT_EQ(c.choices()[0].seed, 101u);
  EXPECT_NE(c.choices()[0].reason.find("middle -> right"), std::string::npos) << c.choices()[0].reason;
  EXPECT_EQ(c.choices()[1].episode, 2);
  EXPECT_EQ(c.choices()[1].reason, "first crash");
  EXPECT_EQ(c.choices()[2].episode, 3);
  EXPECT_NE(c.choices()[2].reason.find(";"), std::string::npos);
}

}  // namespace
}  // namespace avdrl::evaluator
