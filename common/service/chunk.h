// Validation of incoming trajectory chunks: protocol, shapes and finite numbers. Identity checks
// (actor, env range, version) need the learner's state and live in learner/.
#ifndef AVDRL_COMMON_SERVICE_CHUNK_H_
#define AVDRL_COMMON_SERVICE_CHUNK_H_

#include <optional>
#include <string>

#include "common/service/messages.h"
#include "common/sim/shapes.h"
#include "proto/wire.pb.h"

namespace avdrl::service {

struct ChunkShape {
  int obs_size = sim::kObsSize;  // floats per observation
  int action_dim = sim::kActionDim;
  int max_envs = 1 << 16;
  int max_steps = 1 << 16;
};

struct ChunkError {
  Reject reason;
  std::string message;
};

// nullopt when the chunk is well-formed: protocol version, 1 <= E, T within bounds, every array of
// the length its header implies (expert labels either absent or complete), flags 0/1, all floats
// finite.
std::optional<ChunkError> ValidateChunk(const proto::TrajectoryChunk& chunk, const ChunkShape& shape);

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_CHUNK_H_
