avdrl_add_test(avdrl_nn_test
  SOURCES
    adam_test.cc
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
