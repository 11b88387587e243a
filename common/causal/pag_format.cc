#include "common/causal/pag_format.h"

#include <cstdio>
#include <cstdlib>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "absl/strings/str_split.h"

namespace avdrl::causal {
namespace {

void RequireNames(const Pag& pag, const std::vector<std::string>& names) {
  if (static_cast<int>(names.size()) != pag.num_nodes()) {
    std::fprintf(stderr, "PAG format: %zu names for %d nodes\n", names.size(), pag.num_nodes());
    std::abort();
  }
}

char LeftSymbol(Mark m) {
  switch (m) {
    case Mark::kCircle: return 'o';
    case Mark::kArrow: return '<';
    case Mark::kTail: return '-';
    case Mark::kNone: break;
  }
  std::fprintf(stderr, "EdgeSymbol: no mark\n");
  std::abort();
}

char RightSymbol(Mark m) {
  switch (m) {
    case Mark::kCircle: return 'o';
    case Mark::kArrow: return '>';
    case Mark::kTail: return '-';
    case Mark::kNone: break;
  }
  std::fprintf(stderr, "EdgeSymbol: no mark\n");
  std::abort();
}

const char* DotArrow(Mark m) {
  switch (m) {
    case Mark::kCircle: return "odot";
    case Mark::kArrow: return "normal";
    case Mark::kTail:
    case Mark::kNone: break;
  }
  return "none";
}

std::string DotQuote(absl::string_view s) {
  return absl::StrCat("\"", absl::StrReplaceAll(s, {{"\\", "\\\\"}, {"\"", "\\\""}}), "\"");
}

}  // namespace

std::string EdgeSymbol(Mark at_left, Mark at_right) {
  return std::string{LeftSymbol(at_left), '-', RightSymbol(at_right)};
}

std::string EdgeColor(Mark at_left, Mark at_right) {
  if (at_left == Mark::kCircle && at_right == Mark::kCircle) return "red";
  if ((at_left == Mark::kArrow && at_right == Mark::kTail) ||
      (at_left == Mark::kTail && at_right == Mark::kArrow)) {
    return "black";
  }
  if (at_left == Mark::kArrow && at_right == Mark::kArrow) return "blue";
  if (at_left == Mark::kTail && at_right == Mark::kTail) return "blueviolet";
  return "limegreen";
}

std::vector<std::string> PagEdgeLines(const Pag& pag, const std::vector<std::string>& names) {
  RequireNames(pag, names);
  std::vector<std::string> lines;
  for (int i = 0; i < pag.num_nodes(); ++i) {
    for (int j = i + 1; j < pag.num_nodes(); ++j) {
      if (!pag.Adjacent(i, j)) continue;
      lines.push_back(
          absl::StrCat(names[i], " ", EdgeSymbol(pag.MarkAt(j, i), pag.MarkAt(i, j)), " ", names[j]));
    }
  }
  return lines;
}

std::string PagToText(const Pag& pag, const std::vector<std::string>& names) {
  std::string out;
  for (const std::string& line : PagEdgeLines(pag, names)) absl::StrAppend(&out, line, "\n");
  return out;
}

std::string PagToCsv(const Pag& pag, const std::vector<std::string>& names) {
  RequireNames(pag, names);
  std::string out = absl::StrCat("# ", absl::StrJoin(names, " "), "\n");
  for (int i = 0; i < pag.num_nodes(); ++i) {
    std::vector<int> row(pag.num_nodes());
    for (int j = 0; j < pag.num_nodes(); ++j) row[j] = static_cast<int>(pag.MarkAt(i, j));
    absl::StrAppend(&out, absl::StrJoin(row, ","), "\n");
  }
  return out;
}

std::string PagToDot(const Pag& pag, const std::vector<std::string>& names,
                     absl::string_view graph_name) {
  RequireNames(pag, names);
  std::string out = absl::StrCat("digraph ", DotQuote(graph_name), " {\n",
                                 "  node [shape=ellipse, fontname=\"Helvetica\"];\n",
                                 "  edge [dir=both, arrowsize=1.0];\n");
  for (const std::string& name : names) absl::StrAppend(&out, "  ", DotQuote(name), ";\n");
  for (int i = 0; i < pag.num_nodes(); ++i) {
    for (int j = i + 1; j < pag.num_nodes(); ++j) {
      if (!pag.Adjacent(i, j)) continue;
      const Mark at_i = pag.MarkAt(j, i);
      const Mark at_j = pag.MarkAt(i, j);
      absl::StrAppend(&out, "  ", DotQuote(names[i]), " -> ", DotQuote(names[j]),
                      " [arrowtail=", DotArrow(at_i), ", arrowhead=", DotArrow(at_j),
                      ", color=", EdgeColor(at_i, at_j), ", tooltip=",
                      DotQuote(absl::StrCat(names[i], " ", EdgeSymbol(at_i, at_j), " ", names[j])),
                      "];\n");
    }
  }
  absl::StrAppend(&out, "}\n");
  return out;
}

absl::StatusOr<NamedPag> ParsePagCsv(absl::string_view text) {
  std::vector<absl::string_view> lines = absl::StrSplit(text, '\n', absl::SkipWhitespace());
  if (lines.empty() || !absl::StartsWith(lines[0], "# ")) {
    return absl::InvalidArgumentError("PAG CSV: the first line must be '# ' and the node names");
  }
  std::vector<std::string> names =
      absl::StrSplit(lines[0].substr(2), ' ', absl::SkipWhitespace());
  const int n = static_cast<int>(names.size());
  if (static_cast<int>(lines.size()) - 1 != n) {
    return absl::InvalidArgumentError(absl::StrCat("PAG CSV: ", n, " names but ",
                                                   lines.size() - 1, " matrix rows"));
  }
  Eigen::MatrixXi m(n, n);
  for (int i = 0; i < n; ++i) {
    std::vector<absl::string_view> cells = absl::StrSplit(lines[i + 1], ',');
    if (static_cast<int>(cells.size()) != n) {
      return absl::InvalidArgumentError(absl::StrCat("PAG CSV: row ", i + 1, " has ", cells.size(),
                                                     " cells, expected ", n));
    }
    for (int j = 0; j < n; ++j) {
      if (!absl::SimpleAtoi(absl::StripAsciiWhitespace(cells[j]), &m(i, j))) {
        return absl::InvalidArgumentError(absl::StrCat("PAG CSV: row ", i + 1, " cell ", j + 1,
                                                       " ('", cells[j], "') is not an integer"));
      }
    }
  }
  absl::StatusOr<Pag> pag = Pag::FromAdjacencyMatrix(m);
  if (!pag.ok()) return pag.status();
  return NamedPag{std::move(names), *std::move(pag)};
}

}  // namespace avdrl::causal
