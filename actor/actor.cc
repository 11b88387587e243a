#include "actor/actor.h"

#include <unistd.h>

#include <algorithm>
#include <thread>

#include "absl/strings/str_cat.h"
#include "common/nn/model_spec.h"
#include "common/rl/config.h"
#include "common/rl/seeds.h"
#include "common/service/chunk_codec.h"
#include "common/service/endpoint.h"
#include "common/service/messages.h"
#include "spdlog/spdlog.h"

namespace avdrl::actor {
namespace {

using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

// First retry delay while the learner is away; doubles up to ActorConfig.reconnect_max_s.
constexpr std::chrono::milliseconds kFirstBackoff{100};
// How long the idle loop waits for a broadcast before checking heartbeats again.
constexpr std::chrono::milliseconds kIdlePoll{50};
// How long one attempt to send a chunk waits before the actor heartbeats and tries again.
constexpr std::chrono::milliseconds kSendPoll{100};

std::chrono::milliseconds Ms(double seconds) {
  return std::chrono::milliseconds(static_cast<int64_t>(seconds * 1000));
}

std::string Hostname() {
  char buf[256] = {0};
  if (gethostname(buf, sizeof(buf) - 1) != 0) return "unknown";
  return buf;
}

bool Newer(const proto::PolicyWeights& a, const proto::PolicyWeights& b) {
  return a.version() > b.version() || (a.version() == b.version() && a.batch_id() > b.batch_id()) ||
         (a.done() && !b.done());
}

}  // namespace

Actor::Actor(std::unique_ptr<service::ActorTransport> transport, ActorOptions options)
    : transport_(std::move(transport)), options_(std::move(options)) {
  if (options_.hostname.empty()) options_.hostname = Hostname();
  options_.threads = std::max(1, options_.threads);
}

Actor::~Actor() = default;

std::chrono::milliseconds Actor::RequestTimeout() const {
  return Ms(config_.actor().request_timeout_s());
}

absl::Status Actor::Configure(const proto::Welcome& welcome, int requested_envs) {
  const proto::RunConfig& config = welcome.config();
  // Nothing the learner sends is trusted blindly: its config must be one the trainer accepts, and
  // the env range must lie in the run's slots and be no more than this actor asked for (a Welcome
  // with 20,000,000 envs once grew an actor by 330 MB/s).
  if (absl::Status s = rl::ValidateRunConfig(config); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("the learner's Welcome: ", s.message()));
  }
  const int64_t begin = welcome.env_begin(), count = welcome.num_envs();
  if (count < 1 || (requested_envs > 0 && count > requested_envs) || begin < 0 ||
      begin + count > config.train().num_envs()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the learner's Welcome assigns envs [", begin, ", ", begin + count, ") but this actor asked for ",
        requested_envs > 0 ? absl::StrCat(requested_envs) : std::string("any number"), " of the run's ",
        config.train().num_envs()));
  }
  absl::StatusOr<sim::SimParams> params = sim::SimParams::FromProto(config.sim());
  if (!params.ok()) return params.status();
  const int chunk_steps = config.learner().chunk_steps();
  if (chunk_steps < 1) {
    return absl::InvalidArgumentError(absl::StrCat("learner.chunk_steps = ", chunk_steps));
  }
  const bool new_range = welcome.env_begin() != env_begin_ || welcome.num_envs() != num_envs_ ||
                         !sim_params_.has_value() ||
                         config.sim().SerializeAsString() != config_.sim().SerializeAsString() ||
                         config.train().seed() != config_.train().seed();
  config_ = config;
  actor_id_ = welcome.actor_id();
  registration_ = welcome.registration();
  sequence_ = std::max(sequence_, welcome.next_sequence());
  if (welcome.has_expert()) {
    if (absl::Status s = nn::ValidateModelSpec(welcome.expert().spec()); !s.ok()) return s;
    absl::StatusOr<nn::PolicyNet<float>> expert = nn::PolicyNet<float>::Create(welcome.expert().spec());
    if (!expert.ok()) return expert.status();
    if (welcome.expert().parameters_size() != expert->num_params()) {
      return absl::InvalidArgumentError("the expert's parameters do not match its spec");
    }
    expert_net_.emplace(*expert);
    expert_params_.assign(welcome.expert().parameters().begin(), welcome.expert().parameters().end());
  } else {
    expert_net_.reset();
    expert_params_.clear();
  }
  if (new_range) {
    // Fresh env copies for this range, seeded exactly as avdrl-train seeds copy i.
    sim_params_.emplace(*params);
    env_begin_ = welcome.env_begin();
    num_envs_ = welcome.num_envs();
    const uint64_t seed = config_.train().seed();
    collector_ = std::make_unique<rl::ParallelCollector>(&*sim_params_, num_envs_,
                                                         rl::EnvSeedBase(seed) + env_begin_, options_.threads);
    noise_.clear();
    for (int e = 0; e < num_envs_; ++e) noise_.emplace_back(rl::ActionNoiseSeed(seed, env_begin_ + e));
  }
  // The data channels toward the learner's other ports.
  return transport_->OpenData(static_cast<int>(welcome.trajectory_port()),
                              static_cast<int>(welcome.weights_port()), config_.actor());
}

