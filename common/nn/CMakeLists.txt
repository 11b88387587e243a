# avdrl_nn: the policy networks (MLP baseline, ego-attention), their exact forward kernels and
# hand-written backward passes, initialisation, the Gaussian policy and Adam. docs/model.md.
avdrl_add_library(avdrl_nn
  SOURCES
    adam.cc
    architecture.cc
    dense_kernel.cc
    ego_attention.cc
    gaussian.cc
    init.cc
    layers.cc
    model_spec.cc
    policy_net.cc
    random.cc
  PUBLIC_DEPS
    avdrl_proto
    avdrl_sim
    Eigen3::Eigen
    absl::status
    absl::statusor
    absl::strings
)

# Adam's loop uses std::sqrt; without errno semantics GCC vectorises it with the exact vsqrtps.
set_source_files_properties(adam.cc PROPERTIES COMPILE_OPTIONS -fno-math-errno)

# avdrl_nn_onnx: the ONNX export (docs/model.md, "ONNX"), apart so that only avdrl-model links ONNX.
avdrl_add_library(avdrl_nn_onnx
  SOURCES
    onnx_export.cc
  PUBLIC_DEPS
    avdrl_nn
    onnx_proto
    absl::statusor
)
target_compile_definitions(avdrl_nn_onnx PUBLIC ONNX_ML=1 ONNX_NAMESPACE=onnx)
