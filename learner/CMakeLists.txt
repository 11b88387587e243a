# learner/: the distributed learner (library avdrl_learner and the avdrl-learner binary).
avdrl_add_library(avdrl_learner
  SOURCES
    actor_registry.cc
    learner_server.cc
  PUBLIC_DEPS
    avdrl_service
    avdrl_proto
    spdlog::spdlog
    Threads::Threads
)
