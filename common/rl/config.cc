#include "common/rl/config.h"

#include <cmath>
#include <cstdint>

#include "absl/strings/str_cat.h"
#include "common/nn/model_spec.h"
#include "common/sim/params.h"
#include "common/util/proto_io.h"
#include "google/protobuf/descriptor.h"
#include "google/protobuf/message.h"

namespace avdrl::rl {
namespace {

// Limits that only keep typos from allocating the machine away.
constexpr int64_t kMaxMinibatch = int64_t{1} << 20;
constexpr int kMaxEpochs = 1000;
constexpr int kMaxThreads = 16;
constexpr int kMaxEnvs = 4096;
constexpr int kMaxStepsPerEnv = 1 << 20;
constexpr int64_t kMaxEnvSteps = int64_t{1} << 40;
constexpr int kMaxKeep = 1000;
constexpr double kMaxClip = 10;
constexpr double kMaxCoef = 1e6;

// lo < v <= hi (open_lo) or lo <= v <= hi; NaN fails both.
absl::Status Real(const char* field, double v, double lo, double hi, bool open_lo = false,
                  bool open_hi = false) {
  const bool ok = (open_lo ? v > lo : v >= lo) && (open_hi ? v < hi : v <= hi);
  if (ok) return absl::OkStatus();
  return absl::InvalidArgumentError(absl::StrCat(field, " must be in ", open_lo ? "(" : "[", lo,
                                                 ", ", hi, open_hi ? ")" : "]", ", got ", v));
}

absl::Status Int(const char* field, int64_t v, int64_t lo, int64_t hi) {
  if (v >= lo && v <= hi) return absl::OkStatus();
  return absl::InvalidArgumentError(
      absl::StrCat(field, " must be in [", lo, ", ", hi, "], got ", v));
}

#define AVDRL_RETURN_IF_ERROR(expr)            \
  do {                                         \
    if (absl::Status _s = (expr); !_s.ok()) return _s; \
  } while (false)

absl::Status ValidatePpo(const proto::PpoConfig& c) {
  AVDRL_RETURN_IF_ERROR(Real("ppo.learning_rate", c.learning_rate(), 0, 1, true));
  AVDRL_RETURN_IF_ERROR(Int("ppo.minibatch_size", c.minibatch_size(), 1, kMaxMinibatch));
  AVDRL_RETURN_IF_ERROR(Int("ppo.num_epochs", c.num_epochs(), 1, kMaxEpochs));
  AVDRL_RETURN_IF_ERROR(Real("ppo.gamma", c.gamma(), 0, 1));
  AVDRL_RETURN_IF_ERROR(Real("ppo.gae_lambda", c.gae_lambda(), 0, 1));
  AVDRL_RETURN_IF_ERROR(Real("ppo.clip_range", c.clip_range(), 0, kMaxClip, true));
  AVDRL_RETURN_IF_ERROR(Real("ppo.clip_range_vf", c.clip_range_vf(), 0, kMaxCoef));
  AVDRL_RETURN_IF_ERROR(Real("ppo.ent_coef", c.ent_coef(), 0, kMaxCoef));
  AVDRL_RETURN_IF_ERROR(Real("ppo.vf_coef", c.vf_coef(), 0, kMaxCoef));
  AVDRL_RETURN_IF_ERROR(Real("ppo.max_grad_norm", c.max_grad_norm(), 0, kMaxCoef));
  AVDRL_RETURN_IF_ERROR(Real("ppo.target_kl", c.target_kl(), 0, kMaxClip));
  AVDRL_RETURN_IF_ERROR(Real("ppo.adam_eps", c.adam_eps(), 0, 1, true));
  AVDRL_RETURN_IF_ERROR(Real("ppo.adam_beta1", c.adam_beta1(), 0, 1, false, true));
  AVDRL_RETURN_IF_ERROR(Real("ppo.adam_beta2", c.adam_beta2(), 0, 1, false, true));
  AVDRL_RETURN_IF_ERROR(Int("ppo.num_threads", c.num_threads(), 1, kMaxThreads));
  if (!proto::LearningRateSchedule_IsValid(c.learning_rate_schedule())) {
    return absl::InvalidArgumentError("ppo.learning_rate_schedule is not a known schedule");
  }
  return absl::OkStatus();
}

absl::Status ValidateImitation(const proto::ImitationConfig& c) {
  AVDRL_RETURN_IF_ERROR(Real("imitation.learning_rate", c.learning_rate(), 0, 1, true));
  AVDRL_RETURN_IF_ERROR(Int("imitation.minibatch_size", c.minibatch_size(), 1, kMaxMinibatch));
  AVDRL_RETURN_IF_ERROR(Int("imitation.num_epochs", c.num_epochs(), 1, kMaxEpochs));
  AVDRL_RETURN_IF_ERROR(Real("imitation.action_weight", c.action_weight(), 0, kMaxCoef));
  AVDRL_RETURN_IF_ERROR(Real("imitation.value_weight", c.value_weight(), 0, kMaxCoef));
  if (c.action_weight() == 0 && c.value_weight() == 0) {
    return absl::InvalidArgumentError(
        "imitation.action_weight and imitation.value_weight are both 0: nothing to imitate");
  }
  AVDRL_RETURN_IF_ERROR(Real("imitation.max_grad_norm", c.max_grad_norm(), 0, kMaxCoef));
  AVDRL_RETURN_IF_ERROR(Real("imitation.adam_eps", c.adam_eps(), 0, 1, true));
  AVDRL_RETURN_IF_ERROR(Real("imitation.adam_beta1", c.adam_beta1(), 0, 1, false, true));
  AVDRL_RETURN_IF_ERROR(Real("imitation.adam_beta2", c.adam_beta2(), 0, 1, false, true));
  AVDRL_RETURN_IF_ERROR(Int("imitation.num_threads", c.num_threads(), 1, kMaxThreads));
  return absl::OkStatus();
}

absl::Status ValidateTrain(const proto::RunConfig& config) {
  const proto::TrainConfig& c = config.train();
  AVDRL_RETURN_IF_ERROR(Int("train.num_envs", c.num_envs(), 1, kMaxEnvs));
  AVDRL_RETURN_IF_ERROR(Int("train.steps_per_env", c.steps_per_env(), 1, kMaxStepsPerEnv));
  AVDRL_RETURN_IF_ERROR(Int("train.total_env_steps", c.total_env_steps(), 0, kMaxEnvSteps));
  AVDRL_RETURN_IF_ERROR(
      Int("train.checkpoint_every_updates", c.checkpoint_every_updates(), 0, kMaxEnvSteps));
  AVDRL_RETURN_IF_ERROR(Int("train.keep_checkpoints", c.keep_checkpoints(), 1, kMaxKeep));
  AVDRL_RETURN_IF_ERROR(Int("train.imitation_env_steps", c.imitation_env_steps(), 0, kMaxEnvSteps));
  const int64_t rollout = int64_t{c.num_envs()} * c.steps_per_env();
  if (config.ppo().minibatch_size() > rollout) {
    return absl::InvalidArgumentError(absl::StrCat(
        "ppo.minibatch_size (", config.ppo().minibatch_size(),
        ") must be <= train.num_envs * train.steps_per_env (", rollout, ")"));
  }
  const bool imitation = c.imitation_env_steps() > 0;
  if (imitation && c.expert_checkpoint().empty()) {
    return absl::InvalidArgumentError(
        "train.imitation_env_steps > 0 needs train.expert_checkpoint (the expert to imitate)");
  }
  if (!imitation && !c.expert_checkpoint().empty()) {
    return absl::InvalidArgumentError(
        "train.expert_checkpoint is set but train.imitation_env_steps is 0 (no imitation stage)");
  }
  if (c.dagger() && !imitation) {
    return absl::InvalidArgumentError("train.dagger needs an imitation stage "
                                      "(train.imitation_env_steps > 0)");
  }
  if (imitation && config.imitation().minibatch_size() > rollout) {
    return absl::InvalidArgumentError(absl::StrCat(
        "imitation.minibatch_size (", config.imitation().minibatch_size(),
        ") must be <= train.num_envs * train.steps_per_env (", rollout, ")"));
  }
  return absl::OkStatus();
}

}  // namespace

// Every floating-point field set anywhere in `msg` must be finite: no setting of avdrl means
// infinity or NaN, and one that slips through a "> 0" check misbehaves far from its cause.
static absl::Status CheckAllFinite(const google::protobuf::Message& msg, const std::string& prefix) {
  const google::protobuf::Reflection* r = msg.GetReflection();
  std::vector<const google::protobuf::FieldDescriptor*> fields;
  r->ListFields(msg, &fields);
  for (const google::protobuf::FieldDescriptor* f : fields) {
    const std::string name = prefix.empty() ? f->name() : absl::StrCat(prefix, ".", f->name());
    if (f->is_repeated()) continue;  // no repeated numbers in a RunConfig
    double v = 0;
    switch (f->cpp_type()) {
      case google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE:
        AVDRL_RETURN_IF_ERROR(CheckAllFinite(r->GetMessage(msg, f), name));
        continue;
      case google::protobuf::FieldDescriptor::CPPTYPE_DOUBLE: v = r->GetDouble(msg, f); break;
      case google::protobuf::FieldDescriptor::CPPTYPE_FLOAT: v = r->GetFloat(msg, f); break;
      default: continue;
    }
    if (!std::isfinite(v)) return absl::InvalidArgumentError(absl::StrCat(name, " must be finite, got ", v));
  }
  return absl::OkStatus();
}

absl::Status ValidateRunConfig(const proto::RunConfig& config) {
  AVDRL_RETURN_IF_ERROR(CheckAllFinite(config, ""));
  if (absl::StatusOr<sim::SimParams> p = sim::SimParams::FromProto(config.sim()); !p.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("sim: ", p.status().message()));
  }
  if (absl::StatusOr<proto::ModelSpec> s = nn::MakeModelSpec(config.model(), "model"); !s.ok()) {
    return s.status();
  }
  AVDRL_RETURN_IF_ERROR(ValidatePpo(config.ppo()));
  AVDRL_RETURN_IF_ERROR(ValidateImitation(config.imitation()));
  AVDRL_RETURN_IF_ERROR(ValidateTrain(config));
  return absl::OkStatus();
}

