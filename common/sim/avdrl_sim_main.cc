// avdrl-sim: replay exact scenarios, run whole episodes, and benchmark the highway simulator.
#include <chrono>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <optional>
#include <string>

#include "CLI/CLI.hpp"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/nn/gaussian.h"
#include "common/nn/model_spec.h"
#include "common/nn/policy_net.h"
#include "common/rl/checkpoint.h"
#include "common/sim/env.h"
#include "common/sim/replay.h"
#include "common/sim/scripted_policy.h"
#include "common/sim/spawn.h"
#include "common/sim/vec_env.h"
#include "common/util/csv.h"
#include "common/util/proto_io.h"
#include "proto/run.pb.h"
#include "proto/sim.pb.h"

namespace avdrl::sim {
namespace {

int Fail(const absl::Status& status) {
  std::cerr << "avdrl-sim: error: " << status.message() << "\n";
  return 1;
}

int RunReplayCommand(const std::string& scenario_path, const std::string& actions_path,
                     const std::string& out_path, const std::string& obs_path) {
  proto::Scenario scenario;
  if (absl::Status st = ReadTextProtoFile(scenario_path, &scenario); !st.ok()) return Fail(st);
  absl::StatusOr<std::vector<EgoAction>> actions = ReadActionsCsv(actions_path);
  if (!actions.ok()) return Fail(actions.status());
  std::ofstream states(out_path);
  if (!states) return Fail(absl::InvalidArgumentError("cannot open '" + out_path + "' for writing"));
  std::unique_ptr<std::ofstream> obs;
  if (!obs_path.empty()) {
    obs = std::make_unique<std::ofstream>(obs_path);
    if (!*obs) {
      return Fail(absl::InvalidArgumentError("cannot open '" + obs_path + "' for writing"));
    }
  }
  if (absl::Status st = Replay(scenario, *actions, states, obs.get()); !st.ok()) return Fail(st);
  std::cerr << "replayed " << actions->size() << " policy steps into " << out_path << "\n";
  return 0;
}

// A trained ego: the checkpoint's network, mean actions clipped to [-1, 1] (as avdrl-evaluator
// run does without --stochastic).
struct CheckpointDriver {
  std::optional<nn::PolicyNet<float>> net;
  std::vector<float> params;
  nn::InferenceWorkspace<float> ws;
  nn::PolicyOutputs<float> out;

