#include "common/service/chunk.h"

#include <cmath>

#include "absl/strings/str_cat.h"

namespace avdrl::service {
namespace {

// Bounds on the magnitudes a chunk may carry, far above anything an actor produces (observations
// are clipped to [-1, 1], the paper's reward is in [0, 1] a step, values are returns of at most a few
// hundred, log-probs of a 2-D Gaussian with log-std >= -20 are below 50) and far below what
// overflows float arithmetic in the update: a finite but absurd number (3e38) from one client
// would otherwise turn the parameters into NaN.
constexpr double kMaxObservation = 1e3;
constexpr double kMaxReward = 1e6;
constexpr double kMaxValue = 1e9;
constexpr double kMaxLogProb = 1e6;
constexpr double kMaxAction = 1e3;

template <typename Array>
std::optional<ChunkError> CheckArray(const Array& a, int64_t expected, const char* name, double bound) {
  if (a.size() != expected) {
    return ChunkError{Reject::kShape, absl::StrCat(name, " has ", a.size(), " values, expected ",
                                                   expected)};
  }
  for (int i = 0; i < a.size(); ++i) {
    const double v = a.Get(i);
    if (!std::isfinite(v)) {
      return ChunkError{Reject::kNonFinite, absl::StrCat(name, "[", i, "] is not finite")};
    }
    if (std::abs(v) > bound) {
      return ChunkError{Reject::kNonFinite, absl::StrCat(name, "[", i, "] = ", v, " is beyond +-", bound)};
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
  if ((err = CheckArray(c.observations(), te * s.obs_size, "observations", kMaxObservation))) return err;
  if ((err = CheckArray(c.actions(), te * s.action_dim, "actions", kMaxAction))) return err;
  if ((err = CheckArray(c.log_probs(), te, "log_probs", kMaxLogProb))) return err;
  if ((err = CheckArray(c.values(), te, "values", kMaxValue))) return err;
  if ((err = CheckArray(c.rewards(), te, "rewards", kMaxReward))) return err;
  if ((err = CheckArray(c.truncation_values(), te, "truncation_values", kMaxValue))) return err;
  if ((err = CheckArray(c.last_values(), c.num_envs(), "last_values", kMaxValue))) return err;
  if ((err = CheckFlags(c.terminated(), te, "terminated"))) return err;
  if ((err = CheckFlags(c.truncated(), te, "truncated"))) return err;
  if (c.expert_means_size() > 0 || c.expert_values_size() > 0) {
    if ((err = CheckArray(c.expert_means(), te * s.action_dim, "expert_means", kMaxAction))) return err;
    if ((err = CheckArray(c.expert_values(), te, "expert_values", kMaxValue))) return err;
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
