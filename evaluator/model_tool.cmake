# avdrl-model: create, inspect and run policy-network checkpoints (included by
# evaluator/CMakeLists.txt).
avdrl_add_executable(avdrl-model
  SOURCES ${CMAKE_CURRENT_LIST_DIR}/model_tool_main.cc
  DEPS avdrl_rl avdrl_nn avdrl_nn_onnx avdrl_sim avdrl_util CLI11::CLI11
)
