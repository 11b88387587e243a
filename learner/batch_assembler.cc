#include "learner/batch_assembler.h"

#include <algorithm>
#include <iterator>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/service/chunk_codec.h"

namespace avdrl::learner {
namespace {

int64_t StepsOf(const proto::TrajectoryChunk& c) {
  return static_cast<int64_t>(c.num_steps()) * c.num_envs();
}

}  // namespace

std::optional<std::string> ChunkStaleness(const proto::TrajectoryChunk& c, const CollectionState& now) {
  if (c.phase() != now.phase) return std::string("from another training phase");
  if (now.sync) {
    if (c.policy_version() != now.version || c.batch_id() != now.batch_id || !now.actor_in_batch) {
      return absl::StrCat("version ", c.policy_version(), " batch ", c.batch_id(),
                          " is not the batch being collected");
    }
    return std::nullopt;
  }
  if (now.version - c.policy_version() > now.max_policy_lag) {
    return absl::StrCat("lag ", now.version - c.policy_version(), " > max ", now.max_policy_lag);
  }
  return std::nullopt;
}

void SyncAssembler::Begin(int64_t batch_id, const std::map<uint32_t, ActorInfo>& actors) {
  shares_.clear();
  for (const auto& [id, a] : actors) {
    Share s;
    s.env_begin = a.env_begin;
    s.num_envs = a.num_envs;
    s.chunks.resize(chunks_per_batch_);
    shares_.emplace(id, std::move(s));
  }
  batch_id_ = batch_id;
  active_ = !shares_.empty();
}

std::vector<uint32_t> SyncAssembler::actors() const {
  std::vector<uint32_t> ids;
  for (const auto& [id, s] : shares_) ids.push_back(id);
  return ids;
}

std::optional<service::Reject> SyncAssembler::Add(proto::TrajectoryChunk c, const CollectionState& now) {
  CollectionState mine = now;
  mine.sync = true;
  mine.batch_id = batch_id_;
  mine.actor_in_batch = active_ && HasActor(c.actor_id());
  if (!active_ || ChunkStaleness(c, mine).has_value()) return service::Reject::kStale;
  Share& share = shares_.at(c.actor_id());
  if (c.chunk_index() < 0 || c.chunk_index() >= chunks_per_batch_ || c.num_steps() != chunk_steps_ ||
      c.num_envs() != share.num_envs) {
    return service::Reject::kShape;
  }
  if (share.chunks[c.chunk_index()].has_value()) return service::Reject::kDuplicate;
  share.chunks[c.chunk_index()] = std::move(c);
  return std::nullopt;
}

bool SyncAssembler::ActorDied(uint32_t actor_id) {
  const bool had = shares_.erase(actor_id) > 0;
  if (shares_.empty()) active_ = false;  // begun again with whoever is alive
  return had;
}

bool SyncAssembler::Complete() const {
  if (!active_ || shares_.empty()) return false;
  for (const auto& [id, s] : shares_) {
    for (const auto& c : s.chunks) {
      if (!c.has_value()) return false;
    }
  }
  return true;
}

void SyncAssembler::Assemble(bool imitation, int64_t version, AssembledBatch* out) {
  out->lags.clear();
  out->episodes.clear();
  // Columns in env-index order, then steps: the layout avdrl-train's collector produces.
  std::vector<const Share*> order;
  for (const auto& [id, s] : shares_) order.push_back(&s);
  std::sort(order.begin(), order.end(),
            [](const Share* a, const Share* b) { return a->env_begin < b->env_begin; });
  int envs = 0;
  for (const Share* s : order) envs += s->num_envs;
  out->batch.Resize(chunk_steps_ * chunks_per_batch_, envs, imitation);
  int col = 0;
  for (const Share* s : order) {
    for (int k = 0; k < chunks_per_batch_; ++k) {
      const proto::TrajectoryChunk& c = *s->chunks[k];
      service::PlaceChunk(c, k * chunk_steps_, col, imitation, &out->batch);
      out->lags.push_back(version - c.policy_version());
      for (const auto& ep : c.episodes()) out->episodes.push_back(ep);
    }
    const proto::TrajectoryChunk& last = *s->chunks.back();
    for (int e = 0; e < s->num_envs; ++e) out->batch.last_values[col + e] = last.last_values(e);
    col += s->num_envs;
  }
  shares_.clear();
  active_ = false;
}

int64_t SyncAssembler::PendingSteps() const {
  int64_t n = 0;
  for (const auto& [id, s] : shares_) {
    for (const auto& c : s.chunks) {
      if (c.has_value()) n += StepsOf(*c);
    }
  }
  return n;
}

std::optional<service::Reject> LaggedAssembler::Add(proto::TrajectoryChunk c, const CollectionState& now) {
  CollectionState mine = now;
  mine.sync = false;
  if (ChunkStaleness(c, mine).has_value()) return service::Reject::kStale;
  if (c.num_steps() != chunk_steps_) return service::Reject::kShape;
  pool_steps_ += StepsOf(c);
  pool_.push_back(std::move(c));
  return std::nullopt;
}

void LaggedAssembler::Assemble(bool imitation, int64_t version, AssembledBatch* out) {
  out->lags.clear();
  out->episodes.clear();
  // The oldest chunks (arrival order) that make up one batch, ordered by (actor, sequence); the
  // rest waits for the next update.
  size_t take = 0;
  int64_t steps_taken = 0;
  while (take < pool_.size() && steps_taken < target_steps_) {
    steps_taken += StepsOf(pool_[take]);
    ++take;
  }
  std::vector<proto::TrajectoryChunk> used(std::make_move_iterator(pool_.begin()),
                                           std::make_move_iterator(pool_.begin() + take));
  pool_.erase(pool_.begin(), pool_.begin() + take);
  pool_steps_ -= steps_taken;
  std::sort(used.begin(), used.end(), [](const auto& a, const auto& b) {
    return a.actor_id() != b.actor_id() ? a.actor_id() < b.actor_id() : a.sequence() < b.sequence();
  });
  // Each chunk's env copies are columns of their own (GAE runs within a column).
  int envs = 0;
  for (const auto& c : used) envs += c.num_envs();
  out->batch.Resize(chunk_steps_, envs, imitation);
  int col = 0;
  for (const auto& c : used) {
    service::PlaceChunk(c, 0, col, imitation, &out->batch);
    for (int e = 0; e < c.num_envs(); ++e) out->batch.last_values[col + e] = c.last_values(e);
    col += c.num_envs();
    out->lags.push_back(version - c.policy_version());
    for (const auto& ep : c.episodes()) out->episodes.push_back(ep);
  }
}

}  // namespace avdrl::learner
