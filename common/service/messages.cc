#include "common/service/messages.h"

#include "absl/strings/str_cat.h"

namespace avdrl::service {

const char* RejectName(Reject r) {
  switch (r) {
    case Reject::kParse: return "parse";
    case Reject::kProtocol: return "protocol";
    case Reject::kShape: return "shape";
    case Reject::kNonFinite: return "non_finite";
    case Reject::kUnknownActor: return "unknown_actor";
    case Reject::kFutureVersion: return "future_version";
    case Reject::kStale: return "stale";
    case Reject::kWrongRange: return "wrong_range";
    case Reject::kDuplicate: return "duplicate";
    case Reject::kBadRequest: return "bad_request";
    case Reject::kSequenceJump: return "sequence_jump";
  }
  return "unknown";
}

zmq::message_t ToMessage(const google::protobuf::Message& msg) {
  zmq::message_t out(msg.ByteSizeLong());
  msg.SerializeToArray(out.data(), static_cast<int>(out.size()));
  return out;
}

absl::StatusOr<proto::Envelope> ParseEnvelope(const void* data, size_t size) {
  proto::Envelope env;
  if (!env.ParseFromArray(data, static_cast<int>(size))) {
    return absl::InvalidArgumentError(absl::StrCat("not a valid Envelope (", size, " bytes)"));
  }
  if (env.protocol() != kProtocolVersion) {
    return absl::FailedPreconditionError(absl::StrCat("protocol version ", env.protocol(),
                                                      ", expected ", kProtocolVersion));
  }
  return env;
}

proto::Envelope MakeError(uint64_t request_id, proto::Error::Code code, const std::string& message) {
  proto::Envelope env;
  env.set_protocol(kProtocolVersion);
  env.set_request_id(request_id);
  env.mutable_error()->set_code(code);
  env.mutable_error()->set_message(message);
  return env;
}

}  // namespace avdrl::service