std::string ConfigOverrides::ToString() const {
  std::string out;
  for (const std::string& a : sets) absl::StrAppend(&out, out.empty() ? "" : " ", "--set ", a);
  if (seed) absl::StrAppend(&out, out.empty() ? "" : " ", "--seed ", *seed);
  return out;
}

absl::Status ApplyConfigOverrides(const ConfigOverrides& overrides, const std::string& source,
                                  proto::RunConfig* config) {
  const proto::RunConfig original = *config;
  for (const std::string& a : overrides.sets) {
    if (absl::Status s = SetTextProtoField(a, config); !s.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("--set ", s.message()));
    }
  }
  if (overrides.seed) config->mutable_train()->set_seed(*overrides.seed);
  const absl::Status full = ValidateRunConfig(*config);
  if (full.ok()) return full;
  // Blame the first override after which the config fails the same way, when there is one.
  proto::RunConfig partial = original;
  if (ValidateRunConfig(partial).ok()) {
    for (const std::string& a : overrides.sets) {
      (void)SetTextProtoField(a, &partial);
      const absl::Status s = ValidateRunConfig(partial);
      if (s.ok()) continue;
      if (s.message() == full.message()) {
        return absl::InvalidArgumentError(absl::StrCat("--set ", a, ": ", full.message()));
      }
      break;
    }
  }
  return absl::InvalidArgumentError(
      absl::StrCat(source, overrides.empty() ? "" : absl::StrCat(" with ", overrides.ToString()), ": ",
                   full.message()));
}

absl::StatusOr<proto::RunConfig> LoadRunConfig(const std::string& path, const ConfigOverrides& overrides) {
  proto::RunConfig config;
  if (absl::Status s = ReadTextProtoFile(path, &config); !s.ok()) return s;
  if (config.ByteSizeLong() == 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        path, ": sets no field (an empty RunConfig would train every default); write the sections "
              "to use, or start from a preset (--preset paper_baseline, deploy/configs/)"));
  }
  if (absl::Status s = ApplyConfigOverrides(overrides, path, &config); !s.ok()) return s;
  return config;
}

}  // namespace avdrl::rl
