// LearnerState: what the learner's network thread and its training thread share, behind one mutex.
//
// The training thread publishes versions (weights, phase, the batch being collected) and progress;
// the network thread registers actors, answers control requests, checks incoming chunks against the
// published state and hands accepted ones (and actor deaths) to the training thread through a
// bounded event queue.
#ifndef AVDRL_LEARNER_LEARNER_STATE_H_
#define AVDRL_LEARNER_LEARNER_STATE_H_

#include <array>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <set>
#include <string>

#include "common/service/messages.h"
#include "learner/actor_registry.h"
#include "proto/checkpoint.pb.h"
#include "proto/run.pb.h"
#include "proto/wire.pb.h"

namespace avdrl::learner {

// One event for the training thread.
struct LearnerEvent {
  enum Kind { kChunk, kActorDead, kActorJoined } kind = kChunk;
  uint32_t actor_id = 0;
  proto::TrajectoryChunk chunk;  // kChunk only
};

struct LearnerState {
  explicit LearnerState(int total_envs, std::chrono::milliseconds actor_timeout)
      : registry(total_envs, actor_timeout) {}

  std::mutex mu;
  std::condition_variable events_cv;  // signalled when `events` grows

  // --- Written by the network thread ---
  ActorRegistry registry;
  std::deque<LearnerEvent> events;  // bounded by chunk_queue (chunks only; deaths always fit)
  std::array<int64_t, service::kNumRejects> rejected{};

  // --- Written by the training thread ---
  proto::RunConfig config;             // sent to actors in Welcome
  std::optional<proto::ModelWeights> expert;
  proto::PolicyWeights weights;        // the current version (what GetWeights and PUB send)
  uint64_t publish_seq = 0;            // +1 per publication; the network thread PUBlishes on change
  std::set<uint32_t> active;           // sync mode: actors contributing to weights.batch_id
  bool sync = true;
  int max_policy_lag = 0;
  proto::Status status;                // counters for GetStatus (actors are filled in on request)
  std::string run_dir;
  bool stopping = false;

  // Chunk events waiting (the queue bound counts chunks only: deaths and joins always fit).
  int QueuedChunks() const {
    int n = 0;
    for (const LearnerEvent& e : events) n += e.kind == LearnerEvent::kChunk;
    return n;
  }

  // The run's fixed facts, before the network thread starts: the config sent in Welcome, the
  // expert (imitation), the mode and the run dir.
  void Configure(const proto::RunConfig& run_config, const std::optional<proto::ModelWeights>& run_expert,
                 const std::string& dir) {
    std::lock_guard<std::mutex> lock(mu);
    config = run_config;
    if (run_expert.has_value()) expert = *run_expert;
    sync = run_config.learner().max_policy_lag() == 0;
    max_policy_lag = run_config.learner().max_policy_lag();
    run_dir = dir;
  }

  // Counts a rejected message. REQUIRES: mu held.
  void CountReject(service::Reject r) { ++rejected[static_cast<int>(r)]; }

  // The same, taking mu.
  void CountRejectLocked(service::Reject r) {
    std::lock_guard<std::mutex> lock(mu);
    CountReject(r);
  }
  // Actors alive now, taking mu.
  int AliveCount() {
    std::lock_guard<std::mutex> lock(mu);
    return registry.alive_count();
  }
};

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_LEARNER_STATE_H_
