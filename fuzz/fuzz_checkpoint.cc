// A checkpoint file's bytes: parsed, validated (CRC-32, spec, sizes: rl::ValidateCheckpoint, what
// rl::ReadCheckpoint does after reading the file), restored into a training state and run
// through the network once.
#include <cstddef>
#include <cstdint>
#include <vector>

#include "fuzz/fuzz_quiet.h"
#include "common/nn/policy_net.h"
#include "common/rl/checkpoint.h"
#include "common/rl/ppo.h"
#include "proto/checkpoint.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  avdrl::proto::Checkpoint c;
  if (!c.ParseFromArray(data, static_cast<int>(size))) return 0;
  if (!avdrl::rl::ValidateCheckpoint(c).ok()) return 0;
  const avdrl::rl::TrainingState state =
      avdrl::rl::RestoreTrainingState(c, avdrl::rl::PpoOptions::FromProto(c.config().ppo()).adam);
  absl::StatusOr<avdrl::nn::PolicyNet<float>> net = avdrl::nn::PolicyNet<float>::Create(c.spec());
  if (!net.ok()) return 0;
  std::vector<float> obs(35, 0.5f);
  avdrl::nn::InferenceWorkspace<float> ws;
  avdrl::nn::PolicyOutputs<float> out;
  net->Infer(state.params.data(), obs.data(), 1, &ws, &out);
  return 0;
}
