#include "learner/actor_registry.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace avdrl::learner {

bool ActorRegistry::RangeFree(int begin, int count) const {
  if (begin < 0 || count < 1 || begin + count > total_envs_) return false;
  for (const auto& [id, a] : alive_) {
    if (begin < a.env_begin + a.num_envs && a.env_begin < begin + count) return false;
  }
  return true;
}

int ActorRegistry::assigned_envs() const {
  int n = 0;
  for (const auto& [id, a] : alive_) n += a.num_envs;
  return n;
}

absl::StatusOr<const ActorInfo*> ActorRegistry::Register(const proto::Hello& hello,
                                                         Clock::time_point now) {
  // The same process registering again (its earlier welcome was lost): supersede that entry.
  if (auto it = alive_.find(hello.previous_actor_id());
      hello.previous_actor_id() != 0 && it != alive_.end() && it->second.pid == hello.pid() &&
      it->second.hostname == hello.hostname()) {
    alive_.erase(it);
  }
  const int free_envs = total_envs_ - assigned_envs();
  int want = hello.num_envs();
  if (want < 0) return absl::InvalidArgumentError("num_envs must be >= 0");
  if (want == 0) want = free_envs;
  if (want == 0 || want > free_envs) {
    return absl::ResourceExhaustedError(absl::StrCat(
        "no room for ", want == 0 ? std::string("any") : std::to_string(want),
        " env copies: the run has ", total_envs_, " (train.num_envs) and ", free_envs, " are free"));
  }
  int begin = -1;
  if (hello.has_previous_env_begin() && RangeFree(hello.previous_env_begin(), want)) {
    begin = hello.previous_env_begin();
  }
  for (int b = 0; begin < 0 && b + want <= total_envs_; ++b) {
    if (RangeFree(b, want)) begin = b;
  }
  if (begin < 0) {
    return absl::ResourceExhaustedError(absl::StrCat("no contiguous block of ", want,
                                                     " free env copies (", free_envs,
                                                     " are free but fragmented)"));
  }
  uint32_t id = 0;
  if (hello.previous_actor_id() != 0 && !alive_.count(hello.previous_actor_id())) {
    id = hello.previous_actor_id();
    next_id_ = std::max(next_id_, id + 1);
  } else {
    while (alive_.count(next_id_) || sequences_.count(next_id_)) ++next_id_;
    id = next_id_++;
  }
  ActorInfo a;
  a.id = id;
  do {
    a.registration = tokens_();
  } while (a.registration == 0);
  a.hostname = hello.hostname();
  a.pid = hello.pid();
  a.env_begin = begin;
  a.num_envs = want;
  a.registered = now;
  a.last_seen = now;
  a.version = hello.current_version();
  a.last_sequence = LastSequence(id);
  auto [it, inserted] = alive_.insert_or_assign(id, a);
  (void)inserted;
  return &it->second;
}

bool ActorRegistry::Touch(uint32_t id, Clock::time_point now) {
  auto it = alive_.find(id);
  if (it == alive_.end()) return false;
  it->second.last_seen = now;
  return true;
}

std::vector<uint32_t> ActorRegistry::ExpireDead(Clock::time_point now) {
  std::vector<uint32_t> dead;
  for (auto it = alive_.begin(); it != alive_.end();) {
    if (now - it->second.last_seen > timeout_) {
      dead.push_back(it->first);
      it = alive_.erase(it);
    } else {
      ++it;
    }
  }
  return dead;
}

const ActorInfo* ActorRegistry::Find(uint32_t id) const {
  auto it = alive_.find(id);
  return it == alive_.end() ? nullptr : &it->second;
}

ActorInfo* ActorRegistry::FindMutable(uint32_t id) {
  auto it = alive_.find(id);
  return it == alive_.end() ? nullptr : &it->second;
}

int64_t ActorRegistry::LastSequence(uint32_t id) const {
  auto it = sequences_.find(id);
  return it == sequences_.end() ? -1 : it->second;
}

void ActorRegistry::SetLastSequence(uint32_t id, int64_t seq) {
  sequences_[id] = seq;
  if (ActorInfo* a = FindMutable(id)) a->last_sequence = seq;
}

}  // namespace avdrl::learner
