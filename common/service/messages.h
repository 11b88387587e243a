// Encoding and decoding of the wire messages (proto/wire.proto) with protocol-version checks.
#ifndef AVDRL_COMMON_SERVICE_MESSAGES_H_
#define AVDRL_COMMON_SERVICE_MESSAGES_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "proto/wire.pb.h"
#include "zmq.hpp"

namespace avdrl::service {

inline constexpr uint32_t kProtocolVersion = proto::PROTOCOL_CURRENT;

// Why an incoming message was refused; the learner counts each (status, metrics.csv, Prometheus).
enum class Reject {
  kParse,          // not a valid protobuf message of the expected type
  kProtocol,       // unknown protocol version
  kShape,          // array sizes disagree with the header or the model
  kNonFinite,      // NaN or infinity in a float array
  kUnknownActor,   // no registered actor with this id
  kFutureVersion,  // a policy version the learner has not published
  kStale,          // older than max_policy_lag allows, or of a finished batch
  kWrongRange,     // env range other than the one assigned to the actor
  kDuplicate,      // a chunk position already filled
  kBadRequest,     // a control request the learner cannot serve
  kSequenceJump,   // a chunk sequence more than kMaxSequenceStep past the actor's last one
};
inline constexpr int kNumRejects = 11;

// How far one chunk's sequence may jump past the last one seen from its actor. An actor numbers its
// chunks 0, 1, 2, ...; a larger jump (a forged or corrupted header) would make every later chunk
// of that actor a duplicate, so it is rejected instead.
inline constexpr uint64_t kMaxSequenceStep = 1024;
const char* RejectName(Reject r);

// Serialises `msg` into a ZeroMQ message (one frame).
zmq::message_t ToMessage(const google::protobuf::Message& msg);

// Parses an Envelope; kParse / kProtocol failures as InvalidArgument / FailedPrecondition with a
// message saying which.
absl::StatusOr<proto::Envelope> ParseEnvelope(const void* data, size_t size);

// An Envelope carrying an Error reply.
proto::Envelope MakeError(uint64_t request_id, proto::Error::Code code, const std::string& message);

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_MESSAGES_H_
