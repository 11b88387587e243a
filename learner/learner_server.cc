#include "learner/learner_server.h"

#include <unistd.h>

#include <optional>

#include "absl/strings/str_cat.h"
#include "common/service/chunk.h"
#include "common/service/endpoint.h"
#include "learner/batch_assembler.h"
#include "spdlog/spdlog.h"

namespace avdrl::learner {
namespace {

using service::Reject;

// How long one poll waits: bounds the delay of a publication and of shutdown.
constexpr std::chrono::milliseconds kPollTimeout{5};
// Messages handled per socket per loop iteration, so one busy socket cannot starve the other.
constexpr int kBurst = 32;

}  // namespace

ServerOptions ServerOptions::FromConfig(const proto::LearnerConfig& c) {
  ServerOptions o;
  o.chunk_queue = c.chunk_queue();
  o.chunk_steps = c.chunk_steps();
  return o;
}

void FillStatus(const LearnerState& state, Clock::time_point now, proto::Status* st) {
  *st = state.status;
  st->set_actors_alive(state.registry.alive_count());
  st->set_total_envs(state.registry.total_envs());
  st->set_free_envs(state.registry.total_envs() - state.registry.assigned_envs());
  for (const auto& [id, a] : state.registry.alive()) {
    proto::ActorStatus* as = st->add_actors();
    as->set_actor_id(id);
    as->set_hostname(a.hostname);
    as->set_env_begin(a.env_begin);
    as->set_num_envs(a.num_envs);
    as->set_alive(true);
    as->set_last_heartbeat_age_s(std::chrono::duration<double>(now - a.last_seen).count());
    as->set_version(a.version);
    as->set_steps_per_s(a.steps_per_s);
    as->set_env_steps(a.env_steps);
  }
  for (int r = 0; r < service::kNumRejects; ++r) {
    (*st->mutable_rejected())[service::RejectName(static_cast<Reject>(r))] = state.rejected[r];
  }
}

LearnerServer::LearnerServer(std::unique_ptr<service::LearnerTransport> transport,
                             LearnerState* state, ServerOptions options)
    : transport_(std::move(transport)), state_(state), options_(std::move(options)) {}

LearnerServer::~LearnerServer() { Stop(); }

absl::Status LearnerServer::Start() {
  if (absl::Status s = transport_->Bind(); !s.ok()) return s;
  trajectory_port_ = transport_->trajectory_port();
  weights_port_ = transport_->weights_port();
  control_port_ = transport_->control_port();
  thread_ = std::thread([this] { Run(); });
  return absl::OkStatus();
}

void LearnerServer::Stop() {
  stop_ = true;
  if (thread_.joinable()) thread_.join();
  transport_->Close();
}

void LearnerServer::Reply(const std::string& peer, const proto::Envelope& reply) {
  transport_->Reply(peer, reply.SerializeAsString());
}

void LearnerServer::PublishIfNew() {
  std::string bytes;
  {
    std::lock_guard<std::mutex> lock(state_->mu);
    if (state_->publish_seq == published_seq_) return;
    published_seq_ = state_->publish_seq;
    state_->weights.SerializeToString(&bytes);
  }
  transport_->Publish(bytes);
}

void LearnerServer::LogRejection(const std::string& line, const std::string& kind) {
  int64_t suppressed = 0;
  if (!log_limiter_.Allow(kind, Clock::now(), &suppressed)) return;
  if (suppressed > 0) {
    spdlog::warn("{} (and {} more of this kind not logged; the status and metrics count them all)",
                 line, suppressed);
  } else {
    spdlog::warn("{}", line);
  }
}

void LearnerServer::HandleControl(const service::ControlRequest& request) {
  const std::string& body = request.body;
  const std::string& routing_id = request.peer;
  absl::StatusOr<proto::Envelope> req = service::ParseEnvelope(body.data(), body.size());
  const auto now = Clock::now();
  if (!req.ok()) {
    std::lock_guard<std::mutex> lock(state_->mu);
    const bool protocol = req.status().code() == absl::StatusCode::kFailedPrecondition;
    const Reject r = protocol ? Reject::kProtocol : Reject::kParse;
    state_->CountReject(r);
    LogRejection(absl::StrCat("control: rejected a message (", body.size(), " bytes): ",
                              req.status().message()),
                 absl::StrCat("control:", service::RejectName(r)));
    if (protocol) {
      Reply(routing_id, service::MakeError(0, proto::Error::PROTOCOL_MISMATCH,
                                           std::string(req.status().message())));
    }
    return;
  }
  proto::Envelope reply;
  reply.set_protocol(service::kProtocolVersion);
  reply.set_request_id(req->request_id());
  std::unique_lock<std::mutex> lock(state_->mu);
  switch (req->body_case()) {
    case proto::Envelope::kHello: {
      absl::StatusOr<const ActorInfo*> a = state_->registry.Register(req->hello(), now);
      if (!a.ok()) {
        reply = service::MakeError(req->request_id(), proto::Error::NO_FREE_ENVS,
                                   std::string(a.status().message()));
        spdlog::warn("control: refused actor from {} (pid {}): {}", req->hello().hostname(),
                     req->hello().pid(), std::string(a.status().message()));
        break;
      }
      proto::Welcome* w = reply.mutable_welcome();
      w->set_actor_id((*a)->id);
      *w->mutable_config() = state_->config;
      w->set_env_begin((*a)->env_begin);
      w->set_num_envs((*a)->num_envs);
      w->set_current_version(state_->weights.version());
      w->set_trajectory_port(trajectory_port_);
      w->set_weights_port(weights_port_);
      w->set_next_sequence(static_cast<uint64_t>((*a)->last_sequence + 1));
      w->set_registration((*a)->registration);
      if (state_->expert) *w->mutable_expert() = *state_->expert;
      state_->events.push_back({LearnerEvent::kActorJoined, (*a)->id, {}});
      state_->events_cv.notify_all();
      spdlog::info("actor {} joined from {} (pid {}): envs [{}, {})", (*a)->id, (*a)->hostname,
                   (*a)->pid, (*a)->env_begin, (*a)->env_begin + (*a)->num_envs);
      break;
    }
    case proto::Envelope::kHeartbeat: {
      const proto::Heartbeat& hb = req->heartbeat();
      ActorInfo* a = state_->registry.FindMutable(hb.actor_id());
      if (a == nullptr || hb.registration() != a->registration) {
        // Unknown, or the id now belongs to another registration (this actor was counted dead, or
        // the learner restarted): the actor registers again, as it does for an unknown id.
        state_->CountReject(Reject::kUnknownActor);
        reply = service::MakeError(
            req->request_id(), proto::Error::UNKNOWN_ACTOR,
            a == nullptr ? absl::StrCat("actor ", hb.actor_id(), " is not registered")
                         : absl::StrCat("actor ", hb.actor_id(), "'s registration is no longer valid (the id "
                                        "belongs to a newer registration)"));
        break;
      }
      a->last_seen = now;
      a->version = hb.current_version();
      a->env_steps = hb.env_steps();
      a->steps_per_s = hb.steps_per_s();
      proto::Heartbeat* out = reply.mutable_heartbeat();
      out->set_actor_id(hb.actor_id());
      out->set_current_version(state_->weights.version());
      out->set_batch_id(state_->weights.batch_id());
      break;
    }
    case proto::Envelope::kGetWeights:
      *reply.mutable_weights() = state_->weights;
      break;
    case proto::Envelope::kGetStatus:
      FillStatus(*state_, now, reply.mutable_status());
      break;
    case proto::Envelope::kGetCheckpoint: {
      const int64_t version = req->get_checkpoint().has_version() ? req->get_checkpoint().version() : -1;
      lock.unlock();  // reading a checkpoint file does not need the state
      absl::StatusOr<proto::CheckpointReply> ck =
          options_.load_checkpoint ? options_.load_checkpoint(version)
                                   : absl::NotFoundError("this learner serves no checkpoints");
      if (ck.ok()) {
        *reply.mutable_checkpoint() = std::move(*ck);
      } else {
        reply = service::MakeError(req->request_id(), proto::Error::NOT_FOUND,
                                   std::string(ck.status().message()));
      }
      lock.lock();
      break;
    }
    default:
      state_->CountReject(Reject::kBadRequest);
      reply = service::MakeError(req->request_id(), proto::Error::BAD_REQUEST,
                                 "unexpected control message");
      break;
  }
  lock.unlock();
  Reply(routing_id, reply);
}

void LearnerServer::HandleChunk(const std::string& body) {
  LearnerEvent ev;
  ev.kind = LearnerEvent::kChunk;
  proto::TrajectoryChunk& c = ev.chunk;
  auto reject = [&](Reject r, const std::string& why) {
    {
      std::lock_guard<std::mutex> lock(state_->mu);
      state_->CountReject(r);
    }
    LogRejection(absl::StrCat("trajectory: rejected a chunk from actor ", c.actor_id(), " (seq ",
                              c.sequence(), "): ", service::RejectName(r), ": ", why),
                 absl::StrCat("trajectory:", service::RejectName(r)));
  };
  if (!c.ParseFromArray(body.data(), static_cast<int>(body.size()))) {
    reject(Reject::kParse, absl::StrCat("not a TrajectoryChunk (", body.size(), " bytes)"));
    return;
  }
  service::ChunkShape shape;
  shape.obs_size = options_.obs_size;
  shape.action_dim = options_.action_dim;
  if (auto err = service::ValidateChunk(c, shape)) {
    reject(err->reason, err->message);
    return;
  }
  std::lock_guard<std::mutex> lock(state_->mu);
  ActorInfo* a = state_->registry.FindMutable(c.actor_id());
  auto count = [&](Reject r, const std::string& why) {
    state_->CountReject(r);
    LogRejection(absl::StrCat("trajectory: rejected a chunk from actor ", c.actor_id(), " (seq ",
                              c.sequence(), "): ", service::RejectName(r), ": ", why),
                 absl::StrCat("trajectory:", service::RejectName(r)));
  };
  if (a == nullptr) return count(Reject::kUnknownActor, "not registered (or expired)");
  if (c.registration() != a->registration) {
    return count(Reject::kUnknownActor, "from an earlier registration of this id (the actor was counted dead, or the "
                                        "learner restarted)");
  }
  a->last_seen = Clock::now();  // any data is a sign of life
  if (c.env_begin() != a->env_begin || c.num_envs() != a->num_envs) {
    return count(Reject::kWrongRange, absl::StrCat("envs [", c.env_begin(), ", ",
                                                   c.env_begin() + c.num_envs(), ") but assigned [",
                                                   a->env_begin, ", ", a->env_begin + a->num_envs, ")"));
  }
  // Sequences move forward by a bounded step. Once a chunk is identified (its actor and range
  // check out) its sequence is spent, accepted or not, so an actor whose chunks are rejected for a
  // while (stale, say) never drifts out of the window.
  const uint64_t next = static_cast<uint64_t>(state_->registry.LastSequence(c.actor_id()) + 1);
  if (c.sequence() < next) {
    return count(Reject::kDuplicate, absl::StrCat("sequence ", c.sequence(), " already seen"));
  }
  if (c.sequence() - next >= service::kMaxSequenceStep) {
    return count(Reject::kSequenceJump,
                 absl::StrCat("sequence ", c.sequence(), " jumps more than ",
                              service::kMaxSequenceStep, " past the next expected, ", next));
  }
  state_->registry.SetLastSequence(c.actor_id(), static_cast<int64_t>(c.sequence()));
  const int64_t current = state_->weights.version();
  if (c.policy_version() > current) {
    return count(Reject::kFutureVersion,
                 absl::StrCat("version ", c.policy_version(), " > current ", current));
  }
  if (c.num_steps() != options_.chunk_steps) {
    return count(Reject::kShape, absl::StrCat(c.num_steps(), " steps, the run uses ",
                                              options_.chunk_steps));
  }
  // The imitation update reads the expert's labels of every step: a chunk without them (which
  // ValidateChunk lets through, labels being optional in the PPO phase) would be read out of
  // bounds.
  if (c.phase() == proto::PHASE_IMITATION && c.phase() == state_->weights.phase() &&
      c.expert_means_size() == 0) {
    return count(Reject::kShape, "an imitation-phase chunk without the expert's labels");
  }
  CollectionState now;
  now.version = current;
  now.phase = state_->weights.phase();
  now.sync = state_->sync;
  now.batch_id = state_->weights.batch_id();
  now.actor_in_batch = state_->active.count(c.actor_id()) > 0;
  now.max_policy_lag = state_->max_policy_lag;
  if (std::optional<std::string> why = ChunkStaleness(c, now); why.has_value()) {
    return count(Reject::kStale, *why);
  }
  state_->events.push_back(std::move(ev));
  state_->events_cv.notify_all();
}

void LearnerServer::Run() {
  auto last_expiry = Clock::now();
  while (!stop_) {
    bool room;
    {
      std::lock_guard<std::mutex> lock(state_->mu);
      room = state_->QueuedChunks() < options_.chunk_queue;
    }
    transport_->Wait(kPollTimeout, room);
    for (int k = 0; k < kBurst; ++k) {
      std::optional<service::ControlRequest> request = transport_->NextRequest();
      if (!request.has_value()) break;
      HandleControl(*request);
    }
    for (int k = 0; room && k < kBurst; ++k) {
      std::optional<std::string> body = transport_->NextChunk();
      if (!body.has_value()) break;
      HandleChunk(*body);
      std::lock_guard<std::mutex> lock(state_->mu);
      if (state_->QueuedChunks() >= options_.chunk_queue) break;
    }
    PublishIfNew();
    const auto now = Clock::now();
    if (now - last_expiry >= options_.expiry_check) {
      last_expiry = now;
      std::lock_guard<std::mutex> lock(state_->mu);
      for (uint32_t id : state_->registry.ExpireDead(now)) {
        spdlog::warn("actor {} missed its heartbeats: counted dead", id);
        state_->events.push_back({LearnerEvent::kActorDead, id, {}});
        state_->events_cv.notify_all();
      }
    }
  }
}

}  // namespace avdrl::learner
