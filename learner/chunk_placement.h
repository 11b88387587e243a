// Where an accepted trajectory chunk goes in the learner's rollout batch.
#ifndef AVDRL_LEARNER_CHUNK_PLACEMENT_H_
#define AVDRL_LEARNER_CHUNK_PLACEMENT_H_

#include "common/rl/rollout.h"
#include "proto/wire.pb.h"

namespace avdrl::learner {

// Copies chunk `c` (T steps x E envs, step-major) into columns [col, col + E) and steps
// [t0, t0 + T) of `b`; with `imitation`, the expert's labels too.
// REQUIRES: service::ValidateChunk(c) passed; t0 + T <= b->num_steps; col + E <= b->num_envs; b
// sized with expert labels when `imitation`, and c carries them (the learner rejects an
// imitation-phase chunk without labels before it gets here).
void PlaceChunk(const proto::TrajectoryChunk& c, int t0, int col, bool imitation, rl::RolloutBatch* b);

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_CHUNK_PLACEMENT_H_
