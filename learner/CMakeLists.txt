# learner/: the distributed learner (library avdrl_learner and the avdrl-learner binary).

avdrl_add_library(avdrl_learner
  SOURCES
    actor_registry.cc
    batch_assembler.cc
    learner.cc
    learner_report.cc
    learner_server.cc
    status_client.cc
  PUBLIC_DEPS
    avdrl_rl
    avdrl_service
    avdrl_chunk_codec
    avdrl_proto
    spdlog::spdlog
    Threads::Threads
)
avdrl_add_executable(avdrl-learner
  SOURCES avdrl_learner_main.cc
  DEPS avdrl_learner CLI11::CLI11
)
