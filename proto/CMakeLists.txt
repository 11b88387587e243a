# Protocol Buffers schema of avdrl: configs, scenarios, models, checkpoints and wire messages.
# Debian 12's protobuf ships no CMake package config, so we use CMake's FindProtobuf and
# protobuf_generate(). Generated headers are included as "proto/<name>.pb.h".
set(AVDRL_PROTO_OUT ${PROJECT_BINARY_DIR}/proto)
file(MAKE_DIRECTORY ${AVDRL_PROTO_OUT})

# The schema files, in dependency order.
set(AVDRL_PROTO_FILES sim.proto model.proto train.proto service.proto run.proto checkpoint.proto wire.proto
    eval.proto sweep.proto)

add_library(avdrl_proto STATIC ${AVDRL_PROTO_FILES})
protobuf_generate(TARGET avdrl_proto LANGUAGE cpp PROTOC_OUT_DIR ${AVDRL_PROTO_OUT})
target_include_directories(avdrl_proto PUBLIC ${PROJECT_BINARY_DIR} ${AVDRL_PROTO_OUT})
target_link_libraries(avdrl_proto PUBLIC protobuf::libprotobuf)
if(AVDRL_SANITIZE)
  target_compile_options(avdrl_proto PRIVATE -fsanitize=${AVDRL_SANITIZE})
endif()
