// The orientation rules on causality-lab's own unit cases (unit_tests/graphical_models), small cases
// for R0-R4, and random PAGs of 9-16 nodes on which causality-lab's result, marks and the order of
// every mark set, was recorded (data/rule_cases.txt).
#include "common/causal/orientation.h"

#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"
#include "gtest/gtest.h"
#include "tests/common/causal/test_util.h"

namespace avdrl::causal {
namespace {

constexpr Mark o = Mark::kCircle;
constexpr Mark a = Mark::kArrow;
constexpr Mark t = Mark::kTail;

// The 10-node graph of the reference's uncovered-path test.
Pag UncoveredPathGraph() {
  Pag pag(10);
  pag.AddEdge(3, 4, o, o);
  pag.AddEdge(4, 5, o, a);
  pag.AddEdge(4, 6, o, o);
  pag.AddEdge(5, 0, o, o);
  pag.AddEdge(0, 8, o, o);
  pag.AddEdge(8, 1, o, a);
  pag.AddEdge(1, 2, o, o);
  pag.AddEdge(2, 9, o, o);
  pag.AddEdge(7, 5, o, o);
  pag.AddEdge(7, 8, o, o);
  pag.AddEdge(5, 8, o, o);
  return pag;
}

TEST(CausalUncoveredPathTest, ReferenceCases) {
  EXPECT_FALSE(FindUncoveredPath(Pag::Complete(10, o), 3, 9, 4, 2).has_value());
  Pag pag = UncoveredPathGraph();
  EXPECT_EQ(FindUncoveredPath(pag, 3, 9, 4, 2), (std::vector<int>{4, 5, 8, 1, 2}));
  const EdgeCondition circle = [&pag](int u, int v) { return pag.IsEdge(u, v, o, o); };
  EXPECT_FALSE(FindUncoveredPath(pag, 3, 9, 4, 2, circle).has_value());
  const EdgeCondition possible_parent = [&pag](int u, int v) { return pag.IsPossibleParent(u, v); };
  EXPECT_EQ(FindUncoveredPath(pag, 3, 9, 4, 2, possible_parent), (std::vector<int>{4, 5, 8, 1, 2}));
  pag.SetMark(5, 8, t);  // a tail at 8 on 5-8
  EXPECT_FALSE(FindUncoveredPath(pag, 3, 9, 4, 2, possible_parent).has_value());
  // The reference's special case: equal neighbours return at once, unchecked.
  EXPECT_EQ(FindUncoveredPath(pag, 3, 9, 7, 7), (std::vector<int>{7}));
}

Pag Cycle(int n) {
  Pag pag(n);
  for (int i = 0; i < n; ++i) pag.AddEdge(i, (i + 1) % n, o, o);
  return pag;
}

TEST(CausalRule5Test, CircleCyclesBecomeUndirected) {
  for (int n : {4, 5}) {
    Pag pag = Cycle(n);
    EXPECT_TRUE(OrientRule5(&pag));
    for (int i = 0; i < n; ++i) EXPECT_TRUE(pag.IsEdge(i, (i + 1) % n, t, t)) << n << " " << i;
  }
}

TEST(CausalRule5Test, PartiallyTriangulatedCycle) {
  Pag pag = Cycle(5);
  pag.AddEdge(2, 4, o, o);  // triangle 2, 3, 4
  EXPECT_TRUE(OrientRule5(&pag));
  EXPECT_TRUE(pag.IsEdge(0, 1, t, t));
  EXPECT_TRUE(pag.IsEdge(1, 2, t, t));
  EXPECT_TRUE(pag.IsEdge(2, 3, o, o));
  EXPECT_TRUE(pag.IsEdge(3, 4, o, o));
  EXPECT_TRUE(pag.IsEdge(4, 0, t, t));
  EXPECT_TRUE(pag.IsEdge(2, 4, t, t));
}

TEST(CausalRule5Test, TriangulatedCycleIsUnchanged) {
  Pag pag = Cycle(5);
  pag.AddEdge(2, 4, o, o);
  pag.AddEdge(2, 0, o, o);
  const Pag before = pag;
  EXPECT_FALSE(OrientRule5(&pag));
  EXPECT_EQ(pag, before);
}

TEST(CausalRule6Test, TailsSpreadFromAnUndirectedEdge) {
  Pag pag(5);
  pag.AddEdge(0, 1, t, t);
  pag.AddEdge(1, 2, o, t);
  pag.AddEdge(1, 3, o, a);
  pag.AddEdge(1, 4, o, o);
  EXPECT_TRUE(OrientRule6(&pag));
  EXPECT_TRUE(pag.IsEdge(1, 2, t, t));
  EXPECT_TRUE(pag.IsEdge(1, 3, t, a));
  EXPECT_TRUE(pag.IsEdge(1, 4, t, o));
}

TEST(CausalRule6Test, AfterRule5OnAChordedCycle) {
  Pag pag = Cycle(5);
  pag.AddEdge(2, 4, o, o);
  OrientRule5(&pag);
  EXPECT_TRUE(OrientRule6(&pag));
  EXPECT_TRUE(pag.IsEdge(2, 3, t, o));
  EXPECT_TRUE(pag.IsEdge(4, 3, t, o));
}

TEST(CausalRule7Test, TailFromAPartiallyUndirectedEdge) {
  Pag pag(5);
  pag.AddEdge(0, 1, t, o);
  pag.AddEdge(1, 2, o, t);
  pag.AddEdge(1, 3, o, a);
  pag.AddEdge(1, 4, o, o);
  EXPECT_TRUE(OrientRule7(&pag));
  EXPECT_TRUE(pag.IsEdge(1, 2, t, t));
  EXPECT_TRUE(pag.IsEdge(1, 3, t, a));
  EXPECT_TRUE(pag.IsEdge(1, 4, t, o));
  // 2 --o 1 is an antecedent too (its tail at 2), so 0-1 gets a tail at 1 as in the reference.
  EXPECT_TRUE(pag.IsEdge(0, 1, t, t));
}

TEST(CausalRule8Test, BothAntecedents) {
  for (Mark at_1 : {a, o}) {
    Pag pag(3);
    pag.AddEdge(0, 1, t, at_1);
    pag.AddEdge(1, 2, t, a);
    pag.AddEdge(0, 2, o, a);
    EXPECT_TRUE(OrientRule8(&pag));
    EXPECT_TRUE(pag.IsEdge(0, 2, t, a));
  }
}

TEST(CausalRule9Test, UncoveredPotentiallyDirectedPath) {
  Pag pag(5);
  pag.AddEdge(0, 1, o, a);
  pag.AddEdge(0, 2, o, o);
  pag.AddEdge(2, 3, o, a);
  pag.AddEdge(3, 4, o, o);
  pag.AddEdge(4, 1, o, o);
  EXPECT_TRUE(OrientRule9(&pag));
  EXPECT_TRUE(OrientRule9(&pag));
  EXPECT_TRUE(pag.IsEdge(0, 1, t, a));
  EXPECT_TRUE(pag.IsEdge(0, 2, o, o));
  EXPECT_TRUE(pag.IsEdge(2, 3, t, a));
  EXPECT_TRUE(pag.IsEdge(3, 4, o, o));
  EXPECT_TRUE(pag.IsEdge(4, 1, o, o));
}

TEST(CausalRule9Test, ArrowheadBreaksThePath) {
  Pag pag(5);
  pag.AddEdge(0, 1, o, a);
  pag.AddEdge(0, 2, o, o);
  pag.AddEdge(2, 3, o, a);
  pag.AddEdge(3, 4, a, o);  // an arrowhead into 3
  pag.AddEdge(4, 1, o, o);
  OrientRule9(&pag);
  OrientRule9(&pag);
  EXPECT_TRUE(pag.IsEdge(0, 1, o, a));
  EXPECT_TRUE(pag.IsEdge(0, 2, o, o));
  EXPECT_TRUE(pag.IsEdge(2, 3, t, a));
  EXPECT_TRUE(pag.IsEdge(3, 4, a, o));
  EXPECT_TRUE(pag.IsEdge(4, 1, o, o));
}

Pag Rule10Trivial() {
  Pag pag(4);
  pag.AddEdge(0, 2, o, a);
  pag.AddEdge(0, 1, o, a);
  pag.AddEdge(0, 3, o, a);
  pag.AddEdge(1, 2, t, a);
  pag.AddEdge(3, 2, t, a);
  return pag;
}

TEST(CausalRule10Test, TwoTrivialPaths) {
  Pag pag = Rule10Trivial();
  EXPECT_TRUE(OrientRule10(&pag));
  EXPECT_TRUE(pag.IsEdge(0, 2, t, a));
  EXPECT_TRUE(pag.IsEdge(0, 1, o, a));
  EXPECT_TRUE(pag.IsEdge(0, 3, o, a));
}

TEST(CausalRule10Test, BridgedPathsDoNotOrient) {
  Pag pag = Rule10Trivial();
  pag.AddEdge(1, 3, o, o);
  const Pag before = pag;
  EXPECT_FALSE(OrientRule10(&pag));
  EXPECT_EQ(pag, before);
}

Pag Rule10OneUncovered() {
  Pag pag(6);
  pag.AddEdge(0, 2, o, a);
  pag.AddEdge(0, 3, o, a);
  pag.AddEdge(3, 2, t, a);
  pag.AddEdge(1, 2, t, a);
  pag.AddEdge(0, 4, o, o);
  pag.AddEdge(4, 5, o, a);
  pag.AddEdge(5, 1, o, o);
  return pag;
}

TEST(CausalRule10Test, OneTrivialAndOneUncoveredPath) {
  Pag pag = Rule10OneUncovered();
  EXPECT_TRUE(OrientRule10(&pag));
  EXPECT_TRUE(pag.IsEdge(0, 2, t, a));
  EXPECT_TRUE(pag.IsEdge(0, 4, o, o));
  EXPECT_TRUE(pag.IsEdge(4, 5, o, a));
  EXPECT_TRUE(pag.IsEdge(5, 1, o, o));
}

TEST(CausalRule10Test, AdjacentFirstNodesDoNotOrient) {
  Pag pag = Rule10OneUncovered();
  pag.AddEdge(4, 3, o, o);
  const Pag before = pag;
  EXPECT_FALSE(OrientRule10(&pag));
  EXPECT_EQ(pag, before);
}

TEST(CausalRule10Test, TwoUncoveredPaths) {
  Pag pag(7);
  pag.AddEdge(0, 2, o, a);
  pag.AddEdge(0, 3, o, a);
  pag.AddEdge(1, 2, t, a);
  pag.AddEdge(0, 4, o, o);
  pag.AddEdge(4, 5, o, a);
  pag.AddEdge(5, 1, o, o);
  pag.AddEdge(3, 6, o, o);
  pag.AddEdge(6, 2, t, a);
  EXPECT_TRUE(OrientRule10(&pag));
  EXPECT_TRUE(pag.IsEdge(0, 2, t, a));
  EXPECT_TRUE(pag.IsEdge(0, 3, o, a));
  EXPECT_TRUE(pag.IsEdge(3, 6, o, o));
  EXPECT_TRUE(pag.IsEdge(6, 2, t, a));
}

// Jaber et al. 2019, Fig. 2(a), as in the reference's possible-ancestor test.
TEST(CausalPossibleAncestorsTest, JaberFigure2) {
  enum { X1, X2, Y1, Y2, Y3, Y4, Y5, kN };
  Pag pag(kN);
  pag.AddEdge(X1, X2, a, a);
  pag.AddEdge(X1, Y1, t, a);
  pag.AddEdge(X1, Y3, a, a);
  pag.AddEdge(X2, Y1, a, a);
  pag.AddEdge(X2, Y2, t, a);
  pag.AddEdge(Y1, Y5, a, o);
  pag.AddEdge(Y2, Y3, a, a);
  pag.AddEdge(Y3, Y4, a, o);
  pag.AddEdge(Y4, Y5, o, o);
  auto set_of = [&](int target) {
    std::vector<int> out;
    const std::vector<bool> an = PossibleAncestors(pag, target);
    for (int v = 0; v < kN; ++v) {
      if (an[v]) out.push_back(v);
    }
    return out;
  };
  EXPECT_EQ(set_of(X1), (std::vector<int>{}));
  EXPECT_EQ(set_of(X2), (std::vector<int>{}));
  EXPECT_EQ(set_of(Y1), (std::vector<int>{X1, Y4, Y5}));
  EXPECT_EQ(set_of(Y2), (std::vector<int>{X2}));
  EXPECT_EQ(set_of(Y3), (std::vector<int>{Y4, Y5}));
  EXPECT_EQ(set_of(Y4), (std::vector<int>{Y5}));
  EXPECT_EQ(set_of(Y5), (std::vector<int>{Y4}));
}

TEST(CausalDiscriminatingPathTest, FoundOnlyWhenTheInnerNodeIsACollider) {
  Pag pag(5);
  pag.AddEdge(0, 1, t, a);
  pag.AddEdge(1, 2, t, a);
  pag.AddEdge(1, 4, t, a);
  pag.AddEdge(2, 3, a, a);
  pag.AddEdge(4, 3, a, a);
  EXPECT_EQ(FindDiscriminatingPathStart(pag, 2, 3, 4), -1);
  pag.SetMark(2, 1, a);  // 1 <-> 2: now 1 is a collider on 0 *-> 1 <-> 2 <-> 3
  EXPECT_EQ(FindDiscriminatingPathStart(pag, 2, 3, 4), 0);
}

TEST(CausalRule0Test, VStructuresOnlyAddArrowheads) {
  // 0 - 1 - 2 - 3 with sepset(0, 2) = {} and sepset(1, 3) = {}: both colliders, so 1 <-> 2.
  Pag pag(4);
  pag.AddEdge(0, 1, o, o);
  pag.AddEdge(1, 2, o, o);
  pag.AddEdge(2, 3, o, o);
  SeparationSets sepsets(4);
  sepsets.Set(0, 3, {1});
  OrientVStructures(sepsets, &pag);
  EXPECT_TRUE(pag.IsEdge(0, 1, o, a));
  EXPECT_TRUE(pag.IsEdge(1, 2, a, a));
  EXPECT_TRUE(pag.IsEdge(2, 3, a, o));
  // With 1 in sepset(0, 2) there is no collider at 1.
  Pag chain(3);
  chain.AddEdge(0, 1, o, o);
  chain.AddEdge(1, 2, o, o);
  SeparationSets chain_sepsets(3);
  chain_sepsets.Set(0, 2, {1});
  OrientVStructures(chain_sepsets, &chain);
  EXPECT_TRUE(chain.IsEdge(0, 1, o, o));
  EXPECT_TRUE(chain.IsEdge(1, 2, o, o));
}

TEST(CausalRule1Test, AwayFromACollider) {
  Pag pag(3);
  pag.AddEdge(0, 1, o, a);
  pag.AddEdge(1, 2, o, o);
  EXPECT_TRUE(OrientRule1(&pag));
  EXPECT_TRUE(pag.IsEdge(1, 2, t, a));
  EXPECT_FALSE(OrientRule1(&pag));
}

TEST(CausalRule2Test, BothCases) {
  // (i) 0 *-> 1 --> 2 and 0 *-o 2 => 0 *-> 2.
  Pag first(3);
  first.AddEdge(0, 1, o, a);
  first.AddEdge(1, 2, t, a);
  first.AddEdge(0, 2, o, o);
  EXPECT_TRUE(OrientRule2(&first));
  EXPECT_TRUE(first.IsEdge(0, 2, o, a));
  // (ii) 0 --> 1 *-> 2 and 0 *-o 2 => 0 *-> 2.
  Pag second(3);
  second.AddEdge(0, 1, t, a);
  second.AddEdge(1, 2, a, a);
  second.AddEdge(0, 2, o, o);
  EXPECT_TRUE(OrientRule2(&second));
  EXPECT_TRUE(second.IsEdge(0, 2, o, a));
}

TEST(CausalRule3Test, DoubleTriangle) {
  // 0 *-> 1 <-* 2, 0 *-o 3 o-* 2, 0 and 2 not adjacent, 3 *-o 1 => 3 *-> 1.
  Pag pag(4);
  pag.AddEdge(0, 1, o, a);
  pag.AddEdge(2, 1, o, a);
  pag.AddEdge(0, 3, o, o);
  pag.AddEdge(2, 3, o, o);
  pag.AddEdge(3, 1, o, o);
  EXPECT_TRUE(OrientRule3(&pag));
  EXPECT_TRUE(pag.IsEdge(3, 1, o, a));
}

// The discriminating path <3, 0, 1, 2>: 3 *-> 0 <-* 1 o-* 2 with 0 --> 2, 3 and 2 not adjacent.
Pag DiscriminatingPathGraph() {
  Pag pag(4);
  pag.AddEdge(3, 0, o, a);
  pag.AddEdge(1, 0, o, a);
  pag.AddEdge(0, 2, t, a);
  pag.AddEdge(1, 2, o, a);
  return pag;
}

TEST(CausalRule4Test, TailWhenTheMiddleNodeSeparates) {
  Pag pag = DiscriminatingPathGraph();
  SeparationSets sepsets(4);
  sepsets.Set(3, 2, {0, 1});
  EXPECT_TRUE(OrientRule4(sepsets, &pag));
  EXPECT_TRUE(pag.IsEdge(1, 2, t, a));
}

TEST(CausalRule4Test, BidirectedWhenItDoesNot) {
  Pag pag = DiscriminatingPathGraph();
  SeparationSets sepsets(4);
  sepsets.Set(3, 2, {0});
  EXPECT_TRUE(OrientRule4(sepsets, &pag));
  EXPECT_TRUE(pag.IsEdge(0, 1, a, a));
  EXPECT_TRUE(pag.IsEdge(1, 2, a, a));
}

TEST(CausalMaximallyOrientTest, RunsToAFixpoint) {
  // 0 *-> 1 o-o 2 o-o 3 as a chain: R1 twice gives 1 --> 2 --> 3.
  Pag pag(4);
  pag.AddEdge(0, 1, o, a);
  pag.AddEdge(1, 2, o, o);
  pag.AddEdge(2, 3, o, o);
  MaximallyOrient({1, 2, 3, 4}, SeparationSets(4), &pag);
  EXPECT_TRUE(pag.IsEdge(1, 2, t, a));
  EXPECT_TRUE(pag.IsEdge(2, 3, t, a));
}

std::vector<int> Ints(absl::string_view text) {
  std::vector<int> out;
  for (absl::string_view cell : absl::StrSplit(text, ' ', absl::SkipEmpty())) {
    int v = 0;
    if (absl::SimpleAtoi(cell, &v)) out.push_back(v);
  }
  return out;
}

std::string Join(const std::vector<int>& v) { return absl::StrJoin(v, " "); }

// Replays data/rule_cases.txt: builds each recorded PAG with the reference's operations, runs the
// recorded step and compares the marks, the iteration order of every mark set and of every
// find_adjacent_nodes with causality-lab's.
TEST(CausalRuleReplayTest, MarksAndSetOrdersEqualCausalityLabs) {
  absl::StatusOr<std::string> text = ReadFile(testing::TestDataPath("rule_cases.txt"));
  ASSERT_TRUE(text.ok()) << text.status();
  const std::vector<std::string> lines = absl::StrSplit(*text, '\n', absl::SkipEmpty());
  int cases = 0;
  for (size_t i = 0; i < lines.size();) {
    ASSERT_EQ(lines[i].rfind("CASE ", 0), 0u) << "line " << i + 1;
    const std::string name = lines[i].substr(5);
    int n = 0;
    ASSERT_TRUE(absl::SimpleAtoi(lines[i + 1].substr(6), &n)) << name;
    Pag pag = Pag::Complete(n, o);
    SeparationSets sepsets(n);
    for (absl::string_view op : absl::StrSplit(lines[i + 2].substr(4), ';', absl::SkipEmpty())) {
      const std::vector<int> v = Ints(op.substr(1));
      if (op[0] == 'd') pag.RemoveEdge(v[0], v[1]);
      if (op[0] == 'm') pag.SetMark(v[0], v[1], static_cast<Mark>(v[2]));
      if (op[0] == 's') sepsets.Set(v[0], v[1], std::vector<int>(v.begin() + 2, v.end()));
    }
    const std::string step = lines[i + 3].substr(5);
    const bool expected_modified = lines[i + 4] == "MODIFIED 1";
    bool modified = true;
    if (step == "r0") {
      OrientVStructures(sepsets, &pag);
    } else if (step == "reset") {
      pag.ResetMarks(o);
    } else if (step == "fix1234") {
      MaximallyOrient({1, 2, 3, 4}, sepsets, &pag);
    } else if (step == "fix567") {
      MaximallyOrient({5, 6, 7}, sepsets, &pag);
    } else if (step == "fix8910") {
      MaximallyOrient({8, 9, 10}, sepsets, &pag);
    } else {
      int rule = 0;
      ASSERT_TRUE(absl::SimpleAtoi(step.substr(1), &rule)) << name;
      switch (rule) {
        case 1: modified = OrientRule1(&pag); break;
        case 2: modified = OrientRule2(&pag); break;
        case 3: modified = OrientRule3(&pag); break;
        case 4: modified = OrientRule4(sepsets, &pag); break;
        case 5: modified = OrientRule5(&pag); break;
        case 6: modified = OrientRule6(&pag); break;
        case 7: modified = OrientRule7(&pag); break;
        case 8: modified = OrientRule8(&pag); break;
        case 9: modified = OrientRule9(&pag); break;
        case 10: modified = OrientRule10(&pag); break;
        default: FAIL() << name << ": step " << step;
      }
    }
    EXPECT_EQ(modified, expected_modified) << name << " " << step;
    ASSERT_EQ(lines[i + 5], "PAG");
    size_t at = i + 6;
    for (int r = 0; r < n; ++r, ++at) {
      std::string row;
      for (int c = 0; c < n; ++c) row += static_cast<char>('0' + static_cast<int>(pag.MarkAt(r, c)));
      EXPECT_EQ(row, lines[at]) << name << " " << step << ": marks of row " << r;
    }
    ASSERT_EQ(lines[at++], "SETS");
    for (int v = 0; v < n; ++v, ++at) {
      const std::vector<std::string> parts = absl::StrSplit(lines[at], '|');
      ASSERT_EQ(parts.size(), 3u) << name;
      const Mark marks[3] = {o, a, t};
      for (int m = 0; m < 3; ++m) {
        EXPECT_EQ(Join(pag.MarkSet(v, marks[m]).Elements()), Join(Ints(parts[m])))
            << name << " " << step << ": node " << v << ", mark " << static_cast<int>(marks[m]);
      }
    }
    ASSERT_EQ(lines[at].rfind("ADJ ", 0), 0u) << name;
    const std::vector<std::string> adjacent = absl::StrSplit(lines[at].substr(4), '|');
    ASSERT_EQ(static_cast<int>(adjacent.size()), n) << name;
    for (int v = 0; v < n; ++v) {
      EXPECT_EQ(Join(pag.AdjacentSet(v).Elements()), Join(Ints(adjacent[v])))
          << name << ": find_adjacent_nodes(" << v << ")";
    }
    ASSERT_EQ(lines[at + 1], "END") << name;
    i = at + 2;
    ++cases;
  }
  EXPECT_GE(cases, 20);
}

}  // namespace
}  // namespace avdrl::causal