absl::Status Actor::ApplyWeights(const proto::PolicyWeights& w, bool force) {
  if (w.protocol() != service::kProtocolVersion) {
    return absl::FailedPreconditionError(absl::StrCat("weights with protocol ", w.protocol()));
  }
  if (!force && !Newer(w, weights_)) return absl::OkStatus();
  if (!w.has_policy()) return absl::InvalidArgumentError("weights message without a policy");
  const proto::ModelSpec& spec = w.policy().spec();
  if (!net_.has_value() || net_->spec().SerializeAsString() != spec.SerializeAsString()) {
    if (absl::Status s = nn::ValidateModelSpec(spec); !s.ok()) return s;
    absl::StatusOr<nn::PolicyNet<float>> net = nn::PolicyNet<float>::Create(spec);
    if (!net.ok()) return net.status();
    net_.emplace(*net);
  }
  if (w.policy().parameters_size() != net_->num_params()) {
    return absl::InvalidArgumentError(absl::StrCat("weights carry ", w.policy().parameters_size(),
                                                   " parameters, the spec needs ",
                                                   net_->num_params()));
  }
  const bool new_batch = w.batch_id() != weights_.batch_id() || w.version() != weights_.version();
  params_.assign(w.policy().parameters().begin(), w.policy().parameters().end());
  weights_ = w;
  weights_.mutable_policy()->clear_parameters();  // kept in params_
  if (new_batch) chunks_in_batch_ = 0;
  return absl::OkStatus();
}

absl::Status Actor::FetchWeights() {
  proto::Envelope req;
  req.mutable_get_weights();
  absl::StatusOr<proto::Envelope> rep = transport_->Request(std::move(req), RequestTimeout());
  if (!rep.ok()) return rep.status();
  if (!rep->has_weights()) return absl::UnavailableError("GetWeights: the reply carries no weights");
  return ApplyWeights(rep->weights(), /*force=*/true);
}

