// A scenario file (avdrl-sim replay --scenario): parsed, its scene built and replayed for a few
// policy steps.
#include <cstddef>
#include <cstdint>
#include <sstream>
#include <string>
#include <vector>

#include "fuzz/fuzz_quiet.h"
#include "common/sim/replay.h"
#include "common/util/proto_io.h"
#include "proto/sim.pb.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  avdrl::proto::Scenario scenario;
  const std::string text(reinterpret_cast<const char*>(data), size);
  if (!avdrl::ParseTextProto(text, "<fuzz>", &scenario).ok()) return 0;
  if (scenario.vehicles_size() > 64) return 0;  // keep an input's run short
  const std::vector<avdrl::sim::EgoAction> actions = {{0.5, 0.0}, {-1.0, 0.2}, {1.0, -0.3}};
  std::ostringstream states, obs;
  (void)avdrl::sim::Replay(scenario, actions, states, &obs);
  return 0;
}
