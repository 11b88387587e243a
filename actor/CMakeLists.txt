# actor/: the actor process (library avdrl_actor and the avdrl-actor binary).
avdrl_add_library(avdrl_actor
  SOURCES actor.cc
  PUBLIC_DEPS avdrl_rl avdrl_service avdrl_chunk_codec avdrl_proto spdlog::spdlog Threads::Threads
)
avdrl_add_executable(avdrl-actor
  SOURCES avdrl_actor_main.cc
  DEPS avdrl_actor CLI11::CLI11
)
