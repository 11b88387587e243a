#include "learner/status_client.h"

#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/service/control_client.h"
#include "google/protobuf/util/json_util.h"

namespace avdrl::learner {

const char* PhaseName(proto::TrainingPhase phase) {
  switch (phase) {
    case proto::PHASE_IMITATION: return "imitation";
    case proto::PHASE_PPO: return "ppo";
    default: return "starting";
  }
}

absl::StatusOr<proto::Status> FetchStatus(const std::string& endpoint, std::chrono::milliseconds timeout,
                                          service::SocketSetup setup) {
  service::ControlClient client(endpoint, std::move(setup));
  proto::Envelope req;
  req.mutable_get_status();
  absl::StatusOr<proto::Envelope> rep = client.Request(std::move(req), timeout);
  if (!rep.ok()) return rep.status();
  if (rep->has_error()) {
    return absl::InternalError(absl::StrCat("learner error: ", rep->error().message()));
  }
  if (!rep->has_status()) return absl::InternalError("the learner's reply carries no status");
  return rep->status();
}

std::string FormatStatus(const proto::Status& s) {
  std::string out = absl::StrFormat(
      "phase: %s%s\nversion: %d\nsteps: %d / %d (%.1f%%)\nsteps/s: %.0f\nuptime: %.0f s\n"
      "run dir: %s\n",
      PhaseName(s.phase()), s.done() ? " (done)" : "", s.version(), s.env_steps(),
      s.target_env_steps(),
      s.target_env_steps() > 0 ? 100.0 * s.env_steps() / s.target_env_steps() : 0.0,
      s.steps_per_s(), s.uptime_s(), s.run_dir());
  // The training episodes (as metrics.csv's ep_return_mean100 / crash_rate100 of the last update).
  absl::StrAppendFormat(&out, "training return (last 100 episodes): %s, crash rate %s, episodes %d\n",
                        s.has_ep_return_mean100() ? absl::StrFormat("%.2f", s.ep_return_mean100()) : "-",
                        s.has_crash_rate100() ? absl::StrFormat("%.2f", s.crash_rate100()) : "-",
                        s.episodes());
  absl::StrAppendFormat(&out, "last checkpoint: %s (version %d)\n",
                        s.last_checkpoint().empty() ? "none" : s.last_checkpoint(),
                        s.last_checkpoint_version());
  absl::StrAppendFormat(&out, "checkpoints kept: %s\n",
                        s.checkpoint_versions().empty() ? "none"
                                                        : absl::StrJoin(s.checkpoint_versions(), ", "));
  absl::StrAppendFormat(&out, "actors alive: %d\n", s.actors_alive());
  for (const proto::ActorStatus& a : s.actors()) {
    absl::StrAppendFormat(&out,
                          "  actor %-3d %-20s envs [%d, %d)  version %d  %.0f steps/s  "
                          "last heartbeat %.1f s ago\n",
                          a.actor_id(), a.hostname(), a.env_begin(), a.env_begin() + a.num_envs(),
                          a.version(), a.steps_per_s(), a.last_heartbeat_age_s());
  }
  int64_t rejected = 0;
  for (const auto& [reason, n] : s.rejected()) rejected += n;
  absl::StrAppendFormat(&out, "rejected messages: %d", rejected);
  for (const auto& [reason, n] : s.rejected()) {
    if (n > 0) absl::StrAppendFormat(&out, "  %s=%d", reason, n);
  }
  out += "\n";
  return out;
}

std::string StatusToJson(const proto::Status& s) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.always_print_primitive_fields = true;
  options.preserve_proto_field_names = true;
  (void)google::protobuf::util::MessageToJsonString(s, &json, options);
  // always_print_primitive_fields prints an unset training return as 0; it is null instead (before
  // the first episode), which protobuf's JSON parser reads back as unset.
  for (const auto& [name, set] : {std::pair<const char*, bool>{"ep_return_mean100", s.has_ep_return_mean100()},
                                  {"crash_rate100", s.has_crash_rate100()}}) {
    if (set) continue;
    const std::string zero = absl::StrCat("\"", name, "\": 0");
    const size_t at = json.find(zero);
    if (at != std::string::npos && at + zero.size() < json.size() &&
        (json[at + zero.size()] == ',' || json[at + zero.size()] == '\n')) {
      json.replace(at, zero.size(), absl::StrCat("\"", name, "\": null"));
    }
  }
  return json;
}

}  // namespace avdrl::learner
