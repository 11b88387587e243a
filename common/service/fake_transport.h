// An in-memory transport for tests (transport.h's interfaces): one learner side and any number of
// actor sides in one process, with faults injected on the trajectory channel, so that the actor's
// and the learner's logic can be driven without sockets and with lost, duplicated, reordered and
// corrupted chunks. Thread-safe: each side may run on its own thread.
//
//   FakeNetwork net(chunk_capacity);
//   net.SetChunkFaults({.drop = 0.02, .duplicate = 0.05, .seed = 3});
//   RunLearner(config, options, net.NewLearnerTransport(), log);   // on one thread
//   actor::Actor a(net.NewActorTransport(), actor_options);       // on others
//
// Semantics follow the ZeroMQ transport's: requests wait for their own reply (by request id) until
// their deadline; a chunk waits for room in the channel (its capacity is the back-pressure); a
// broadcast replaces the one a subscriber has not read yet (conflation); replies and broadcasts
// never block the learner.
#ifndef AVDRL_COMMON_SERVICE_FAKE_TRANSPORT_H_
#define AVDRL_COMMON_SERVICE_FAKE_TRANSPORT_H_

#include <cstdint>
#include <memory>

#include "common/service/transport.h"

namespace avdrl::service {

// Per chunk sent, drawn in this order from one seeded generator: lost (drop), delivered twice
// (duplicate), one byte inverted (corrupt), or held back and delivered after the next chunk
// (reorder). Probabilities in [0, 1].
struct ChunkFaults {
  double drop = 0;
  double duplicate = 0;
  double corrupt = 0;
  double reorder = 0;
  uint64_t seed = 1;
};

struct FakeNetworkCounts {
  int64_t chunks_sent = 0;  // SendChunk calls that returned true
  int64_t dropped = 0, duplicated = 0, corrupted = 0, reordered = 0;
  int64_t requests = 0, broadcasts = 0;
};

class FakeNetwork {
 public:
  // chunk_capacity: chunks the trajectory channel holds before senders wait.
  explicit FakeNetwork(int chunk_capacity = 8);
  ~FakeNetwork();
  FakeNetwork(const FakeNetwork&) = delete;
  FakeNetwork& operator=(const FakeNetwork&) = delete;

  void SetChunkFaults(const ChunkFaults& faults);
  FakeNetworkCounts counts() const;

  // The learner's side (one at a time: a second Bind while one is bound fails, as a second bind
  // of the same port would) and an actor's. Both may outlive the network object.
  std::unique_ptr<LearnerTransport> NewLearnerTransport();
  std::unique_ptr<ActorTransport> NewActorTransport();

  struct State;

 private:
  std::shared_ptr<State> state_;
};

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_FAKE_TRANSPORT_H_
