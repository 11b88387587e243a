// A RunConfig file and --set overrides: the text up to the first line "---" is parsed as the
// config file, each line after it is one --set FIELD=VALUE; the result is validated as avdrl-train
// and avdrl-learner do, and the model spec is built.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_quiet.h"
#include "absl/strings/str_split.h"
#include "common/nn/model_spec.h"
#include "common/rl/config.h"
#include "common/util/proto_io.h"
#include "learner/learner.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string input(reinterpret_cast<const char*>(data), size);
  const size_t split = input.find("\n---\n");
  const std::string text = input.substr(0, split);
  avdrl::proto::RunConfig config;
  if (!avdrl::ParseTextProto(text, "<fuzz>", &config).ok()) return 0;
  avdrl::rl::ConfigOverrides overrides;
  if (split != std::string::npos) {
    for (absl::string_view line : absl::StrSplit(input.substr(split + 5), '\n')) {
      if (!line.empty()) overrides.sets.emplace_back(line);
    }
  }
  if (!avdrl::rl::ApplyConfigOverrides(overrides, "<fuzz>", &config).ok()) return 0;
  if (!avdrl::learner::ValidateServiceConfig(config).ok()) return 0;
  (void)avdrl::nn::MakeModelSpec(config.model());
  return 0;
}
