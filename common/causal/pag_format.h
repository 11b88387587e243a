// Text, CSV and Graphviz forms of a PAG.
//
//  - Edge text: one edge per line, "A o-> B", for node pairs i < j in node order; the left symbol is
//    the mark at A (o circle, < arrowhead, - tail), the right one the mark at B (o, >, -).
//  - CSV (pag.csv): the line "# " followed by the node names separated by spaces, then one matrix
//    row per line, comma-separated, M(i, j) = mark code at j (0 none, 1 circle, 2 arrowhead, 3 tail).
//  - DOT: a digraph with dir=both edges; circles are drawn as "odot", arrowheads as "normal", tails
//    as no mark; colours as causality-lab's drawing: o-o red, --> black, <-> blue, --- blueviolet,
//    anything else (o->, o--) limegreen.
#ifndef AVDRL_COMMON_CAUSAL_PAG_FORMAT_H_
#define AVDRL_COMMON_CAUSAL_PAG_FORMAT_H_

#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"
#include "common/causal/pag.h"

namespace avdrl::causal {

// "o->" etc. for the marks at the two ends. REQUIRES: neither mark is kNone.
std::string EdgeSymbol(Mark at_left, Mark at_right);

// causality-lab's colour for an edge type (Graphviz/X11 colour names).
std::string EdgeColor(Mark at_left, Mark at_right);

// REQUIRES (all): names.size() == pag.num_nodes().
std::vector<std::string> PagEdgeLines(const Pag& pag, const std::vector<std::string>& names);
std::string PagToText(const Pag& pag, const std::vector<std::string>& names);
std::string PagToCsv(const Pag& pag, const std::vector<std::string>& names);
std::string PagToDot(const Pag& pag, const std::vector<std::string>& names,
                     absl::string_view graph_name = "PAG");

struct NamedPag {
  std::vector<std::string> names;
  Pag pag;
};

// Parses PagToCsv's format. InvalidArgument for a missing "# " header, a row count or width that
// does not match the names, a non-integer cell, or an invalid matrix (see Pag::FromAdjacencyMatrix).
absl::StatusOr<NamedPag> ParsePagCsv(absl::string_view text);

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_PAG_FORMAT_H_
