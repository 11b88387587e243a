#include "evaluator/checkpoint_source.h"

#include "common/rl/checkpoint.h"

#include <cmath>
#include <filesystem>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/nn/model_spec.h"
#include "common/service/endpoint.h"
#include "common/util/proto_io.h"

namespace avdrl::evaluator {

std::string CheckpointSource::Describe() const {
  if (!from_learner) return absl::StrCat("checkpoint file '", path, "'");
  return absl::StrCat("learner ", endpoint, " (",
                      version ? absl::StrCat("version ", *version) : std::string("latest"), ")");
}

absl::StatusOr<CheckpointSource> ParseCheckpointSource(const std::string& text) {
  CheckpointSource src;
  src.text = text;
  if (text.empty()) return absl::InvalidArgumentError("--checkpoint is empty");
  if (!absl::StartsWith(text, "tcp://")) {
    src.path = text;
    return src;
  }
  src.from_learner = true;
  std::string endpoint = text;
  const size_t at = text.rfind('@');
  if (at != std::string::npos) {
    endpoint = text.substr(0, at);
    const std::string sel = text.substr(at + 1);
    int64_t v = 0;
    if (sel == "latest") {
      // unset version
    } else if (absl::SimpleAtoi(sel, &v) && v >= 0) {
      src.version = v;
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat("'", text, "': after '@' expected 'latest' or a version number >= 0, got '",
                       sel, "'"));
    }
  }
  absl::StatusOr<service::Endpoint> ep = service::ParseEndpoint(endpoint);
  if (!ep.ok()) return ep.status();
  src.endpoint = ep->ToString();
  return src;
}

absl::StatusOr<proto::Checkpoint> ReadCheckpointFile(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return absl::NotFoundError(absl::StrCat("checkpoint file '", path, "' does not exist"));
  }
  proto::Checkpoint ckpt;
  if (absl::Status st = ReadBinaryProtoFile(path, &ckpt); !st.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot read checkpoint '", path, "': ", st.message()));
  }
  return ckpt;
}

absl::StatusOr<proto::CheckpointReply> PullCheckpoint(service::ControlClient* client,
                                                      std::optional<int64_t> version,
                                                      std::chrono::milliseconds timeout) {
  proto::Envelope request;
  proto::GetCheckpoint* get = request.mutable_get_checkpoint();
  if (version) get->set_version(*version);
  const std::string what =
      absl::StrCat(version ? absl::StrCat("checkpoint version ", *version) : "the latest checkpoint",
                   " from the learner at ", client->endpoint());
  absl::StatusOr<proto::Envelope> reply = client->Request(std::move(request), timeout);
  if (!reply.ok()) {
    if (absl::IsUnavailable(reply.status()) || absl::IsDeadlineExceeded(reply.status())) {
      return absl::DeadlineExceededError(absl::StrCat("no reply for ", what, " within ",
                                                      timeout.count(), " ms (", reply.status().message(),
                                                      "); is the learner running?"));
    }
    return absl::Status(reply.status().code(),
                        absl::StrCat("pulling ", what, ": ", reply.status().message()));
  }
  if (reply->has_error()) {
    const proto::Error& e = reply->error();
    const std::string msg = absl::StrCat("the learner refused ", what, ": ",
                                         proto::Error::Code_Name(e.code()), ": ", e.message());
    if (e.code() == proto::Error::NOT_FOUND) return absl::NotFoundError(msg);
    return absl::FailedPreconditionError(msg);
  }
  if (!reply->has_checkpoint()) {
    return absl::InternalError(absl::StrCat("the learner answered the request for ", what,
                                            " with a message that is not a checkpoint (body case ",
                                            static_cast<int>(reply->body_case()), ")"));
  }
  if (!reply->checkpoint().has_checkpoint()) {
    return absl::InternalError(absl::StrCat("the learner's reply for ", what, " has no checkpoint"));
  }
  return std::move(*reply->mutable_checkpoint());
}

absl::StatusOr<ScriptedDriver> ParseScriptedDriver(const std::string& name) {
  if (name == "idm") return ScriptedDriver::kIdm;
  if (name == "random") return ScriptedDriver::kRandom;
  return absl::InvalidArgumentError(absl::StrCat("no scripted policy '", name, "' (there are: ",
                                                 absl::StrJoin(ScriptedDriverNames(), ", "), ")"));
}

const char* ScriptedDriverName(ScriptedDriver driver) {
  switch (driver) {
    case ScriptedDriver::kIdm: return "idm";
    case ScriptedDriver::kRandom: return "random";
  }
  return "?";
}

std::vector<std::string> ScriptedDriverNames() { return {"idm", "random"}; }

