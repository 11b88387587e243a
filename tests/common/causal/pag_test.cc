#include "common/causal/pag.h"

#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "common/causal/pag_format.h"

namespace avdrl::causal {
namespace {

TEST(CausalPagTest, StoresTheMarkAtEachEnd) {
  Pag pag(3);
  EXPECT_FALSE(pag.Adjacent(0, 1));
  EXPECT_EQ(pag.MarkAt(0, 1), Mark::kNone);
  pag.AddEdge(0, 1, Mark::kTail, Mark::kArrow);  // 0 --> 1
  EXPECT_TRUE(pag.Adjacent(0, 1));
  EXPECT_TRUE(pag.Adjacent(1, 0));
  EXPECT_EQ(pag.MarkAt(0, 1), Mark::kArrow);  // mark at 1
  EXPECT_EQ(pag.MarkAt(1, 0), Mark::kTail);   // mark at 0
  EXPECT_TRUE(pag.IsParent(0, 1));
  EXPECT_FALSE(pag.IsParent(1, 0));
  EXPECT_TRUE(pag.IsPossibleParent(0, 1));
  EXPECT_FALSE(pag.IsPossibleParent(1, 0));
  pag.SetMark(1, 0, Mark::kCircle);  // 0 o-> 1
  EXPECT_TRUE(pag.IsEdge(0, 1, Mark::kCircle, Mark::kArrow));
  EXPECT_TRUE(pag.IsPossibleParent(0, 1));
  pag.RemoveEdge(1, 0);
  EXPECT_FALSE(pag.Adjacent(0, 1));
  EXPECT_EQ(pag.NumEdges(), 0);
}

TEST(CausalPagTest, CompleteResetNeighborsAndMarkSets) {
  Pag pag = Pag::Complete(4, Mark::kCircle);
  EXPECT_EQ(pag.NumEdges(), 6);
  EXPECT_EQ(pag.Neighbors(2), (std::vector<int>{0, 1, 3}));
  pag.SetMark(0, 2, Mark::kArrow);
  pag.SetMark(3, 2, Mark::kTail);
  EXPECT_EQ(pag.NodesWithMarkAt(2, Mark::kArrow), (std::vector<int>{0}));
  EXPECT_EQ(pag.NodesWithMarkAt(2, Mark::kTail), (std::vector<int>{3}));
  EXPECT_EQ(pag.NodesWithMarkAt(2, Mark::kCircle), (std::vector<int>{1}));
  pag.ResetMarks(Mark::kCircle);
  EXPECT_EQ(pag, Pag::Complete(4, Mark::kCircle));
}

// The reference's per-node mark sets, in Python's order (checked with causality-lab on CPython
// 3.11): adding 0-11, 0-7, 0-5, 0-4, 0-3 grows node 0's circle set to 32 slots, where 3 lands in
// slot 3; with 5 moved to the tail set (a dummy in slot 5), rewriting 3's unchanged circle puts it
// into that later dummy, behind 4.
TEST(CausalPagTest, MarkSetsIterateInPythonsOrder) {
  Pag pag(12);
  for (int u : {11, 7, 5, 4, 3}) pag.AddEdge(0, u, Mark::kCircle, Mark::kCircle);
  EXPECT_EQ(pag.MarkSet(0, Mark::kCircle).Elements(), (std::vector<int>{3, 4, 5, 7, 11}));
  pag.SetMark(5, 0, Mark::kTail);
  EXPECT_EQ(pag.MarkSet(0, Mark::kCircle).Elements(), (std::vector<int>{3, 4, 7, 11}));
  pag.SetMark(3, 0, Mark::kCircle);
  EXPECT_EQ(pag.MarkSet(0, Mark::kCircle).Elements(), (std::vector<int>{4, 3, 7, 11}));
  EXPECT_EQ(pag.MarkSet(0, Mark::kTail).Elements(), (std::vector<int>{5}));
  EXPECT_EQ(pag.AdjacentSet(0).Elements(), (std::vector<int>{3, 4, 5, 7, 11}));
  EXPECT_EQ(pag.Neighbors(0), (std::vector<int>{3, 4, 5, 7, 11}));
  pag.RemoveEdge(0, 4);
  EXPECT_EQ(pag.MarkSet(0, Mark::kCircle).Elements(), (std::vector<int>{3, 7, 11}));
  EXPECT_EQ(pag.MarkSet(4, Mark::kCircle).Elements(), (std::vector<int>{}));
}

// causality-lab's matrix convention (and pcalg's): M(i, j) is the mark at j.
TEST(CausalPagTest, AdjacencyMatrixIsMarkAtColumnAndRoundTrips) {
  Pag pag(3);
  pag.AddEdge(0, 1, Mark::kTail, Mark::kArrow);    // 0 --> 1
  pag.AddEdge(1, 2, Mark::kCircle, Mark::kArrow);  // 1 o-> 2
  Eigen::MatrixXi expected(3, 3);
  expected << 0, 2, 0,  //
      3, 0, 2,          //
      0, 1, 0;
  EXPECT_EQ(pag.AdjacencyMatrix(), expected);
  absl::StatusOr<Pag> back = Pag::FromAdjacencyMatrix(expected);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(*back, pag);
}

TEST(CausalPagTest, FromAdjacencyMatrixRejectsBadMatrices) {
  EXPECT_EQ(Pag::FromAdjacencyMatrix(Eigen::MatrixXi::Zero(2, 3)).status().code(),
            absl::StatusCode::kInvalidArgument);
  Eigen::MatrixXi half = Eigen::MatrixXi::Zero(2, 2);
  half(0, 1) = 2;  // a mark at one end only
  EXPECT_EQ(Pag::FromAdjacencyMatrix(half).status().code(), absl::StatusCode::kInvalidArgument);
  Eigen::MatrixXi code = Eigen::MatrixXi::Zero(2, 2);
  code(0, 1) = 4;
  code(1, 0) = 1;
  EXPECT_EQ(Pag::FromAdjacencyMatrix(code).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(CausalPagFormatTest, EdgeSymbolsAndColours) {
  EXPECT_EQ(EdgeSymbol(Mark::kCircle, Mark::kCircle), "o-o");
  EXPECT_EQ(EdgeSymbol(Mark::kCircle, Mark::kArrow), "o->");
  EXPECT_EQ(EdgeSymbol(Mark::kArrow, Mark::kCircle), "<-o");
  EXPECT_EQ(EdgeSymbol(Mark::kTail, Mark::kArrow), "-->");
  EXPECT_EQ(EdgeSymbol(Mark::kArrow, Mark::kArrow), "<->");
  EXPECT_EQ(EdgeSymbol(Mark::kTail, Mark::kTail), "---");
  EXPECT_EQ(EdgeSymbol(Mark::kCircle, Mark::kTail), "o--");
  EXPECT_EQ(EdgeColor(Mark::kCircle, Mark::kCircle), "red");
  EXPECT_EQ(EdgeColor(Mark::kCircle, Mark::kArrow), "limegreen");
  EXPECT_EQ(EdgeColor(Mark::kArrow, Mark::kCircle), "limegreen");
  EXPECT_EQ(EdgeColor(Mark::kArrow, Mark::kArrow), "blue");
  EXPECT_EQ(EdgeColor(Mark::kTail, Mark::kArrow), "black");
  EXPECT_EQ(EdgeColor(Mark::kArrow, Mark::kTail), "black");
  EXPECT_EQ(EdgeColor(Mark::kTail, Mark::kTail), "blueviolet");
  EXPECT_EQ(EdgeColor(Mark::kCircle, Mark::kTail), "limegreen");
}

// The spec's case (a): every colour at once.
Pag AllColours() {
  // A B C D E F
  Pag pag(6);
  pag.AddEdge(0, 1, Mark::kCircle, Mark::kCircle);  // A o-o B
  pag.AddEdge(1, 2, Mark::kCircle, Mark::kArrow);   // B o-> C
  pag.AddEdge(2, 3, Mark::kArrow, Mark::kArrow);    // C <-> D
  pag.AddEdge(4, 3, Mark::kCircle, Mark::kArrow);   // E o-> D
  pag.AddEdge(3, 5, Mark::kTail, Mark::kArrow);     // D --> F
  return pag;
}

TEST(CausalPagFormatTest, TextCsvAndDot) {
  const std::vector<std::string> names = {"A", "B", "C", "D", "E", "F"};
  const Pag pag = AllColours();
  EXPECT_EQ(PagToText(pag, names), "A o-o B\nB o-> C\nC <-> D\nD <-o E\nD --> F\n");
  const std::string csv = PagToCsv(pag, names);
  EXPECT_EQ(csv.substr(0, csv.find('\n')), "# A B C D E F");
  absl::StatusOr<NamedPag> parsed = ParsePagCsv(csv);
  ASSERT_TRUE(parsed.ok()) << parsed.status();
  EXPECT_EQ(parsed->names, names);
  EXPECT_EQ(parsed->pag, pag);
  const std::string dot = PagToDot(pag, names);
  EXPECT_NE(dot.find("\"A\" -> \"B\" [arrowtail=odot, arrowhead=odot, color=red"), std::string::npos);
  EXPECT_NE(dot.find("\"B\" -> \"C\" [arrowtail=odot, arrowhead=normal, color=limegreen"),
            std::string::npos);
  EXPECT_NE(dot.find("\"C\" -> \"D\" [arrowtail=normal, arrowhead=normal, color=blue"),
            std::string::npos);
  EXPECT_NE(dot.find("\"D\" -> \"E\" [arrowtail=normal, arrowhead=odot, color=limegreen"),
            std::string::npos);
  EXPECT_NE(dot.find("\"D\" -> \"F\" [arrowtail=none, arrowhead=normal, color=black"),
            std::string::npos);
  EXPECT_NE(dot.find("dir=both"), std::string::npos);
}

TEST(CausalPagFormatTest, ParsePagCsvRejectsMalformedText) {
  EXPECT_EQ(ParsePagCsv("0,1\n1,0\n").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParsePagCsv("# A B\n0,1\n").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParsePagCsv("# A B\n0,x\n1,0\n").status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_EQ(ParsePagCsv("# A B\n0,1,0\n1,0\n").status().code(),
            absl::StatusCode::kInvalidArgument);
}

}  // namespace
}  // namespace avdrl::causal
