# Prometheus (the metrics model and text format) and civetweb (its HTTP server), from Debian's
# prometheus-cpp-dev / libcivetweb-dev. GLOBAL: the learner and actor folders link them too.
find_package(prometheus-cpp CONFIG REQUIRED GLOBAL)
find_package(civetweb CONFIG REQUIRED GLOBAL)

avdrl_add_library(avdrl_service
  SOURCES
    chunk.cc
    control_client.cc
    endpoint.cc
    messages.cc
    metrics_http.cc
    curve_keys.cc
    curve_server.cc
    service_metrics.cc
    transport.cc
  PUBLIC_DEPS
    avdrl_proto
    avdrl_util
    cppzmq
    absl::status
    absl::statusor
    absl::strings
    spdlog::spdlog
    prometheus-cpp::core
  PRIVATE_DEPS
    civetweb::civetweb-cpp
    absl::str_format
)

# The chunk codec (chunk_codec.h): a rollout batch to and from the wire's TrajectoryChunk. Apart
# from avdrl_service, which knows nothing of rollouts.
avdrl_add_library(avdrl_chunk_codec
  SOURCES chunk_codec.cc
  PUBLIC_DEPS avdrl_rl avdrl_proto
)

# avdrl-keygen: writes a CURVE key pair (NAME.key, NAME.pub).
avdrl_add_executable(avdrl-keygen
  SOURCES avdrl_keygen_main.cc
  DEPS avdrl_service CLI11::CLI11
)

# The in-memory transport (fake_transport.h) for tests of the actor and the learner.
avdrl_add_library(avdrl_fake_transport
  SOURCES fake_transport.cc
  PUBLIC_DEPS avdrl_service
)
