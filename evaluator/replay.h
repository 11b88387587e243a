// Episode replays (`avdrl-evaluator render`, and the replays `run` links from its report): the
// road from above, to scale, with every vehicle coloured by the observation slot it fills, each
// head's attention drawn as lines from the ego whose width follows the weight, and the actions,
// speed, TTC and reward on a timeline with the lane changes and a crash marked.
//
// A replay re-simulates the episode (the policy is deterministic: mean actions) and records every
// vehicle at every simulation sub-step, so the player moves at the simulation's frequency while
// the policy's decisions change at its own. Two outputs draw the same scene from the same data:
//   * a self-contained HTML page (inline script and data, a canvas, no network) with
//     play/pause/step/scrub, for browsers;
//   * an MP4 (frames drawn with cairo, encoded by ffmpeg), for papers and slides.
// docs/evaluator.md, "Replays".
#ifndef AVDRL_EVALUATOR_REPLAY_H_
#define AVDRL_EVALUATOR_REPLAY_H_

#include <array>
#include <cstdint>
#include <optional>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/sim/observation.h"
#include "evaluator/checkpoint_source.h"
#include "evaluator/lane_change.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

// One policy step: what the policy saw and did.
struct ReplayStep {
  double time_s = 0;
  double speed_mps = 0;      // the ego's forward speed before the step
  double throttle = 0, steering = 0;  // executed (clipped)
  double value = 0;          // the critic's estimate (nan for a scripted driver)
  double ttc_s = 0;          // to the same-lane leader after the step
  double reward = 0;         // of the step
  int lane = 0;
  sim::SlotVehicles slots{};            // vehicle index per slot at the decision
  std::vector<float> attention;         // [head * 7 + slot]
};

// One simulation sub-step (and the initial state): every vehicle's pose.
struct ReplayFrame {
  int step = 0;               // the policy step whose action is being held
  double ego_x_m = 0;
  // Per vehicle within the view: index, x relative to the ego, y, heading, crashed.
  struct Pose {
    int vehicle;
    float dx_m, y_m, heading_rad;
    bool crashed;
  };
  std::vector<Pose> vehicles;
};

struct Replay {
  std::string label;          // the model
  int episode = 0;
  uint64_t seed = 0;
  int heads = 0;
  int lanes_count = 3;
  double lane_width_m = 4, vehicle_length_m = 5, vehicle_width_m = 2;
  double policy_dt_s = 0.2, frame_dt_s = 1.0 / 15;
  std::vector<ReplayStep> steps;
  std::vector<ReplayFrame> frames;
  std::vector<LaneChange> lane_changes;
  bool crashed = false, offroad = false;
  double episode_return = 0, distance_m = 0;
};

// The part of the road a frame keeps and draws, relative to the ego (m).
inline constexpr double kReplayBehindM = 50;
inline constexpr double kReplayAheadM = 110;

// Re-simulates episode `episode` (seed `seed`) with the policy's mean actions and records it.
// With `check`, every observation must equal the trace's (FailedPrecondition naming the step
// otherwise: not the checkpoint or simulator that recorded it). FailedPrecondition for the random
// scripted driver (a replay needs a deterministic driver).
absl::StatusOr<Replay> RecordReplay(const EvalPolicy& policy, uint64_t seed, int episode,
                                    const std::string& label, double reversal_window_s = 2,
                                    const proto::EpisodeTrace* check = nullptr);

// The HTML player: one self-contained page.
std::string ReplayHtml(const Replay& replay);

// Draws frame `frame` (sub-step) into an RGBA image of width x height (cairo, premultiplied
// ARGB32 in native byte order, stride = 4 * width). The same drawing the MP4 uses.
void DrawReplayFrame(const Replay& replay, int frame, int width, int height, uint8_t* argb);
inline constexpr int kReplayVideoWidth = 1280;
inline constexpr int kReplayVideoHeight = 300;

// Writes the MP4 at `path` through `ffmpeg` (H.264, yuv420p, at the simulation's frame rate).
// NotFound naming the binary when ffmpeg cannot be run; Internal with its output on failure.
absl::Status WriteReplayMp4(const Replay& replay, const std::string& path, const std::string& ffmpeg = "ffmpeg");

// Which episodes of a run to replay: the first episode with a lane change of each subtype, the
// first crash and the first exit from the road; at most one entry per episode, in episode order. Feed it the traces in
// episode order. Not thread-safe.
struct ReplayChoice {
  int episode = 0;     // EpisodeTrace.episode
  uint64_t seed = 0;
  std::string reason;  // "first left change, right -> middle lane", "first crash"
};
class ReplayChooser {
 public:
  ReplayChooser(int lanes_count, int reversal_window_steps)
      : lanes_count_(lanes_count), reversal_steps_(reversal_window_steps) {}
  void Add(const proto::EpisodeTrace& episode);
  const std::vector<ReplayChoice>& choices() const { return choices_; }

 private:
  int lanes_count_, reversal_steps_;
  std::array<bool, kNumLaneChangeTypes> have_type_{};
  bool have_crash_ = false;
  bool have_offroad_ = false;
  std::vector<ReplayChoice> choices_;
};

// Writes DIR/NAME.html and, with `mp4`, DIR/NAME.mp4 (a missing ffmpeg is an error here; callers
// that treat the video as optional check FfmpegAvailable first).
absl::Status WriteReplayFiles(const Replay& replay, const std::string& dir, const std::string& name, bool mp4,
                              const std::string& ffmpeg = "ffmpeg");
bool FfmpegAvailable(const std::string& ffmpeg = "ffmpeg");

struct RenderCommandOptions {
  std::string checkpoint;      // a checkpoint file, or
  std::string policy;          // a scripted driver ("idm")
  std::optional<proto::SimConfig> sim_override;
  std::string trace;           // with `episode`: replay that episode of a trace (checked against it)
  std::optional<int> episode;  // the trace's episode, or with `seed`: its number in the page
  std::optional<uint64_t> seed;  // the episode's seed (without a trace)
  std::string out_dir;
  bool mp4 = false;
  std::string ffmpeg = "ffmpeg";
  double reversal_window_s = 2;
};
// Records the episode and writes episode-<K>.html (+ .mp4) into out_dir; prints the paths.
absl::Status RenderCommand(const RenderCommandOptions& options, std::ostream* out);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_REPLAY_H_
