#include "common/rl/rollout.h"

#include <algorithm>

#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"

namespace avdrl::rl {
namespace {

absl::Status CheckFloats(const std::vector<float>& v, int64_t expected, const char* name) {
  if (static_cast<int64_t>(v.size()) != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("rollout batch: ", name, " has ", v.size(), " values, expected ", expected));
  }
  for (size_t k = 0; k < v.size(); ++k) {
    if (!std::isfinite(v[k])) {
      return absl::InvalidArgumentError(
          absl::StrCat("rollout batch: ", name, "[", k, "] is not finite (", v[k], ")"));
    }
  }
  return absl::OkStatus();
}

absl::Status CheckFlags(const std::vector<uint8_t>& v, int64_t expected, const char* name) {
  if (static_cast<int64_t>(v.size()) != expected) {
    return absl::InvalidArgumentError(
        absl::StrCat("rollout batch: ", name, " has ", v.size(), " values, expected ", expected));
  }
  for (size_t k = 0; k < v.size(); ++k) {
    if (v[k] > 1) {
      return absl::InvalidArgumentError(
          absl::StrCat("rollout batch: ", name, "[", k, "] is ", int{v[k]}, ", not 0 or 1"));
    }
  }
  return absl::OkStatus();
}

// Rows [0, n) of each of T steps of `part` (width floats a row) to rows [begin, begin + n) of `whole`.
template <typename T>
void PlaceStepMajor(const std::vector<T>& part, int steps, int n, int begin, int envs, int width,
                    std::vector<T>* whole) {
  for (int t = 0; t < steps; ++t) {
    std::copy_n(part.data() + (int64_t{t} * n) * width, static_cast<size_t>(n) * width,
                whole->data() + (int64_t{t} * envs + begin) * width);
  }
}

}  // namespace

void PlaceEnvColumns(const RolloutBatch& part, int begin, RolloutBatch* whole) {
  const int steps = part.num_steps, n = part.num_envs, envs = whole->num_envs;
  auto place = [&](const auto& from, auto* to, int width) {
    PlaceStepMajor(from, steps, n, begin, envs, width, to);
  };
  place(part.observations, &whole->observations, kObsSize);
  place(part.actions, &whole->actions, kActionDim);
  place(part.log_probs, &whole->log_probs, 1);
  place(part.values, &whole->values, 1);
  place(part.rewards, &whole->rewards, 1);
  place(part.terminated, &whole->terminated, 1);
  place(part.truncated, &whole->truncated, 1);
  place(part.final_values, &whole->final_values, 1);
  std::copy(part.last_values.begin(), part.last_values.end(), whole->last_values.begin() + begin);
  if (!part.expert_means.empty()) {
    place(part.expert_means, &whole->expert_means, kActionDim);
    place(part.expert_values, &whole->expert_values, 1);
  }
}

void RolloutBatch::Resize(int steps, int envs, bool with_expert_labels) {
  num_steps = steps;
  num_envs = envs;
  const size_t n = static_cast<size_t>(steps) * envs;
  observations.resize(n * kObsSize);
  actions.resize(n * kActionDim);
  log_probs.resize(n);
  values.resize(n);
  rewards.resize(n);
  terminated.resize(n);
  truncated.resize(n);
  final_values.resize(n);
  last_values.resize(envs);
  expert_means.resize(with_expert_labels ? n * kActionDim : 0);
  expert_values.resize(with_expert_labels ? n : 0);
}

absl::Status ValidateRolloutBatch(const RolloutBatch& b, bool need_expert_labels) {
  if (b.num_steps <= 0 || b.num_envs <= 0) {
    return absl::InvalidArgumentError(absl::StrCat("rollout batch: ", b.num_steps, " steps x ",
                                                   b.num_envs, " envs is empty"));
  }
  const int64_t n = b.size();
  for (absl::Status s : {CheckFloats(b.observations, n * kObsSize, "observations"),
                         CheckFloats(b.actions, n * kActionDim, "actions"),
                         CheckFloats(b.log_probs, n, "log_probs"), CheckFloats(b.values, n, "values"),
                         CheckFloats(b.rewards, n, "rewards"),
                         CheckFlags(b.terminated, n, "terminated"),
                         CheckFlags(b.truncated, n, "truncated"),
                         CheckFloats(b.final_values, n, "final_values"),
                         CheckFloats(b.last_values, b.num_envs, "last_values")}) {
    if (!s.ok()) return s;
  }
  if (need_expert_labels) {
    if (absl::Status s = CheckFloats(b.expert_means, n * kActionDim, "expert_means"); !s.ok()) return s;
    if (absl::Status s = CheckFloats(b.expert_values, n, "expert_values"); !s.ok()) return s;
  }
  return absl::OkStatus();
}

}  // namespace avdrl::rl
