// Where the evaluator gets a policy: a checkpoint file, or the learner's control socket
// (GetCheckpoint over service::ControlClient, with a deadline), and the checks that turn a
// proto::Checkpoint into something that can drive episodes (EvalPolicy).
#ifndef AVDRL_EVALUATOR_CHECKPOINT_SOURCE_H_
#define AVDRL_EVALUATOR_CHECKPOINT_SOURCE_H_

#include <chrono>
#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/nn/policy_net.h"
#include "common/service/control_client.h"
#include "common/sim/params.h"
#include "proto/checkpoint.pb.h"
#include "proto/eval.pb.h"

namespace avdrl::evaluator {

// The --checkpoint argument: PATH, or tcp://HOST:PORT with an optional @latest or @VERSION.
struct CheckpointSource {
  bool from_learner = false;
  std::string path;                // a file (from_learner == false)
  std::string endpoint;            // tcp://HOST:PORT (from_learner)
  std::optional<int64_t> version;  // from_learner: unset means the latest
  std::string text;                // the argument as given

  std::string Describe() const;    // "checkpoint file 'x'" / "learner tcp://h:p (latest)"
};

// InvalidArgument naming the text for a malformed endpoint or selector.
absl::StatusOr<CheckpointSource> ParseCheckpointSource(const std::string& text);

// Reads a binary checkpoint. NotFound naming the path when it does not exist; InvalidArgument
// when it does not parse.
absl::StatusOr<proto::Checkpoint> ReadCheckpointFile(const std::string& path);

// One GetCheckpoint request (latest when `version` is unset) on `client`, waiting until `timeout`.
// DeadlineExceeded naming the endpoint when the learner does not answer in time (unreachable, or
// silent); NotFound when it answers that it has no such checkpoint; FailedPrecondition/Internal
// for other Error replies or a reply of the wrong kind.
absl::StatusOr<proto::CheckpointReply> PullCheckpoint(service::ControlClient* client,
                                                      std::optional<int64_t> version,
                                                      std::chrono::milliseconds timeout);

// The simulator's scripted egos (common/sim/scripted_policy.h), which the evaluator drives in place
// of a checkpoint to put a reference row beside the learned models.
enum class ScriptedDriver {
  kIdm,     // IDM throttle toward the ego's initial speed, lane keeping, no lane changes
  kRandom,  // uniform actions in [-1, 1]^2, from episode k's noise generator
};
// "idm" / "random"; InvalidArgument listing the names otherwise.
absl::StatusOr<ScriptedDriver> ParseScriptedDriver(const std::string& name);
const char* ScriptedDriverName(ScriptedDriver driver);
std::vector<std::string> ScriptedDriverNames();

// A validated policy with the simulator it is evaluated in: a network from a checkpoint, or a
// scripted driver. Immutable and shareable by threads.
class EvalPolicy {
 public:
  // Checks the checkpoint (`what` names it in errors): a model spec that nn::ValidateModelSpec
  // accepts (InvalidArgument "... model spec does not validate: ..."), parameter_count finite
  // parameters (InvalidArgument), and a simulator config (the checkpoint's config.sim, or
  // `sim_override` when given) that sim::SimParams::FromProto accepts.
  static absl::StatusOr<std::shared_ptr<EvalPolicy>> Create(
      proto::Checkpoint checkpoint, const std::string& what,
      const std::optional<proto::SimConfig>& sim_override = std::nullopt);

  // A scripted ego in the simulator `sim_config` (InvalidArgument when it does not validate). Its
  // info names the driver (scripted_policy) and has no attention heads or parameters.
  static absl::StatusOr<std::shared_ptr<EvalPolicy>> CreateScripted(ScriptedDriver driver,
                                                                     const proto::SimConfig& sim_config);

  // The driver when the policy is scripted; then net() and params() must not be used.
  const std::optional<ScriptedDriver>& scripted() const { return scripted_; }
  const nn::PolicyNet<float>& net() const { return *net_; }
  const float* params() const { return params_.data(); }
  const sim::SimParams& sim() const { return sim_; }
  const proto::SimConfig& sim_config() const { return sim_config_; }
  const proto::CheckpointInfo& info() const { return info_; }
  proto::CheckpointInfo* mutable_info() { return &info_; }
  int attention_heads() const { return net_ ? net_->attention_heads() : 0; }

 private:
  EvalPolicy() = default;

  std::optional<nn::PolicyNet<float>> net_;
  std::optional<ScriptedDriver> scripted_;
  std::vector<float> params_;
  sim::SimParams sim_{};
  proto::SimConfig sim_config_;
  proto::CheckpointInfo info_;
};

// Reads or pulls the checkpoint `source` names and validates it. `socket_setup` (e.g. CURVE client
// keys, service::CurveClientSetup) is used only for a learner source (a fresh ControlClient per
// call).
absl::StatusOr<std::shared_ptr<const EvalPolicy>> LoadPolicy(
    const CheckpointSource& source, std::chrono::milliseconds timeout,
    const std::optional<proto::SimConfig>& sim_override = std::nullopt,
    service::ControlClient::SocketSetup socket_setup = nullptr);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_CHECKPOINT_SOURCE_H_
