avdrl_add_test(avdrl_nn_test
  SOURCES
    adam_test.cc
    architecture_test.cc
    dense_kernel_test.cc
    ego_attention_test.cc
    gaussian_test.cc
    layers_test.cc
    model_spec_test.cc
    policy_net_test.cc
  DEPS avdrl_nn
)


avdrl_add_benchmark(avdrl_nn_bench
  SOURCES nn_bench.cc
  DEPS avdrl_nn
)

# docs/model.md rebuilt independently in plain Python and compared with avdrl-model forward on
# trained checkpoints of every model.
find_package(Python3 COMPONENTS Interpreter)
if(Python3_Interpreter_FOUND AND TARGET avdrl-model AND TARGET avdrl-train)
  add_test(NAME nn_reference_model_from_docs
    COMMAND ${Python3_EXECUTABLE} ${CMAKE_CURRENT_SOURCE_DIR}/reference_model.py
            --avdrl-train $<TARGET_FILE:avdrl-train> --avdrl-model $<TARGET_FILE:avdrl-model>
            --source-dir ${PROJECT_SOURCE_DIR}
            --work-dir ${CMAKE_CURRENT_BINARY_DIR}/reference_model)
endif()

# avdrl-model forward on avdrl-sim replay's observation CSVs (infinite TTC columns).
add_test(NAME nn_model_forward_on_replay_obs
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/model_forward_obs_test.sh $<TARGET_FILE:avdrl-sim>
          $<TARGET_FILE:avdrl-model> ${PROJECT_SOURCE_DIR} ${CMAKE_CURRENT_BINARY_DIR}/model_forward_obs)

# The ONNX export: structure and the C++ ONNX checker (onnx_export_test.cc); the Python checker and
# ONNX Runtime against avdrl-model forward on the checked-in models (onnx_export_test.sh, skipped
# without node, onnxruntime-node in build/npm or python3-onnx; scripts/test.sh installs the runtime).
avdrl_add_test(avdrl_nn_onnx_test SOURCES onnx_export_test.cc DEPS avdrl_nn_onnx onnx)
add_test(NAME nn_onnx_runtime_test
  COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/onnx_export_test.sh $<TARGET_FILE:avdrl-sim>
          $<TARGET_FILE:avdrl-model> ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR}/npm
          ${CMAKE_CURRENT_BINARY_DIR}/onnx_export)
set_tests_properties(nn_onnx_runtime_test PROPERTIES LABELS onnx TIMEOUT 300 SKIP_RETURN_CODE 77)
