// evaluator_fixture: writes checkpoints for the evaluator's command-line tests (no learner
// needed): freshly initialised models, optionally with the policy's output layer scaled up so
// that an untrained policy steers (and changes lanes) instead of driving straight.
//
//   evaluator_fixture --out F.pb --heads 2 [--seed 1] [--version 7] [--paper-sim]
//                     [--duration-s 4] [--policy-gain 1] [--corrupt-spec]
//   evaluator_fixture --free-ports
#include <iostream>

#include "CLI/CLI.hpp"
#include "common/nn/model_spec.h"
#include "common/util/proto_io.h"
#include "tests/evaluator/test_util.h"

int main(int argc, char** argv) {
  namespace t = avdrl::evaluator::test;
  CLI::App app{"evaluator_fixture: checkpoints for the evaluator's command-line tests"};
  std::string out;
  int heads = 2;
  uint64_t seed = 1;
  int64_t version = 7;
  bool paper_sim = false, corrupt_spec = false;
  double duration_s = 4, policy_gain = 1;
  app.add_option("--out", out, "checkpoint file to write")->required();
  app.add_option("--heads", heads, "attention heads (0: MLP baseline)")->capture_default_str();
  app.add_option("--seed", seed, "initialisation seed")->capture_default_str();
  app.add_option("--version", version, "policy version")->capture_default_str();
  app.add_flag("--paper-sim", paper_sim, "the paper's simulator preset (50 vehicles, 40 s)");
  app.add_option("--duration-s", duration_s, "episode length without --paper-sim")->capture_default_str();
  app.add_option("--policy-gain", policy_gain, "scale of the policy output layer")->capture_default_str();
  app.add_flag("--corrupt-spec", corrupt_spec, "write a model spec that does not validate");
  bool free_ports = false;
  app.add_flag("--free-ports", free_ports,
               "print three free TCP ports on 127.0.0.1 (one per line) and write nothing");
  app.get_option("--out")->required(false);
  CLI11_PARSE(app, argc, argv);
  if (free_ports) {
    for (int i = 0; i < 3; ++i) std::cout << t::FreePort() << "\n";
    return 0;
  }
  if (out.empty()) {
    std::cerr << "--out is required\n";
    return 2;
  }

  avdrl::proto::SimConfig sim = t::SmallSim(duration_s);
  if (paper_sim) {
    sim.set_vehicles_count(50);
    sim.set_duration_s(40);
  }
  avdrl::proto::Checkpoint c = t::MakeCheckpoint(heads, seed, version, sim);
  for (const char* name : {"policy.out.weight", "policy.out.bias"}) {
    const avdrl::proto::TensorInfo* info = avdrl::nn::FindTensor(c.spec(), name);
    if (info == nullptr) {
      std::cerr << "no tensor " << name << " in the model spec\n";
      return 1;
    }
    int64_t n = 1;
    for (int64_t d : info->shape()) n *= d;
    for (int64_t i = 0; i < n; ++i) {
      float* p = c.mutable_parameters()->Mutable(static_cast<int>(info->offset() + i));
      *p = static_cast<float>(*p * policy_gain);
    }
  }
  if (corrupt_spec) c.mutable_spec()->mutable_tensors(1)->set_offset(1);
  if (absl::Status st = avdrl::WriteBinaryProtoFile(out, c); !st.ok()) {
    std::cerr << st << "\n";
    return 1;
  }
  return 0;
}