absl::StatusOr<std::shared_ptr<EvalPolicy>> EvalPolicy::CreateScripted(ScriptedDriver driver,
                                                                     const proto::SimConfig& sim_config) {
  absl::StatusOr<sim::SimParams> params = sim::SimParams::FromProto(sim_config);
  if (!params.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("simulator config: ", params.status().message()));
  }
  std::shared_ptr<EvalPolicy> p(new EvalPolicy());
  p->scripted_ = driver;
  p->sim_ = *params;
  p->sim_config_ = sim_config;
  proto::CheckpointInfo& info = p->info_;
  info.set_source(absl::StrCat("policy ", ScriptedDriverName(driver)));
  info.set_scripted_policy(ScriptedDriverName(driver));
  info.set_architecture(driver == ScriptedDriver::kIdm
                            ? "scripted IDM ego (IDM throttle, lane keeping, no lane changes)"
                            : "scripted random ego (uniform actions)");
  info.set_attention_heads(0);
  info.set_parameter_count(0);
  return p;
}

absl::StatusOr<std::shared_ptr<EvalPolicy>> EvalPolicy::Create(
    proto::Checkpoint checkpoint, const std::string& what,
    const std::optional<proto::SimConfig>& sim_override) {
  if (!rl::CheckpointCrcMatches(checkpoint)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": checksum mismatch (the checkpoint's bytes changed after it was written)"));
  }
  if (checkpoint.format_version() != 1) {
    return absl::FailedPreconditionError(absl::StrCat(
        what, " has checkpoint format version ", checkpoint.format_version(), "; this evaluator reads 1"));
  }
  if (!checkpoint.has_spec()) {
    return absl::InvalidArgumentError(absl::StrCat(what, " has no model spec"));
  }
  if (absl::Status st = nn::ValidateModelSpec(checkpoint.spec()); !st.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": model spec does not validate: ", st.message()));
  }
  const int64_t want = checkpoint.spec().parameter_count();
  if (checkpoint.parameters_size() != want) {
    return absl::InvalidArgumentError(absl::StrCat(what, " has ", checkpoint.parameters_size(),
                                                   " parameters; its model spec needs ", want));
  }
  for (int i = 0; i < checkpoint.parameters_size(); ++i) {
    if (!std::isfinite(checkpoint.parameters(i))) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": parameter ", i, " is not finite (", checkpoint.parameters(i), ")"));
    }
  }
  proto::SimConfig sim_config;
  if (sim_override) {
    sim_config = *sim_override;
  } else if (checkpoint.config().has_sim()) {
    sim_config = checkpoint.config().sim();
  } else {
    return absl::FailedPreconditionError(absl::StrCat(
        what, " has no config.sim to evaluate in; pass a simulator config (--sim-config)"));
  }
  absl::StatusOr<sim::SimParams> params = sim::SimParams::FromProto(sim_config);
  if (!params.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, ": simulator config: ", params.status().message()));
  }
  absl::StatusOr<nn::PolicyNet<float>> net = nn::PolicyNet<float>::Create(checkpoint.spec());
  if (!net.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": ", net.status().message()));
  }
  std::shared_ptr<EvalPolicy> p(new EvalPolicy());
  p->net_.emplace(std::move(*net));
  p->params_.assign(checkpoint.parameters().begin(), checkpoint.parameters().end());
  p->sim_ = *params;
  p->sim_config_ = std::move(sim_config);
  proto::CheckpointInfo& info = p->info_;
  const proto::TrainingCounters& c = checkpoint.counters();
  info.set_policy_version(c.policy_version());
  info.set_env_steps(c.env_steps());
  info.set_imitation_env_steps(c.imitation_env_steps());
  info.set_phase(c.phase());
  info.set_architecture(nn::DescribeArchitecture(checkpoint.spec()));
  info.set_attention_heads(p->net_->attention_heads());
  info.set_parameter_count(want);
  return p;
}

absl::StatusOr<std::shared_ptr<const EvalPolicy>> LoadPolicy(
    const CheckpointSource& source, std::chrono::milliseconds timeout,
    const std::optional<proto::SimConfig>& sim_override,
    service::ControlClient::SocketSetup socket_setup) {
  proto::Checkpoint ckpt;
  std::string path = source.path;
  if (source.from_learner) {
    service::ControlClient client(source.endpoint, std::move(socket_setup));
    absl::StatusOr<proto::CheckpointReply> reply = PullCheckpoint(&client, source.version, timeout);
    if (!reply.ok()) return reply.status();
    path = reply->path();
    ckpt = std::move(*reply->mutable_checkpoint());
  } else {
    absl::StatusOr<proto::Checkpoint> read = ReadCheckpointFile(source.path);
    if (!read.ok()) return read.status();
    ckpt = std::move(*read);
  }
  absl::StatusOr<std::shared_ptr<EvalPolicy>> policy =
      EvalPolicy::Create(std::move(ckpt), source.Describe(), sim_override);
  if (!policy.ok()) return policy.status();
  (*policy)->mutable_info()->set_source(source.text);
  (*policy)->mutable_info()->set_path(path);
  return std::shared_ptr<const EvalPolicy>(std::move(*policy));
}

}  // namespace avdrl::evaluator