  EgoAction Act(const HighwayEnv& env) {
    float obs[kObsSize];
    env.Observe(obs);
    net->Infer(params.data(), obs, 1, &ws, &out);
    return EgoAction{nn::ClipAction(out.mean(0, 0)), nn::ClipAction(out.mean(1, 0))};
  }
};

int RunRolloutCommand(const std::string& config_path, const std::string& checkpoint_path,
                      uint64_t seed, int episodes, const std::string& policy, double throttle,
                      double steering, const std::string& obs_path) {
  proto::SimConfig config;
  std::optional<CheckpointDriver> driver;
  if (!checkpoint_path.empty()) {
    absl::StatusOr<proto::Checkpoint> ckpt = rl::ReadCheckpoint(checkpoint_path);
    if (!ckpt.ok()) return Fail(ckpt.status());
    absl::StatusOr<nn::PolicyNet<float>> net = nn::PolicyNet<float>::Create(ckpt->spec());
    if (!net.ok()) return Fail(net.status());
    driver.emplace();
    driver->net.emplace(std::move(*net));
    driver->params.assign(ckpt->parameters().begin(), ckpt->parameters().end());
    config = ckpt->config().sim();  // the simulator it was trained in, unless --config says otherwise
    std::cerr << "avdrl-sim: driving " << checkpoint_path << " (" << nn::DescribeArchitecture(ckpt->spec())
              << ", policy version " << ckpt->counters().policy_version() << "), mean actions\n";
  }
  if (!config_path.empty()) {
    // A SimConfig, or a RunConfig (e.g. deploy/configs/paper.pbtxt), whose sim section is used.
    if (absl::Status st = ReadTextProtoFile(config_path, &config); !st.ok()) {
      proto::RunConfig run;
      if (!ReadTextProtoFile(config_path, &run).ok()) {
        return Fail(absl::InvalidArgumentError(absl::StrCat(
            st.message(), " (nor is it a RunConfig with a sim section)")));
      }
      config = run.sim();
    }
  }
  absl::StatusOr<SimParams> params = SimParams::FromProto(config);
  if (!params.ok()) return Fail(params.status());
  HighwayEnv env(&*params);
  env.Reset(seed);
  Rng policy_rng(seed ^ 0x9e3779b97f4a7c15ULL);
  // --obs-out: the observation before every policy step, as `replay --obs-out` writes it (the
  // columns `avdrl-model forward --obs` reads), with the episode.
  std::ofstream obs_csv;
  if (!obs_path.empty()) {
    obs_csv.open(obs_path);
    if (!obs_csv) return Fail(absl::InvalidArgumentError("cannot open '" + obs_path + "' for writing"));
    obs_csv << "episode,step";
    for (int k = 0; k < kObsSize; ++k) obs_csv << ",o" << k;
    obs_csv << "\n";
  }
  std::printf("%7s %8s %7s %7s %7s %10s %10s\n", "episode", "return", "length", "crashed",
              "offroad", "distance_m", "speed_mps");
  const auto start = std::chrono::steady_clock::now();
  int64_t steps = 0;
  double return_sum = 0;
  int crashes = 0;
  for (int ep = 0; ep < episodes; ++ep) {
    if (ep > 0) env.ResetNext();
    for (int t = 0;; ++t) {
      if (obs_csv.is_open()) {
        float o[kObsSize];
        env.Observe(o);
        obs_csv << ep << ',' << t;
        for (int k = 0; k < kObsSize; ++k) obs_csv << ',' << avdrl::FormatDouble17(o[k]);
        obs_csv << '\n';
      }
      EgoAction a{throttle, steering};
      if (driver.has_value()) {
        a = driver->Act(env);
      } else if (policy == "idm") {
        a = IdmEgoAction(env, params->ego_initial_speed_mps);
      } else if (policy == "random") {
        a = RandomEgoAction(&policy_rng);
      }
      const StepResult r = env.Step(a);
      ++steps;
      if (r.terminated || r.truncated) break;
    }
    const EpisodeStats& s = env.stats();
    return_sum += s.episode_return;
    crashes += s.crashed;
    std::printf("%7d %8.3f %7d %7d %7d %10.1f %10.2f\n", ep, s.episode_return, s.length,
                s.crashed ? 1 : 0, s.offroad ? 1 : 0, s.distance_m, s.mean_speed_mps);
  }
  const double secs =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("episodes: %d  mean return: %.3f  crash rate: %.3f\n", episodes,
              return_sum / episodes, static_cast<double>(crashes) / episodes);
  std::printf("policy steps: %lld in %.3f s  policy steps/s: %.0f  sub-steps/s: %.0f\n",
              static_cast<long long>(steps), secs, steps / secs, steps * params->frames / secs);
  return 0;
}

int RunBenchCommand(int vehicles, int lanes, double seconds, uint64_t seed) {
  proto::SimConfig config;
  config.set_lanes_count(lanes);
  config.set_vehicles_count(vehicles - 1);
  absl::StatusOr<SimParams> params = SimParams::FromProto(config);
  if (!params.ok()) return Fail(params.status());
  Rng rng(seed);
  Traffic traffic(*params);
  // A pure traffic scene: every vehicle, vehicle 0 included, is an IDM + MOBIL vehicle. The scene is
  // re-spawned every episode duration of simulated time (spawning is counted in the timing).
  auto respawn = [&] {
    SpawnHighway(*params, &rng, &traffic);
    Vehicle& v0 = traffic.mutable_vehicles()[0];
    v0.kind = VehicleKind::kIdm;
    v0.target_speed_mps = v0.speed_mps;
    v0.target_lane = v0.lane;
    v0.check_collisions = params->npc_collisions;
    traffic.Reindex();
  };
  respawn();
  const int64_t per_episode = static_cast<int64_t>(params->duration_s * params->simulation_frequency_hz);
  const auto start = std::chrono::steady_clock::now();
  int64_t substeps = 0;
  double elapsed = 0;
  while (elapsed < seconds) {
    for (int k = 0; k < 256; ++k) {
      traffic.Act(*params);
      traffic.Step(*params, params->dt_s);
      if (++substeps % per_episode == 0) respawn();
    }
    elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  }
  std::printf("vehicles: %d lanes: %d sub-steps: %lld seconds: %.3f\n", vehicles, lanes,
              static_cast<long long>(substeps), elapsed);
  std::printf("sub-steps/s: %.0f\n", substeps / elapsed);
  return 0;
}

}  // namespace
}  // namespace avdrl::sim

