// Test helpers for the causal library: a minimal JSON reader (for the worked-example files and our
// tests.json), file paths of the worked examples, and the reader of causality-lab reference cases.
#ifndef AVDRL_TESTS_COMMON_CAUSAL_TEST_UTIL_H_
#define AVDRL_TESTS_COMMON_CAUSAL_TEST_UTIL_H_

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "Eigen/Core"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace avdrl::causal::testing {

// A parsed JSON value (numbers as double).
struct Json {
  enum class Type { kNull, kBool, kNumber, kString, kArray, kObject };
  Type type = Type::kNull;
  bool boolean = false;
  double number = 0.0;
  std::string string;
  std::vector<Json> array;
  std::vector<std::pair<std::string, Json>> object;  // in file order

  // REQUIRES: type == kObject and the key exists (aborts otherwise, with the key in the message).
  const Json& operator[](absl::string_view key) const;
  bool Has(absl::string_view key) const;
};

absl::StatusOr<Json> ParseJson(absl::string_view text);

// The worked ICD examples: AVDRL_SOURCE_DIR "/tests/data/icd/" + name (tests/data/icd/README.md).
std::string IcdExamplePath(absl::string_view name);
// Our own test data: AVDRL_SOURCE_DIR "/tests/common/causal/data/" + name.
std::string TestDataPath(absl::string_view name);

// One case of tests/common/causal/data/reference_cases.txt: an input and causality-lab's output.
struct ReferenceCase {
  std::string name;
  std::string kind;  // icd_oracle, icd_corr, tsicd_series, tsicd_corr
  int nodes = 0;     // observed nodes (ICD)
  int vars = 0;      // TS-ICD variables per slice
  int window = 0;    // TS-ICD slices
  std::int64_t n = 0;
  double alpha = 0.0;
  bool selection_bias = true;
  int dag_nodes = 0;
  std::vector<std::pair<int, int>> dag_edges;
  // CORR (nodes x nodes; for tsicd_corr the unrolled window's, (vars * window) squared),
  // ATTENTION (nodes x T) or SERIES (steps x vars).
  Eigen::MatrixXd matrix;
  std::string matrix_kind;  // CORR, ATTENTION, SERIES or empty
  std::vector<std::int64_t> counts;
  Eigen::MatrixXi pag;
};

absl::StatusOr<std::vector<ReferenceCase>> ReadReferenceCases(const std::string& path);

}  // namespace avdrl::causal::testing

#endif  // AVDRL_TESTS_COMMON_CAUSAL_TEST_UTIL_H_
