// ActorRegistry: the learner's view of its actors. Hands out env-index ranges from the run's
// num_envs slots, tracks heartbeats, and expires actors that miss `liveness` intervals.
//
// An actor that comes back after being expired (or after a learner restart) re-registers with its
// previous id and range and gets them back when they are free, so its env copies keep their seeds.
// Not thread-safe: the learner guards it with its state mutex.
#ifndef AVDRL_LEARNER_ACTOR_REGISTRY_H_
#define AVDRL_LEARNER_ACTOR_REGISTRY_H_

#include <chrono>
#include <cstdint>
#include <random>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "proto/wire.pb.h"

namespace avdrl::learner {

using Clock = std::chrono::steady_clock;

struct ActorInfo {
  uint32_t id = 0;
  uint64_t registration = 0;  // this registration's token (Welcome.registration), nonzero
  std::string hostname;
  int64_t pid = 0;
  int env_begin = 0;
  int num_envs = 0;
  Clock::time_point registered;
  Clock::time_point last_seen;
  int64_t version = 0;       // the policy version it last reported
  int64_t env_steps = 0;     // as reported by its heartbeats
  double steps_per_s = 0;
  int64_t last_sequence = -1;  // the last chunk sequence accepted from it
};

class ActorRegistry {
 public:
  ActorRegistry(int total_envs, std::chrono::milliseconds timeout)
      : total_envs_(total_envs), timeout_(timeout) {}

  // Registers an actor asking for `hello.num_envs()` env copies (0: every free slot). Prefers
  // hello.previous_actor_id / previous_env_begin when they are free. ResourceExhausted when no
  // contiguous block of that size is free (the message says how many are).
  absl::StatusOr<const ActorInfo*> Register(const proto::Hello& hello, Clock::time_point now);

  // Records a sign of life. False for an unknown (or expired) actor.
  bool Touch(uint32_t id, Clock::time_point now);

  // Removes actors not seen for longer than the timeout and returns their ids.
  std::vector<uint32_t> ExpireDead(Clock::time_point now);

  const ActorInfo* Find(uint32_t id) const;
  ActorInfo* FindMutable(uint32_t id);
  const std::map<uint32_t, ActorInfo>& alive() const { return alive_; }
  int alive_count() const { return static_cast<int>(alive_.size()); }
  int assigned_envs() const;
  int total_envs() const { return total_envs_; }
  // The last sequence accepted from an id, alive or not (chunks are never counted twice).
  int64_t LastSequence(uint32_t id) const;
  void SetLastSequence(uint32_t id, int64_t seq);

 private:
  bool RangeFree(int begin, int count) const;

  int total_envs_;
  std::chrono::milliseconds timeout_;
  uint32_t next_id_ = 1;
  std::mt19937_64 tokens_{std::random_device{}()};  // registration tokens: unpredictable, distinct
  std::map<uint32_t, ActorInfo> alive_;
  std::map<uint32_t, int64_t> sequences_;
};

}  // namespace avdrl::learner

#endif  // AVDRL_LEARNER_ACTOR_REGISTRY_H_
