// `avdrl-learner status`: asks a running learner for its live state and formats it.
#ifndef AVDRL_LEARNER_STATUS_CLIENT_H_
#define AVDRL_LEARNER_STATUS_CLIENT_H_

#include <chrono>
#include <string>

#include "absl/status/statusor.h"
#include "common/service/endpoint.h"
#include "proto/wire.pb.h"

namespace avdrl::learner {

// GetStatus over the control socket at `endpoint` (tcp://HOST:PORT or HOST:PORT), with a deadline;
// `setup` sets CURVE client keys (service::CurveClientSetup) when the learner wants them.
// DeadlineExceeded/Unavailable when the learner does not answer in time; InvalidArgument for an
// endpoint that is not one (service::ParseConnectEndpoint).
absl::StatusOr<proto::Status> FetchStatus(const std::string& endpoint, std::chrono::milliseconds timeout,
                                          service::SocketSetup setup = nullptr);

// Human-readable: phase, version, steps and target, steps/s, the training return and crash rate
// (last 100 episodes, "-" before the first), actors (with heartbeat ages), the last checkpoint,
// rejected messages.
std::string FormatStatus(const proto::Status& status);

// The same as JSON (protobuf's JSON mapping, every field printed); the training return and crash
// rate are null before the first episode.
std::string StatusToJson(const proto::Status& status);

const char* PhaseName(proto::TrainingPhase phase);

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_STATUS_CLIENT_H_
