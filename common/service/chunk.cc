#include "common/service/chunk.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace avdrl::service {
namespace {

template <typename Array>
std::optional<ChunkError> CheckArray(const Array& a, int64_t expected, const char* name) {
  if (a.size() != expected) {
    return ChunkError{Reject::kShape, absl::StrCat(name, " has ", a.size(), " values, expected ",
                                                   expected)};
  }
  for (int i = 0; i < a.size(); ++i) {
    if (!std::isfinite(a.Get(i))) {
      return ChunkError{Reject::kNonFinite, absl::StrCat(name, "[", i, "] is not finite")};
    }
  }
  return std::nullopt;
}

std::optional<ChunkError> CheckFlags(const std::string& flags, int64_t expected, const char* name) {
  if (static_cast<int64_t>(flags.size()) != expected) {
    return ChunkError{Reject::kShape, absl::StrCat(name, " has ", flags.size(), " flags, expected ",
                                                   expected)};
  }
  for (char c : flags) {
    if (c != 0 && c != 1) return ChunkError{Reject::kShape, absl::StrCat(name, " holds a non 0/1 flag")};
  }
  return std::nullopt;
}

}  // namespace

std::optional<ChunkError> ValidateChunk(const proto::TrajectoryChunk& c, const ChunkShape& s) {
  if (c.protocol() != kProtocolVersion) {
    return ChunkError{Reject::kProtocol, absl::StrCat("protocol version ", c.protocol(),
                                                      ", expected ", kProtocolVersion)};
  }
  if (c.num_envs() < 1 || c.num_envs() > s.max_envs || c.num_steps() < 1 ||
      c.num_steps() > s.max_steps || c.env_begin() < 0) {
    return ChunkError{Reject::kShape, absl::StrCat("bad header: env_begin ", c.env_begin(),
                                                   ", num_envs ", c.num_envs(), ", num_steps ",
                                                   c.num_steps())};
  }
  const int64_t te = static_cast<int64_t>(c.num_envs()) * c.num_steps();
  std::optional<ChunkError> err;
  if ((err = CheckArray(c.observations(), te * s.obs_size, "observations"))) return err;
  if ((err = CheckArray(c.actions(), te * s.action_dim, "actions"))) return err;
  if ((err = CheckArray(c.log_probs(), te, "log_probs"))) return err;
  if ((err = CheckArray(c.values(), te, "values"))) return err;
  if ((err = CheckArray(c.rewards(), te, "rewards"))) return err;
  if ((err = CheckArray(c.truncation_values(), te, "truncation_values"))) return err;
  if ((err = CheckArray(c.last_values(), c.num_envs(), "last_values"))) return err;
  if ((err = CheckFlags(c.terminated(), te, "terminated"))) return err;
  if ((err = CheckFlags(c.truncated(), te, "truncated"))) return err;
  if (c.expert_means_size() > 0 || c.expert_values_size() > 0) {
    if ((err = CheckArray(c.expert_means(), te * s.action_dim, "expert_means"))) return err;
    if ((err = CheckArray(c.expert_values(), te, "expert_values"))) return err;
  }
  for (const auto& ep : c.episodes()) {
    if (!std::isfinite(ep.episode_return()) || !std::isfinite(ep.distance_m()) ||
        !std::isfinite(ep.mean_speed_mps())) {
      return ChunkError{Reject::kNonFinite, "an episode summary is not finite"};
    }
  }
  return std::nullopt;
}

}  // namespace avdrl::service