absl::Status Actor::Register(const std::atomic<bool>* stop) {
  const auto started = Clock::now();
  auto backoff = kFirstBackoff;
  const auto backoff_max = std::max(kFirstBackoff, Ms(config_.actor().reconnect_max_s()));
  while (!stop->load()) {
    proto::Envelope hello;
    proto::Hello* h = hello.mutable_hello();
    h->set_build_version("avdrl 0.1.0");
    const int requested_envs = num_envs_ > 0 ? num_envs_ : options_.num_envs;
    h->set_num_envs(requested_envs);
    h->set_hostname(options_.hostname);
    h->set_pid(getpid());
    if (actor_id_ != 0) {
      h->set_previous_actor_id(actor_id_);
      h->set_previous_env_begin(env_begin_);
      h->set_current_version(weights_.version());
    }
    absl::StatusOr<proto::Envelope> rep = transport_->Request(std::move(hello), RequestTimeout());
    if (rep.ok() && rep->has_welcome()) {
      if (absl::Status s = Configure(rep->welcome(), requested_envs); !s.ok()) return s;
      if (absl::Status s = FetchWeights(); s.ok()) {
        ++registrations_;
        missed_heartbeats_ = 0;
        next_heartbeat_ = Clock::now() + Ms(config_.learner().heartbeat_interval_s());
        spdlog::info("actor {}: registered with {}: envs [{}, {}), version {}, phase {}", actor_id_,
                     options_.learner, env_begin_, env_begin_ + num_envs_, weights_.version(),
                     static_cast<int>(weights_.phase()));
        return absl::OkStatus();
      } else if (s.code() == absl::StatusCode::kInvalidArgument ||
                 s.code() == absl::StatusCode::kFailedPrecondition) {
        return s;
      }
    } else if (rep.ok() && rep->has_error()) {
      if (rep->error().code() == proto::Error::PROTOCOL_MISMATCH) {
        return absl::FailedPreconditionError(absl::StrCat("the learner speaks another protocol: ",
                                                          rep->error().message()));
      }
      spdlog::warn("actor: the learner refused to register us: {}", rep->error().message());
    } else if (!rep.ok()) {
      if (rep.status().code() == absl::StatusCode::kFailedPrecondition) return rep.status();
      spdlog::info("actor: waiting for the learner at {} ({})", options_.learner,
                   std::string(rep.status().message()));
    }
    if (options_.give_up_after.count() > 0 && Clock::now() - started > options_.give_up_after) {
      return absl::DeadlineExceededError(absl::StrCat("no learner at ", options_.learner, " for ",
                                                      options_.give_up_after.count(), " ms"));
    }
    std::this_thread::sleep_for(backoff);
    backoff = std::min(backoff * 2, backoff_max);
  }
  return absl::CancelledError("stopped");
}

void Actor::DrainBroadcasts(std::chrono::milliseconds wait) {
  while (true) {
    std::optional<std::string> msg = transport_->NextBroadcast(wait);
    if (!msg.has_value()) return;
    wait = std::chrono::milliseconds(0);  // waits for the first only
    proto::PolicyWeights w;
    if (!w.ParseFromString(*msg)) {
      spdlog::warn("actor {}: ignored a weights broadcast that does not parse", actor_id_);
      continue;
    }
    if (absl::Status s = ApplyWeights(w, false); !s.ok()) {
      spdlog::warn("actor {}: ignored weights version {}: {}", actor_id_, w.version(),
                   std::string(s.message()));
    }
  }
}

void Actor::MaybeHeartbeat(bool* lost) {
  const auto now = Clock::now();
  if (now < next_heartbeat_) return;
  next_heartbeat_ = now + Ms(config_.learner().heartbeat_interval_s());
  proto::Envelope req;
  proto::Heartbeat* hb = req.mutable_heartbeat();
  hb->set_actor_id(actor_id_);
  hb->set_registration(registration_);
  hb->set_current_version(weights_.version());
  hb->set_env_steps(env_steps_);
  hb->set_steps_per_s(steps_per_s_);
  absl::StatusOr<proto::Envelope> rep = transport_->Request(std::move(req), RequestTimeout());
  if (rep.ok() && rep->has_heartbeat()) {
    missed_heartbeats_ = 0;
    if (rep->heartbeat().current_version() > weights_.version() ||
        (rep->heartbeat().current_version() == weights_.version() &&
         rep->heartbeat().batch_id() > weights_.batch_id())) {
      // A broadcast was missed (PUB drops for slow or joining subscribers): take a snapshot.
      if (absl::Status s = FetchWeights(); !s.ok()) {
        spdlog::warn("actor {}: weights snapshot failed: {}", actor_id_, std::string(s.message()));
      }
    }
    return;
  }
  if (rep.ok() && rep->has_error() && rep->error().code() == proto::Error::UNKNOWN_ACTOR) {
    spdlog::warn("actor {}: the learner does not know us any more (restarted, or we were counted "
                 "dead): registering again", actor_id_);
    *lost = true;
    return;
  }
  ++missed_heartbeats_;
  spdlog::warn("actor {}: heartbeat {} of {} unanswered: {}", actor_id_, missed_heartbeats_,
               config_.learner().heartbeat_liveness(),
               rep.ok() ? std::string("unexpected reply") : std::string(rep.status().message()));
  if (missed_heartbeats_ >= config_.learner().heartbeat_liveness()) *lost = true;
}

