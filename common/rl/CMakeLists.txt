# avdrl_rl: rollout batches, GAE, the PPO and imitation updates, rollout collection, configs,
# checkpoints and the one-process trainer; avdrl-train.
avdrl_add_library(avdrl_rl
  SOURCES
    checkpoint.cc
    collector.cc
    config.cc
    gae.cc
    imitation.cc
    minibatch_gradient.cc
    parallel.cc
    ppo.cc
    rollout.cc
    run_start.cc
    trainer.cc
  PUBLIC_DEPS
    avdrl_nn
    avdrl_sim
    avdrl_util
    avdrl_proto
    absl::status
    absl::statusor
    absl::strings
    absl::str_format
    spdlog::spdlog
    Threads::Threads
)

avdrl_add_executable(avdrl-train
  SOURCES avdrl_train_main.cc
  DEPS avdrl_rl CLI11::CLI11 spdlog::spdlog
)
