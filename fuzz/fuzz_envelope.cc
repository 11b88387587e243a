// A control message as the learner's ROUTER receives it: the envelope is parsed (protocol
// version checked) and a Hello registers with an actor registry, a Heartbeat finds its actor.
#include <chrono>
#include <cstddef>
#include <cstdint>

#include "fuzz/fuzz_quiet.h"
#include "common/service/messages.h"
#include "learner/actor_registry.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  absl::StatusOr<avdrl::proto::Envelope> env = avdrl::service::ParseEnvelope(data, size);
  if (!env.ok()) return 0;
  static avdrl::learner::ActorRegistry registry(16, std::chrono::milliseconds(1000));
  const auto now = avdrl::learner::Clock::now();
  if (env->has_hello()) {
    (void)registry.Register(env->hello(), now);
    registry.ExpireDead(now + std::chrono::seconds(2));  // keep the slots free for the next input
  } else if (env->has_heartbeat()) {
    (void)registry.FindMutable(env->heartbeat().actor_id());
  }
  (void)avdrl::service::MakeError(env->request_id(), avdrl::proto::Error::BAD_REQUEST, "fuzz");
  return 0;
}
