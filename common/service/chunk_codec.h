// The chunk codec: the one place that knows how a trajectory chunk (proto::TrajectoryChunk, wire.proto)
// lays out a rollout. An actor packs the T x E batch of its env copies into a chunk (PackChunk);
// the learner places each accepted chunk into its T' x E' update batch at a step and column offset
// (PlaceChunk); episode summaries cross the wire as proto::EpisodeSummary (ToEpisodeSummary,
// ToEpisodeStats).
//
// Layout: every per-sample array is step-major, element (t, e[, k]) at index (t * E + e)[ * K + k],
// the layout of rl::RolloutBatch itself; terminated / truncated are strings of 0/1 bytes; last_values
// has E entries; expert_means / expert_values are present only in the imitation phase. The chunk's
// header (protocol, actor, sequence, version, phase, batch) is the caller's.
#ifndef AVDRL_COMMON_SERVICE_CHUNK_CODEC_H_
#define AVDRL_COMMON_SERVICE_CHUNK_CODEC_H_

#include <vector>

#include "common/rl/rollout.h"
#include "common/sim/env.h"
#include "common/sim/vec_env.h"
#include "proto/wire.pb.h"

namespace avdrl::service {

// Writes `b` (T x E for the copies [env_begin, env_begin + E)), with the expert's labels when
// `imitation`, and `episodes` (copy indices local to `b`) into `c`'s body: num_envs, num_steps,
// env_begin, every array and the episode summaries (global copy indices). Leaves the header alone
// and replaces whatever body `c` had. REQUIRES: b sized for T x E, with labels when `imitation`.
void PackChunk(const rl::RolloutBatch& b, const std::vector<sim::FinishedEpisode>& episodes,
               int env_begin, bool imitation, proto::TrajectoryChunk* c);

// Copies chunk `c` (T steps x E envs) into columns [col, col + E) and steps [t0, t0 + T) of `b`;
// with `imitation`, the expert's labels too. last_values are not placed: they bootstrap only the
// batch's last step (the caller copies those of the last chunk of a column).
// REQUIRES: service::ValidateChunk(c) passed; t0 + T <= b->num_steps; col + E <= b->num_envs; b
// sized with expert labels when `imitation`, and c carries them.
void PlaceChunk(const proto::TrajectoryChunk& c, int t0, int col, bool imitation, rl::RolloutBatch* b);

// An episode's statistics on the wire and back. The running speed sum behind mean_speed_mps does
// not travel (0 after ToEpisodeStats; nothing downstream of an episode's end reads it).
proto::EpisodeSummary ToEpisodeSummary(int env, const sim::EpisodeStats& stats);
sim::EpisodeStats ToEpisodeStats(const proto::EpisodeSummary& s);

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_CHUNK_CODEC_H_
