// Numeric CSV tables: a header row of column names, then rows of numbers.
#ifndef AVDRL_COMMON_UTIL_CSV_H_
#define AVDRL_COMMON_UTIL_CSV_H_

#include <string>
#include "absl/strings/string_view.h"
#include <vector>

#include "absl/status/statusor.h"

namespace avdrl {

struct CsvTable {
  std::vector<std::string> header;         // empty when read without a header
  std::vector<std::vector<double>> rows;   // every row has the same number of columns

  // Index of a header column, or -1.
  int Column(absl::string_view name) const;
};

// Parses CSV text. With `has_header`, the first non-empty line names the columns. Every value must
// parse as a number ("inf", "-inf" and "nan" are accepted; use `allow_non_finite` = false to reject
// them). Errors name the line and column. Blank lines are skipped; a trailing "\r" is ignored.
absl::StatusOr<CsvTable> ParseNumericCsv(absl::string_view text, const std::string& source_name,
                                         bool has_header, bool allow_non_finite = true);
absl::StatusOr<CsvTable> ReadNumericCsv(const std::string& path, bool has_header,
                                        bool allow_non_finite = true);

// Formats a double with 17 significant digits (round-trips exactly); "inf"/"-inf"/"nan".
std::string FormatDouble17(double v);

}  // namespace avdrl

#endif  // AVDRL_COMMON_UTIL_CSV_H_