int main(int argc, char** argv) {
  CLI::App app{"avdrl-sim: the avdrl highway simulator (a C++ port of highway-env's highway)"};
  app.require_subcommand(1);

  std::string scenario, actions, out, obs_out;
  CLI::App* replay = app.add_subcommand("replay", "replay an exact scenario under given actions");
  replay->add_option("--scenario", scenario, "Scenario in protobuf text format")
      ->required()->check(CLI::ExistingFile);
  replay->add_option("--actions", actions, "CSV with header throttle,steering")
      ->required()->check(CLI::ExistingFile);
  replay->add_option("--out", out, "states CSV to write")->required();
  replay->add_option("--obs-out", obs_out, "observations CSV to write");

  std::string config;
  uint64_t seed = 0;
  int episodes = 10;
  std::string policy = "idm";
  double throttle = 0, steering = 0;
  CLI::App* rollout = app.add_subcommand("rollout", "run whole episodes and print statistics");
  std::string rollout_obs_out;
  rollout->add_option("--obs-out", rollout_obs_out,
                      "also write the observation before every policy step (episode, step, o0..o34) to this CSV");
  rollout->add_option("--config", config, "SimConfig, or a RunConfig whose sim section is used, in protobuf text format (default: built-in)")
      ->check(CLI::ExistingFile);
  rollout->add_option("--seed", seed, "seed of the first episode")->capture_default_str();
  rollout->add_option("--episodes", episodes, "number of episodes")
      ->check(CLI::PositiveNumber)->capture_default_str();
  std::string checkpoint;
  CLI::Option* policy_opt = rollout->add_option("--policy", policy, "scripted ego policy")
      ->check(CLI::IsMember({"idm", "random", "constant"}))->capture_default_str();
  rollout->add_option("--checkpoint", checkpoint,
                      "drive a trained checkpoint (mean actions, clipped) in its own simulator config "
                      "(or --config's)")
      ->check(CLI::ExistingFile)->excludes(policy_opt);
  rollout->add_option("--throttle", throttle, "throttle of the constant policy")
      ->check(CLI::Range(-1.0, 1.0))->capture_default_str();
  rollout->add_option("--steering", steering, "steering of the constant policy")
      ->check(CLI::Range(-1.0, 1.0))->capture_default_str();

  int vehicles = 51, lanes = 3;
  double seconds = 5;
  CLI::App* bench = app.add_subcommand("bench", "measure simulation sub-steps per second");
  bench->add_option("--vehicles", vehicles, "vehicles in the scene")
      ->check(CLI::Range(1, 10000))->capture_default_str();
  bench->add_option("--lanes", lanes, "lanes")->check(CLI::Range(1, 16))->capture_default_str();
  bench->add_option("--seconds", seconds, "wall-clock seconds to run")
      ->check(CLI::PositiveNumber)->capture_default_str();
  bench->add_option("--seed", seed, "scene seed")->capture_default_str();

  CLI11_PARSE(app, argc, argv);
  if (replay->parsed()) return avdrl::sim::RunReplayCommand(scenario, actions, out, obs_out);
  if (rollout->parsed()) {
    return avdrl::sim::RunRolloutCommand(config, checkpoint, seed, episodes, policy, throttle, steering, rollout_obs_out);
  }
  return avdrl::sim::RunBenchCommand(vehicles, lanes, seconds, seed);
}
