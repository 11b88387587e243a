// A trajectory chunk as the learner's PULL socket receives it: parsed, validated
// (service::ValidateChunk), checked against the run like the learner's network thread does
// (steps per chunk, env range, expert labels in the imitation phase), then placed in a batch.
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_quiet.h"
#include "common/rl/rollout.h"
#include "common/service/chunk.h"
#include "common/service/chunk_codec.h"
#include "proto/wire.pb.h"

namespace {
constexpr int kRunEnvs = 16;    // train.num_envs of the run the chunk is sent to
constexpr int kChunkSteps = 4;  // learner.chunk_steps
}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  avdrl::proto::TrajectoryChunk c;
  if (!c.ParseFromArray(data, static_cast<int>(size))) return 0;
  avdrl::service::ChunkShape shape;
  shape.max_envs = kRunEnvs;
  if (avdrl::service::ValidateChunk(c, shape).has_value()) return 0;
  if (c.num_steps() != kChunkSteps || c.env_begin() + c.num_envs() > kRunEnvs) return 0;
  const bool imitation = c.phase() == avdrl::proto::PHASE_IMITATION;
  if (imitation && c.expert_means_size() == 0) return 0;
  avdrl::rl::RolloutBatch batch;
  batch.Resize(2 * kChunkSteps, kRunEnvs, imitation);
  avdrl::service::PlaceChunk(c, kChunkSteps, c.env_begin(), imitation, &batch);
  return 0;
}
