// fuzz_seed_corpus DIR: writes a seed corpus for each harness into DIR/<harness>/, made with the
// code that makes the real messages and files (a chunk and envelopes as actors send them, the
// presets' config text, a checkpoint of a small model, a scenario, CSVs).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/rl/checkpoint.h"
#include "common/rl/config.h"
#include "common/rl/presets.h"
#include "common/rl/seeds.h"
#include "common/service/messages.h"
#include "common/util/proto_io.h"
#include "proto/wire.pb.h"

namespace {

namespace fs = std::filesystem;
using namespace avdrl;

void Write(const fs::path& dir, const std::string& name, const std::string& bytes) {
  fs::create_directories(dir);
  std::ofstream(dir / name, std::ios::binary) << bytes;
}

proto::TrajectoryChunk Chunk(bool imitation) {
  proto::TrajectoryChunk c;
  c.set_protocol(service::kProtocolVersion);
  c.set_actor_id(1);
  c.set_sequence(3);
  c.set_policy_version(2);
  c.set_phase(imitation ? proto::PHASE_IMITATION : proto::PHASE_PPO);
  c.set_env_begin(2);
  c.set_num_envs(2);
  c.set_num_steps(4);
  const int te = 8;
  for (int i = 0; i < te * 35; ++i) c.add_observations(0.01f * (i % 97));
  for (int i = 0; i < te * 2; ++i) c.add_actions(0.1f * (i % 7) - 0.3f);
  std::string flags(te, '\0');
  flags[5] = 1;
  c.set_terminated(flags);
  c.set_truncated(std::string(te, '\0'));
  for (int i = 0; i < te; ++i) {
    c.add_log_probs(-1.5f);
    c.add_values(3.0f);
    c.add_rewards(0.8f);
    c.add_truncation_values(0.0f);
    if (imitation) {
      c.add_expert_means(0.2f);
      c.add_expert_means(-0.1f);
      c.add_expert_values(2.5f);
    }
  }
  c.add_last_values(1.0f);
  c.add_last_values(2.0f);
  return c;
}

}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::cerr << "usage: fuzz_seed_corpus DIR\n";
    return 2;
  }
  const fs::path root(argv[1]);
  Write(root / "fuzz_chunk", "ppo.pb", Chunk(false).SerializeAsString());
  Write(root / "fuzz_chunk", "imitation.pb", Chunk(true).SerializeAsString());

  auto envelope = [](auto fill) {
    proto::Envelope e;
    e.set_protocol(service::kProtocolVersion);
    e.set_request_id(7);
    fill(&e);
    return e.SerializeAsString();
  };
  const fs::path env_dir = root / "fuzz_envelope";
  Write(env_dir, "hello.pb", envelope([](proto::Envelope* e) {
          e->mutable_hello()->set_num_envs(4);
          e->mutable_hello()->set_hostname("node1");
          e->mutable_hello()->set_pid(42);
        }));
  Write(env_dir, "rehello.pb", envelope([](proto::Envelope* e) {
          e->mutable_hello()->set_num_envs(4);
          e->mutable_hello()->set_previous_actor_id(3);
          e->mutable_hello()->set_previous_env_begin(4);
        }));
  Write(env_dir, "heartbeat.pb", envelope([](proto::Envelope* e) {
          e->mutable_heartbeat()->set_actor_id(1);
          e->mutable_heartbeat()->set_current_version(5);
        }));
  Write(env_dir, "get_weights.pb", envelope([](proto::Envelope* e) { e->mutable_get_weights(); }));
  Write(env_dir, "get_status.pb", envelope([](proto::Envelope* e) { e->mutable_get_status(); }));
  Write(env_dir, "get_checkpoint.pb",
        envelope([](proto::Envelope* e) { e->mutable_get_checkpoint()->set_version(10); }));

  for (const std::string& name : rl::PresetNames()) {
    absl::StatusOr<std::string> text = rl::PresetText(name);
    if (!text.ok()) {
      std::cerr << text.status() << "\n";
      return 1;
    }
    Write(root / "fuzz_config_text", name + ".pbtxt", *text);
    if (name == "paper_baseline") {
      Write(root / "fuzz_config_text", name + "_overrides.pbtxt",
            *text + "\n---\nppo.learning_rate=1e-4\nsim.paper_reward.weight_gap=0.5\n"
                    "model.log_std_init=-1\nppo.learning_rate_schedule=LR_LINEAR\n");
    }
  }

  // A checkpoint of a small MLP (a few KB, so that the fuzzer mutates a realistic file quickly).
  proto::RunConfig config;
  if (absl::Status s = ParseTextProto(R"pb(
        model { architecture: ARCH_MLP mlp_hidden_size: 8 feature_size: 4 head_hidden_size: 4 }
        train { seed: 1 num_envs: 2 }
      )pb", "<seed>", &config);
      !s.ok()) {
    std::cerr << s << "\n";
    return 1;
  }
  absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(config.model());
  if (!spec.ok()) {
    std::cerr << spec.status() << "\n";
    return 1;
  }
  rl::TrainingState state;
  state.params = nn::InitialParameters(*spec, 1);
  state.adam = nn::Adam(spec->parameter_count(), nn::AdamOptions{});
  state.counters.set_phase(proto::PHASE_PPO);
  state.learner_rng = Rng(5);
  state.noise_rngs = {Rng(6), Rng(7)};
  const proto::Checkpoint ckpt = rl::MakeCheckpoint(config, *spec, state, nullptr);
  if (absl::Status s = rl::ValidateCheckpoint(ckpt); !s.ok()) {
    std::cerr << "seed checkpoint: " << s << "\n";
    return 1;
  }
  Write(root / "fuzz_checkpoint", "small_mlp.pb", ckpt.SerializeAsString());

  Write(root / "fuzz_scenario", "three_cars.pbtxt", R"pb(
lanes_count: 3
vehicles { role: EGO x_m: 0 y_m: 4 speed_mps: 25 }
vehicles { role: IDM x_m: 30 y_m: 4 speed_mps: 20 }
vehicles { role: IDM x_m: -20 y_m: 0 speed_mps: 27 target_lane: 1 }
sim { vehicles_count: 2 }
)pb");
  Write(root / "fuzz_csv", "metrics.csv", std::string("\x00", 1) + "a,b,c\n1,2,3\n4.5,nan,-inf\n");
  Write(root / "fuzz_csv", "data.csv", "\x01" "0.1,0.2\n0.3,0.4\n");
  Write(root / "fuzz_csv", "actions.csv", "\x02" "throttle,steering\n0.5,0\n-1,0.25\n");
  std::cout << "fuzz_seed_corpus: wrote " << root.string() << "\n";
  return 0;
}
