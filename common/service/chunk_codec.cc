#include "common/service/chunk_codec.h"

#include <algorithm>
#include <cstdint>
#include <string>

#include "common/nn/check.h"

namespace avdrl::service {
namespace {

// Rows [0, n) of each of `steps` steps of `from` (width values a row, n rows a step) to rows
// [col, col + n) of steps [t0, t0 + steps) of `to` (envs rows a step).
template <typename From, typename To>
void PlaceRows(const From* from, int steps, int n, int t0, int col, int envs, int width, To* to) {
  for (int t = 0; t < steps; ++t) {
    const From* src = from + (int64_t{t} * n) * width;
    To* dst = to + (int64_t{t0 + t} * envs + col) * width;
    for (int64_t k = 0; k < int64_t{n} * width; ++k) dst[k] = static_cast<To>(src[k]);
  }
}

template <typename T>
void Assign(const std::vector<T>& v, google::protobuf::RepeatedField<T>* out) {
  out->Assign(v.begin(), v.end());
}

}  // namespace

void PackChunk(const rl::RolloutBatch& b, const std::vector<sim::FinishedEpisode>& episodes,
               int env_begin, bool imitation, proto::TrajectoryChunk* c) {
  AVDRL_CHECK(!imitation || static_cast<int64_t>(b.expert_values.size()) == b.size());
  c->set_env_begin(env_begin);
  c->set_num_envs(b.num_envs);
  c->set_num_steps(b.num_steps);
  // A RolloutBatch is already step-major over its copies: the chunk's arrays are its arrays.
  Assign(b.observations, c->mutable_observations());
  Assign(b.actions, c->mutable_actions());
  Assign(b.log_probs, c->mutable_log_probs());
  Assign(b.values, c->mutable_values());
  Assign(b.rewards, c->mutable_rewards());
  Assign(b.final_values, c->mutable_truncation_values());
  Assign(b.last_values, c->mutable_last_values());
  c->set_terminated(std::string(b.terminated.begin(), b.terminated.end()));
  c->set_truncated(std::string(b.truncated.begin(), b.truncated.end()));
  if (imitation) {
    Assign(b.expert_means, c->mutable_expert_means());
    Assign(b.expert_values, c->mutable_expert_values());
  } else {
    c->clear_expert_means();
    c->clear_expert_values();
  }
  c->clear_episodes();
  for (const sim::FinishedEpisode& f : episodes) {
    *c->add_episodes() = ToEpisodeSummary(env_begin + f.env, f.stats);
  }
}

void PlaceChunk(const proto::TrajectoryChunk& c, int t0, int col, bool imitation, rl::RolloutBatch* b) {
  const int steps = c.num_steps(), n = c.num_envs(), envs = b->num_envs;
  AVDRL_CHECK(t0 + steps <= b->num_steps && col + n <= envs);
  auto place = [&](const auto* from, auto* to, int width) {
    PlaceRows(from, steps, n, t0, col, envs, width, to);
  };
  place(c.observations().data(), b->observations.data(), rl::kObsSize);
  place(c.actions().data(), b->actions.data(), rl::kActionDim);
  place(c.log_probs().data(), b->log_probs.data(), 1);
  place(c.values().data(), b->values.data(), 1);
  place(c.rewards().data(), b->rewards.data(), 1);
  place(c.truncation_values().data(), b->final_values.data(), 1);
  place(reinterpret_cast<const uint8_t*>(c.terminated().data()), b->terminated.data(), 1);
  place(reinterpret_cast<const uint8_t*>(c.truncated().data()), b->truncated.data(), 1);
  if (imitation) {
    place(c.expert_means().data(), b->expert_means.data(), rl::kActionDim);
    place(c.expert_values().data(), b->expert_values.data(), 1);
  }
}

proto::EpisodeSummary ToEpisodeSummary(int env, const sim::EpisodeStats& stats) {
  proto::EpisodeSummary s;
  s.set_env(env);
  s.set_episode_return(stats.episode_return);
  s.set_length(stats.length);
  s.set_crashed(stats.crashed);
  s.set_offroad(stats.offroad);
  s.set_distance_m(stats.distance_m);
  s.set_mean_speed_mps(stats.mean_speed_mps);
  return s;
}

sim::EpisodeStats ToEpisodeStats(const proto::EpisodeSummary& s) {
  sim::EpisodeStats e;
  e.episode_return = s.episode_return();
  e.length = s.length();
  e.crashed = s.crashed();
  e.offroad = s.offroad();
  e.distance_m = s.distance_m();
  e.mean_speed_mps = s.mean_speed_mps();
  return e;
}

}  // namespace avdrl::service
