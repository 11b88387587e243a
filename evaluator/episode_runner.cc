#include "evaluator/episode_runner.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <map>
#include <mutex>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/nn/gaussian.h"
#include "common/nn/model_spec.h"
#include "common/sim/env.h"
#include "common/sim/observation.h"
#include "common/sim/scripted_policy.h"

namespace avdrl::evaluator {
namespace {

// How often the collecting thread wakes up to look at the stop flag while it waits (ms).
constexpr std::chrono::milliseconds kCollectPoll{100};

void FillEgo(const sim::SimParams& p, const sim::Vehicle& v, proto::EgoState* out) {
  out->set_x_m(v.x_m);
  out->set_y_m(v.y_m);
  out->set_heading_rad(v.heading_rad);
  out->set_speed_mps(v.speed_mps);
  out->set_vx_mps(v.vx());
  out->set_vy_mps(v.vy());
  out->set_lane(v.lane);
  out->set_crashed(v.crashed);
  out->set_on_road(sim::OnRoad(p, v));
}

void FillSlots(const sim::SimParams& p, const sim::Traffic& traffic, const sim::SlotVehicles& slots,
               proto::TraceStep* step) {
  const auto& vs = traffic.vehicles();
  const sim::Vehicle& e = vs[sim::HighwayEnv::kEgo];
  for (int s = 0; s < sim::kObsRows; ++s) {
    proto::SlotState* out = step->add_slots();
    const int v = slots[s];
    if (s == sim::kSlotEgo || v == sim::kNoVehicle) {
      out->set_present(s == sim::kSlotEgo);
      out->set_vehicle(s == sim::kSlotEgo ? v : -1);
      if (s == sim::kSlotEgo) out->set_lane(e.lane);
      out->set_ttc_s(std::numeric_limits<double>::infinity());
      continue;
    }
    const sim::Vehicle& o = vs[v];
    out->set_present(true);
    out->set_vehicle(v);
    out->set_lane(o.lane);
    const double dx = o.x_m - e.x_m, dy = o.y_m - e.y_m;
    out->set_dx_m(dx);
    out->set_dy_m(dy);
    out->set_dvx_mps(o.vx() - e.vx());
    out->set_dvy_mps(o.vy() - e.vy());
    out->set_distance_m(std::sqrt(dx * dx + dy * dy));
    // Leaders sit in odd slots (1, 3, 5), followers in even ones: the rear vehicle closes in.
    const bool leader = s % 2 == 1;
    out->set_ttc_s(leader ? sim::LeaderTtc(p, traffic, sim::HighwayEnv::kEgo, v)
                          : sim::LeaderTtc(p, traffic, v, sim::HighwayEnv::kEgo));
  }
}

}  // namespace

PolicyDriver::PolicyDriver(const EvalPolicy& policy, uint64_t noise_seed, bool stochastic)
    : policy_(policy), noise_(noise_seed), stochastic_(stochastic) {}

sim::EgoAction PolicyDriver::Decide(const sim::HighwayEnv& env, const float* obs,
                                    proto::TraceStep* step) {
  const sim::SimParams& p = policy_.sim();
  sim::EgoAction executed;
  if (policy_.scripted()) {
    // A scripted ego: no network, no value estimate (nan), no attention. It steps the simulator
    // with its exact (double) action, as avdrl-sim rollout does; the trace keeps it as float.
    executed = *policy_.scripted() == ScriptedDriver::kIdm ? sim::IdmEgoAction(env, p.ego_initial_speed_mps)
                                                           : sim::RandomEgoAction(&noise_);
    step->set_value(std::numeric_limits<float>::quiet_NaN());
    step->set_raw_throttle(static_cast<float>(executed.throttle));
    step->set_raw_steering(static_cast<float>(executed.steering));
    step->set_throttle(static_cast<float>(executed.throttle));
    step->set_steering(static_cast<float>(executed.steering));
    return executed;
  }
  policy_.net().Infer(policy_.params(), obs, 1, &ws_, &out_);
  float action[nn::kActionDim] = {out_.mean(0, 0), out_.mean(1, 0)};
  if (stochastic_) {
    nn::SampleGaussian(out_.mean.data(), out_.log_std.data(), nn::kActionDim, &noise_, action);
  }
  const int heads = policy_.attention_heads();
  for (int i = 0; i < heads * sim::kObsRows; ++i) step->add_attention(out_.attention(i, 0));
  step->set_value(out_.value(0, 0));
  step->set_raw_throttle(action[0]);
  step->set_raw_steering(action[1]);
  step->set_throttle(nn::ClipAction(action[0]));
  step->set_steering(nn::ClipAction(action[1]));
  return sim::EgoAction{step->throttle(), step->steering()};
}

absl::Status CheckReplayedObservation(const proto::EpisodeTrace& episode, int t, const float* obs) {
  if (t >= episode.steps_size() || episode.steps(t).observation_size() != sim::kObsSize) {
    return absl::FailedPreconditionError(absl::StrCat("episode ", episode.episode(), ": the trace has no observation at step ",
                                                      t, " (", episode.steps_size(), " steps)"));
  }
  const auto& recorded = episode.steps(t).observation();
  for (int i = 0; i < sim::kObsSize; ++i) {
    if (obs[i] != recorded[i]) {
      return absl::FailedPreconditionError(absl::StrCat(
          "episode ", episode.episode(), " step ", t, ": the replayed observation differs from the trace's (",
          sim::kSlotNames[i / sim::kObsCols], " column ", i % sim::kObsCols, ": ", obs[i], " vs ", recorded[i],
          "); is this the checkpoint and simulator that recorded the trace?"));
    }
  }
  return absl::OkStatus();
}

uint64_t SplitMix64(uint64_t x) {
  x += 0x9e3779b97f4a7c15ULL;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

proto::EpisodeTrace RunEpisode(const EvalPolicy& policy, int k, const EpisodeOptions& options) {
  const sim::SimParams& p = policy.sim();
  const uint64_t seed = options.seed + static_cast<uint64_t>(k);
  sim::HighwayEnv env(&p);
  env.Reset(seed);
  PolicyDriver driver(policy, SplitMix64(seed), options.stochastic);
  float obs[sim::kObsSize];

  proto::EpisodeTrace trace;
  trace.set_episode(k);
  trace.set_seed(seed);
  for (int t = 0;; ++t) {
    proto::TraceStep* step = trace.add_steps();
    step->set_step(t);
    step->set_time_s(env.time_s());
    FillEgo(p, env.ego(), step->mutable_ego());
    const sim::SlotVehicles slots = sim::FindSlots(p, env.traffic(), sim::HighwayEnv::kEgo);
    FillSlots(p, env.traffic(), slots, step);
    sim::ObserveSlots(p, env.traffic(), slots, obs);
    step->mutable_observation()->Add(obs, obs + sim::kObsSize);

    const sim::EgoAction executed = driver.Decide(env, obs, step);
    const sim::StepResult r = env.Step(executed);
    step->set_reward(r.reward);
    step->set_ttc_s(r.ttc_s);
    step->set_terminated(r.terminated);
    step->set_truncated(r.truncated);
    if (r.terminated || r.truncated) break;
  }
  FillEgo(p, env.ego(), trace.mutable_final_ego());
  const sim::EpisodeStats& st = env.stats();
  proto::EpisodeStatsRecord* rec = trace.mutable_stats();
  rec->set_episode_return(st.episode_return);
  rec->set_length(st.length);
  rec->set_crashed(st.crashed);
  rec->set_offroad(st.offroad);
  rec->set_distance_m(st.distance_m);
  rec->set_mean_speed_mps(st.mean_speed_mps);
  return trace;
}

absl::Status RunEpisodes(const EvalPolicy& policy, const BatchOptions& options,
                         const std::function<absl::Status(proto::EpisodeTrace)>& sink,
                         const std::function<void(int, int)>& progress) {
  const int total = options.episodes;
  const int threads = std::clamp(options.threads, 1, std::max(total, 1));
  std::atomic<int> next{0};
  std::atomic<bool> abort{false};
  std::mutex mu;
  std::condition_variable cv;
  std::map<int, proto::EpisodeTrace> done;  // guarded by mu: finished, not yet handed to sink

  auto stopped = [&] {
    return abort.load() || (options.stop != nullptr && options.stop->load());
  };
  auto worker = [&] {
    while (!stopped()) {
      const int k = next.fetch_add(1);
      if (k >= total) break;
      proto::EpisodeTrace trace = RunEpisode(policy, k, options.episode);
      {
        std::lock_guard<std::mutex> lock(mu);
        done.emplace(k, std::move(trace));
      }
      cv.notify_one();
    }
    cv.notify_one();
  };
  std::vector<std::thread> pool;
  pool.reserve(threads);
  for (int i = 0; i < threads; ++i) pool.emplace_back(worker);

  absl::Status status;
  int handed = 0;
  while (handed < total && status.ok()) {
    std::unique_lock<std::mutex> lock(mu);
    cv.wait_for(lock, kCollectPoll, [&] { return done.count(handed) > 0; });
    if (done.count(handed) == 0) {
      if (stopped()) {
        status = absl::CancelledError(
            absl::StrCat("evaluation stopped after ", handed, " of ", total, " episodes"));
      }
      continue;
    }
    proto::EpisodeTrace trace = std::move(done[handed]);
    done.erase(handed);
    lock.unlock();
    status = sink(std::move(trace));
    ++handed;
    if (progress && status.ok()) progress(handed, total);
  }
  abort = true;
  for (std::thread& t : pool) t.join();
  return status;
}

proto::TraceHeader MakeTraceHeader(const EvalPolicy& policy, const BatchOptions& options) {
  proto::TraceHeader h;
  *h.mutable_sim() = policy.sim_config();
  *h.mutable_checkpoint() = policy.info();
  h.set_attention_heads(policy.attention_heads());
  for (const char* name : sim::kSlotNames) h.add_slot_names(name);
  h.set_policy_dt_s(policy.sim().policy_dt_s);
  h.set_distance_scale_m(policy.sim().perception_distance_m);
  h.set_seed(options.episode.seed);
  h.set_episodes(options.episodes);
  h.set_stochastic(options.episode.stochastic);
  return h;
}

}  // namespace avdrl::evaluator
