# avdrl_rl: rollout batches, GAE, the PPO and imitation updates, rollout collection, configs,
# checkpoints and the one-process trainer; avdrl-train.
# The presets: deploy/configs/<name>.pbtxt, compiled in (reconfigured when one changes). A new
# preset is a new file there and a name here.
set(AVDRL_PRESETS paper paper_baseline paper_sb3 paper_sb3_baseline)
set(AVDRL_PRESET_ENTRIES "")
foreach(name IN LISTS AVDRL_PRESETS)
  set(file ${PROJECT_SOURCE_DIR}/deploy/configs/${name}.pbtxt)
  set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${file})
  file(READ ${file} text)
  string(APPEND AVDRL_PRESET_ENTRIES "    {\"${name}\", R\"avdrl_preset(${text})avdrl_preset\"},\n")
endforeach()
configure_file(presets.cc.in ${CMAKE_CURRENT_BINARY_DIR}/presets.cc @ONLY)

avdrl_add_library(avdrl_rl
  SOURCES
    ${CMAKE_CURRENT_BINARY_DIR}/presets.cc
    checkpoint.cc
    collector.cc
    parallel_collector.cc
    config.cc
    gae.cc
    imitation.cc
    minibatch_gradient.cc
    obs_normalizer.cc
    parallel.cc
    ppo.cc
    rollout.cc
    run_start.cc
    trainer.cc
    training_core.cc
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
    ZLIB::ZLIB
)

avdrl_add_executable(avdrl-train
  SOURCES avdrl_train_main.cc
  DEPS avdrl_rl CLI11::CLI11 spdlog::spdlog
)
