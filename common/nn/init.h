// Parameter initialisation (SB3's ortho_init, docs/training.md section 12.2): every weight tensor
// is orthogonal (torch.nn.init.orthogonal_) times its tensor-table gain (sqrt 2 for hidden layers,
// 0.01 for the policy output, 1 for the value output), biases are 0 and log_std is the spec's
// log_std_init. The random numbers come from one Rng seeded with `seed`, consumed tensor by
// tensor in table order (docs/model.md gives the exact procedure).
#ifndef AVDRL_COMMON_NN_INIT_H_
#define AVDRL_COMMON_NN_INIT_H_

#include <cstdint>
#include <vector>

#include "proto/model.pb.h"

namespace avdrl::nn {

// REQUIRES: spec passed ValidateModelSpec.
std::vector<float> InitialParameters(const proto::ModelSpec& spec, uint64_t seed);
std::vector<double> InitialParametersDouble(const proto::ModelSpec& spec, uint64_t seed);

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_INIT_H_
