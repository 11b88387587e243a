// Included by every harness: protobuf's parse warnings (invalid UTF-8 in a string field) and
// spdlog's lines would flood the fuzzer's output and slow it down; they say nothing a crash would.
#ifndef AVDRL_FUZZ_FUZZ_QUIET_H_
#define AVDRL_FUZZ_FUZZ_QUIET_H_

#include "google/protobuf/stubs/logging.h"
#include "spdlog/spdlog.h"

namespace avdrl::fuzz {
inline const bool kQuiet = [] {
  google::protobuf::SetLogHandler(nullptr);
  spdlog::set_level(spdlog::level::off);
  return true;
}();
}  // namespace avdrl::fuzz

#endif  // AVDRL_FUZZ_FUZZ_QUIET_H_
