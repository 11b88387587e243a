// Batch assembly, the part of the learner's training thread between accepted chunks and the
// training core: which chunks make the next batch and the RolloutBatch they make. No sockets,
// threads or clocks; unit-tested in tests/learner/batch_assembler_test.cc.
//
//   SyncAssembler (learner.max_policy_lag 0): a batch is collected by the actors alive when it
//     begins (Begin); it is complete when each of them has sent chunks 0 .. chunks_per_batch-1 of
//     it. Assembled by env index, then step: the layout of avdrl-train's collector.
//   LaggedAssembler (lag k > 0): any chunks at most k versions old and of the current phase, in
//     arrival order, until they hold train.num_envs x train.steps_per_env steps; assembled in
//     (actor, sequence) order, each chunk's env copies as columns of their own.
//
// ChunkStaleness is the one rule for "this chunk belongs to the batch being collected", used by
// the network thread when it queues a chunk and by the assemblers when they take it (the version
// may have moved on in between).
#ifndef AVDRL_LEARNER_BATCH_ASSEMBLER_H_
#define AVDRL_LEARNER_BATCH_ASSEMBLER_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "common/rl/rollout.h"
#include "common/service/messages.h"
#include "learner/actor_registry.h"
#include "proto/wire.pb.h"

namespace avdrl::learner {

// What a chunk is checked against: the version being collected and, in synchronous mode, its
// batch and the actors collecting it.
struct CollectionState {
  int64_t version = 0;
  proto::TrainingPhase phase = proto::PHASE_PPO;
  bool sync = true;
  int64_t batch_id = 0;          // sync only
  bool actor_in_batch = false;   // sync only: the chunk's actor is one of the batch's
  int max_policy_lag = 0;        // async only
};

// Empty when the chunk is fresh; otherwise why it is stale (Reject::kStale). Sync: the version,
// the batch and the actor must be the batch's; async: the phase must be the current one and the
// lag at most max_policy_lag. (A chunk from a future version is the caller's kFutureVersion.)
std::optional<std::string> ChunkStaleness(const proto::TrajectoryChunk& chunk,
                                          const CollectionState& now);

// What a batch is made of besides its steps: the policy lag of each chunk (version - the chunk's)
// and the episodes that finished in it, in the batch's order.
struct AssembledBatch {
  rl::RolloutBatch batch;
  std::vector<int64_t> lags;
  std::vector<proto::EpisodeSummary> episodes;
};

class BatchAssembler {
 public:
  virtual ~BatchAssembler() = default;
  // Takes an accepted chunk (its shape already checked: num_steps is the run's chunk_steps), or
  // says why it is dropped.
  virtual std::optional<service::Reject> Add(proto::TrajectoryChunk chunk,
                                             const CollectionState& now) = 0;
  // An actor died: true when the batch being collected loses its env copies.
  virtual bool ActorDied(uint32_t actor_id) = 0;
  virtual bool Complete() const = 0;
  // Fills *out from the chunks of one batch (and forgets them). REQUIRES: Complete().
  virtual void Assemble(bool imitation, int64_t version, AssembledBatch* out) = 0;
  // Env steps held in chunks not yet assembled.
  virtual int64_t PendingSteps() const = 0;
};

class SyncAssembler : public BatchAssembler {
 public:
  SyncAssembler(int chunk_steps, int chunks_per_batch)
      : chunk_steps_(chunk_steps), chunks_per_batch_(chunks_per_batch) {}

  // Starts batch `batch_id`, collected by `actors` (id -> their env ranges). REQUIRES: actors is
  // not empty.
  void Begin(int64_t batch_id, const std::map<uint32_t, ActorInfo>& actors);
  bool active() const { return active_; }
  int64_t batch_id() const { return batch_id_; }
  int chunks_per_batch() const { return chunks_per_batch_; }
  // The actors collecting the batch, by id.
  std::vector<uint32_t> actors() const;
  bool HasActor(uint32_t actor_id) const { return shares_.count(actor_id) > 0; }

  std::optional<service::Reject> Add(proto::TrajectoryChunk chunk, const CollectionState& now) override;
  bool ActorDied(uint32_t actor_id) override;
  bool Complete() const override;
  void Assemble(bool imitation, int64_t version, AssembledBatch* out) override;
  int64_t PendingSteps() const override;

 private:
  struct Share {
    int env_begin = 0, num_envs = 0;
    std::vector<std::optional<proto::TrajectoryChunk>> chunks;  // by chunk_index
  };
  const int chunk_steps_;
  const int chunks_per_batch_;
  int64_t batch_id_ = 0;
  bool active_ = false;
  std::map<uint32_t, Share> shares_;
};

class LaggedAssembler : public BatchAssembler {
 public:
  // target_steps: train.num_envs x train.steps_per_env.
  LaggedAssembler(int chunk_steps, int64_t target_steps)
      : chunk_steps_(chunk_steps), target_steps_(target_steps) {}

  std::optional<service::Reject> Add(proto::TrajectoryChunk chunk, const CollectionState& now) override;
  bool ActorDied(uint32_t) override { return false; }
  bool Complete() const override { return pool_steps_ >= target_steps_; }
  void Assemble(bool imitation, int64_t version, AssembledBatch* out) override;
  int64_t PendingSteps() const override { return pool_steps_; }

 private:
  const int chunk_steps_;
  const int64_t target_steps_;
  std::vector<proto::TrajectoryChunk> pool_;  // arrival order
  int64_t pool_steps_ = 0;
};

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_BATCH_ASSEMBLER_H_
