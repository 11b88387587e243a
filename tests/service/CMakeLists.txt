# End-to-end tests of the service with real avdrl-learner / avdrl-actor processes on 127.0.0.1.
avdrl_add_test(service_test SOURCES service_test.cc DEPS avdrl_learner avdrl_rl LABELS service)
add_dependencies(service_test avdrl-learner avdrl-actor)
avdrl_add_benchmark(service_bench SOURCES service_bench.cc DEPS avdrl_service avdrl_nn)
avdrl_add_test(actor_welcome_test SOURCES actor_welcome_test.cc DEPS avdrl_actor LABELS service)
avdrl_add_test(fake_transport_test SOURCES fake_transport_test.cc
               DEPS avdrl_learner avdrl_actor avdrl_fake_transport avdrl_rl LABELS service)
