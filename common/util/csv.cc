#include "common/util/csv.h"

#include <cmath>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"

namespace avdrl {

int CsvTable::Column(absl::string_view name) const {
  for (size_t i = 0; i < header.size(); ++i) {
    if (header[i] == name) return static_cast<int>(i);
  }
  return -1;
}

absl::StatusOr<CsvTable> ParseNumericCsv(absl::string_view text, const std::string& source_name,
                                         bool has_header, bool allow_non_finite) {
  CsvTable table;
  bool need_header = has_header;
  size_t width = 0;
  int line_no = 0;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.remove_suffix(1);
    if (absl::StripAsciiWhitespace(line).empty()) continue;
    std::vector<absl::string_view> cells = absl::StrSplit(line, ',');
    if (need_header) {
      for (absl::string_view c : cells) {
        table.header.emplace_back(absl::StripAsciiWhitespace(c));
      }
      width = cells.size();
      need_header = false;
      continue;
    }
    if (width == 0) width = cells.size();
    if (cells.size() != width) {
      return absl::InvalidArgumentError(absl::StrCat(source_name, ": line ", line_no, " has ",
                                                     cells.size(), " columns, expected ", width));
    }
    std::vector<double> row(cells.size());
    for (size_t c = 0; c < cells.size(); ++c) {
      const absl::string_view cell = absl::StripAsciiWhitespace(cells[c]);
      if (!absl::SimpleAtod(cell, &row[c])) {
        return absl::InvalidArgumentError(
            absl::StrCat(source_name, ": line ", line_no, " column ", c + 1, ": '", cell,
                         "' is not a number"));
      }
      if (!allow_non_finite && !std::isfinite(row[c])) {
        return absl::InvalidArgumentError(absl::StrCat(source_name, ": line ", line_no,
                                                       " column ", c + 1, ": '", cell,
                                                       "' is not a finite number"));
      }
    }
    table.rows.push_back(std::move(row));
  }
  if (has_header && table.header.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(source_name, ": empty file (no header row)"));
  }
  return table;
}

absl::StatusOr<CsvTable> ReadNumericCsv(const std::string& path, bool has_header,
                                        bool allow_non_finite) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseNumericCsv(*text, path, has_header, allow_non_finite);
}

std::string FormatDouble17(double v) {
  if (std::isnan(v)) return "nan";
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  return absl::StrFormat("%.17g", v);
}

}  // namespace avdrl
