// The CSV readers: numeric tables (metrics.csv, causal data: util::ParseNumericCsv, with and
// without a header) and replay action files (sim::ParseActionsCsv). The first byte picks one.
#include <cstddef>
#include <cstdint>
#include <string>

#include "fuzz/fuzz_quiet.h"
#include "common/sim/replay.h"
#include "common/util/csv.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  if (size == 0) return 0;
  const std::string text(reinterpret_cast<const char*>(data) + 1, size - 1);
  switch (data[0] % 3) {
    case 0: (void)avdrl::ParseNumericCsv(text, "<fuzz>", true); break;
    case 1: (void)avdrl::ParseNumericCsv(text, "<fuzz>", false, false); break;
    default: (void)avdrl::sim::ParseActionsCsv(text, "<fuzz>"); break;
  }
  return 0;
}