bool Actor::ShouldProduce() const {
  if (!net_.has_value() || weights_.done()) return false;
  if (weights_.phase() != proto::PHASE_PPO && weights_.phase() != proto::PHASE_IMITATION) return false;
  if (weights_.phase() == proto::PHASE_IMITATION && !expert_net_.has_value()) return false;
  if (weights_.active_actors_size() == 0 && weights_.chunks_per_batch() == 0) return true;  // async
  const auto& active = weights_.active_actors();
  return std::find(active.begin(), active.end(), actor_id_) != active.end() &&
         chunks_in_batch_ < weights_.chunks_per_batch();
}

void Actor::Produce(proto::TrajectoryChunk* chunk) {
  const bool imitation = weights_.phase() == proto::PHASE_IMITATION;
  const rl::PolicyRef student{&*net_, params_.data()};
  const rl::PolicyRef expert{imitation ? &*expert_net_ : nullptr, expert_params_.data()};
  const rl::PolicyRef acting = imitation && !config_.train().dagger() ? expert : student;
  const rl::PolicyRef* labeler = imitation ? &expert : nullptr;
  const bool deterministic = imitation && config_.imitation().deterministic_actions();
  const int steps = config_.learner().chunk_steps();
  finished_.clear();
  collector_->Collect(acting, labeler, deterministic, &noise_, steps, &batch_, &finished_);
  chunk->Clear();
  chunk->set_protocol(service::kProtocolVersion);
  chunk->set_actor_id(actor_id_);
  chunk->set_registration(registration_);
  chunk->set_sequence(sequence_);
  chunk->set_policy_version(weights_.version());
  chunk->set_phase(weights_.phase());
  chunk->set_batch_id(weights_.batch_id());
  chunk->set_chunk_index(static_cast<int32_t>(chunks_in_batch_));
  service::PackChunk(batch_, finished_, env_begin_, imitation, chunk);
  const int64_t te = batch_.size();
  chunk->set_actor_steps_per_s(steps_per_s_);
  env_steps_ += te;
  rate_steps_ += te;
  const double dt = std::chrono::duration<double>(Clock::now() - rate_start_).count();
  if (dt >= 1.0) {
    steps_per_s_ = rate_steps_ / dt;
    rate_steps_ = 0;
    rate_start_ = Clock::now();
  }
}

bool Actor::Send(const proto::TrajectoryChunk& chunk) {
  const std::string bytes = chunk.SerializeAsString();
  while (true) {
    if (transport_->SendChunk(bytes, kSendPoll)) return true;
    if (stop_ != nullptr && stop_->load()) return false;
    // Blocked: the learner is busy (back-pressure) or away. Stay alive in its eyes meanwhile.
    bool lost = false;
    MaybeHeartbeat(&lost);
    if (lost) return false;
  }
}

absl::Status Actor::Run(const std::atomic<bool>* stop) {
  stop_ = stop;
  bool registered = false;
  rate_start_ = Clock::now();
  proto::TrajectoryChunk chunk;
  while (!stop->load()) {
    if (!registered) {
      absl::Status s = Register(stop);
      if (s.code() == absl::StatusCode::kCancelled) break;
      if (!s.ok()) return s;
      registered = true;
    }
    DrainBroadcasts(std::chrono::milliseconds(0));
    bool lost = false;
    MaybeHeartbeat(&lost);
    if (lost) {
      registered = false;
      continue;
    }
    if (weights_.done()) {
      spdlog::info("actor {}: the learner has finished training; exiting", actor_id_);
      return absl::OkStatus();
    }
    if (!ShouldProduce()) {
      DrainBroadcasts(kIdlePoll);
      continue;
    }
    Produce(&chunk);
    ++sequence_;
    ++chunks_in_batch_;
    if (!Send(chunk)) {
      spdlog::warn("actor {}: lost the learner while sending chunk {}; reconnecting", actor_id_,
                   chunk.sequence());
      registered = false;
      continue;
    }
    ++chunks_sent_;
  }
  return absl::OkStatus();
}

}  // namespace avdrl::actor
