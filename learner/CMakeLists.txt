# learner/: the distributed learner (library avdrl_learner and the avdrl-learner binary).

# The presets of deploy/configs/, compiled in (reconfigured when they change).
set(AVDRL_PRESET_DIR ${PROJECT_SOURCE_DIR}/deploy/configs)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS
             ${AVDRL_PRESET_DIR}/paper.pbtxt ${AVDRL_PRESET_DIR}/paper_baseline.pbtxt)
file(READ ${AVDRL_PRESET_DIR}/paper.pbtxt AVDRL_PRESET_PAPER)
file(READ ${AVDRL_PRESET_DIR}/paper_baseline.pbtxt AVDRL_PRESET_PAPER_BASELINE)
configure_file(presets.cc.in ${CMAKE_CURRENT_BINARY_DIR}/presets.cc @ONLY)

avdrl_add_library(avdrl_learner
  SOURCES
    actor_registry.cc
    learner.cc
    learner_server.cc
    ${CMAKE_CURRENT_BINARY_DIR}/presets.cc
    status_client.cc
  PUBLIC_DEPS
    avdrl_rl
    avdrl_service
    avdrl_proto
    spdlog::spdlog
    Threads::Threads
)
avdrl_add_executable(avdrl-learner
  SOURCES avdrl_learner_main.cc
  DEPS avdrl_learner CLI11::CLI11
)
