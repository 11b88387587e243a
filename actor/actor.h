// Actor: a stateless experience producer. Given only the learner's control address, it registers
// (Hello/Welcome: config, env-index range, ports), takes a weights snapshot, steps its env copies
// with batched policy inference (rl::RolloutCollector, the code avdrl-train uses), and pushes
// fixed-length TrajectoryChunks stamped with its id, sequence number, policy version and phase.
// Newer weights (PUB, or a snapshot when a heartbeat reply says it is behind) are applied between
// chunks. It sends heartbeats, and when the learner goes away it keeps retrying with back-off,
// re-registers (keeping its id and range when free) and continues with the learner's version.
//
// Threads: with threads > 1 the env copies are split into that many contiguous groups, each
// collected on its own thread for a whole chunk (rl::ParallelCollector, the code avdrl-train's
// --collect-threads uses; one hand-off per chunk). Outputs do not depend on the thread count. The
// chunk is written by the one chunk codec (common/service/chunk_codec.h).
#ifndef AVDRL_ACTOR_ACTOR_H_
#define AVDRL_ACTOR_ACTOR_H_

#include <atomic>
#include <chrono>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/nn/policy_net.h"
#include "common/rl/collector.h"
#include "common/rl/parallel_collector.h"
#include "common/rl/rollout.h"
#include "common/service/transport.h"
#include "common/sim/params.h"
#include "common/sim/vec_env.h"
#include "common/util/rng.h"
#include "proto/run.pb.h"
#include "proto/wire.pb.h"

namespace avdrl::actor {

struct ActorOptions {
  std::string learner;   // the learner's control address, for the log lines
  int num_envs = 8;      // env copies to ask for (0: whatever is free)
  int threads = 1;
  std::string hostname;  // reported in Hello (default: gethostname)
  // Give up registering after this long without a learner (0: never; tests use a bound).
  std::chrono::milliseconds give_up_after{0};
};

class Actor {
 public:
  // `transport` reaches the learner (service::NewZmqActorTransport; a fake in tests).
  Actor(std::unique_ptr<service::ActorTransport> transport, ActorOptions options);
  ~Actor();

  // Runs until *stop, until the learner says training is done (OK), or until a fatal error (a
  // protocol mismatch, an unusable config, or give_up_after elapsed without a learner).
  absl::Status Run(const std::atomic<bool>* stop);

  // Counters (read after Run returns, or from tests while it runs).
  int64_t env_steps() const { return env_steps_; }
  int64_t chunks_sent() const { return chunks_sent_; }
  int64_t registrations() const { return registrations_; }
  int64_t version() const { return weights_.version(); }
  uint32_t actor_id() const { return actor_id_; }

 private:
  absl::Status Register(const std::atomic<bool>* stop);
  // InvalidArgument when the Welcome's config does not validate or its env range is not within
  // the run's slots and at most requested_envs (0: any number).
  absl::Status Configure(const proto::Welcome& welcome, int requested_envs);
  absl::Status ApplyWeights(const proto::PolicyWeights& w, bool force);
  absl::Status FetchWeights();
  // Applies the weights broadcasts that arrived, waiting at most `wait` for the first.
  void DrainBroadcasts(std::chrono::milliseconds wait);
  // Heartbeat when due. Sets *lost when the learner stopped answering or forgot this actor.
  void MaybeHeartbeat(bool* lost);
  bool ShouldProduce() const;
  void Produce(proto::TrajectoryChunk* chunk);
  // Sends with a deadline, heartbeating while PUSH is blocked by back-pressure. False if lost.
  bool Send(const proto::TrajectoryChunk& chunk);
  std::chrono::milliseconds RequestTimeout() const;

  std::unique_ptr<service::ActorTransport> transport_;
  ActorOptions options_;

  // From the Welcome.
  uint32_t actor_id_ = 0;
  uint64_t registration_ = 0;  // Welcome.registration, sent in every heartbeat and chunk
  proto::RunConfig config_;
  int env_begin_ = -1;
  int num_envs_ = 0;
  std::optional<sim::SimParams> sim_params_;
  std::optional<nn::PolicyNet<float>> net_, expert_net_;
  std::vector<float> expert_params_;
  std::unique_ptr<rl::ParallelCollector> collector_;  // the Welcome's env copies
  std::vector<Rng> noise_;                             // their action noise, copy by copy
  rl::RolloutBatch batch_;                             // the last chunk's samples
  std::vector<sim::FinishedEpisode> finished_;         // and the episodes that ended in it

  // The current weights.
  proto::PolicyWeights weights_;
  std::vector<float> params_;
  int64_t chunks_in_batch_ = 0;  // sent for weights_.batch_id()

  const std::atomic<bool>* stop_ = nullptr;  // Run's stop flag
  uint64_t sequence_ = 0;
  int64_t env_steps_ = 0;
  int64_t chunks_sent_ = 0;
  int64_t registrations_ = 0;
  int missed_heartbeats_ = 0;
  std::chrono::steady_clock::time_point next_heartbeat_;
  std::chrono::steady_clock::time_point rate_start_;
  int64_t rate_steps_ = 0;
  double steps_per_s_ = 0;
};

}  // namespace avdrl::actor

#endif  // AVDRL_ACTOR_ACTOR_H_
