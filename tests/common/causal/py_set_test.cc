// PySet against CPython 3.11: random operation sequences recorded by data/make_py_set_cases.py
// (the iteration order after every step), plus a few cases worked out by hand.
#include "common/causal/py_set.h"

#include <array>
#include <cstdlib>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/common/causal/test_util.h"

namespace avdrl::causal {
namespace {

using ::testing::ElementsAre;
using ::testing::IsEmpty;

TEST(CausalPySetTest, SmallIdsIterateAscending) {
  EXPECT_THAT(PySet::Of({5, 3, 7, 0, 1}).Elements(), ElementsAre(0, 1, 3, 5, 7));
}

TEST(CausalPySetTest, IdsAboveTheTableSizeWrapAround) {
  // 8 lands in slot 0; 1 in slot 1. {9, 2, 1}: 9 takes slot 1, so 1 moves on to slot 6.
  EXPECT_THAT(PySet::Of({8, 1}).Elements(), ElementsAre(8, 1));
  EXPECT_THAT(PySet::Of({9, 2, 1}).Elements(), ElementsAre(9, 2, 1));
  EXPECT_THAT(PySet::Of({1, 9, 2}).Elements(), ElementsAre(1, 2, 9));
}

TEST(CausalPySetTest, AddReusesTheLastDummyOnItsProbePath) {
  // 0, 8, 16 sit in slots 0, 1, 6 (probe path of 0 mod 8: 0, 1, 6, 7, ...). With 0 and 16 gone,
  // 24 follows the same path and lands in the later dummy, slot 6.
  PySet s = PySet::Of({0, 8, 16});
  s.Discard(0);
  s.Discard(16);
  s.Add(24);
  EXPECT_THAT(s.Elements(), ElementsAre(8, 24));
}

TEST(CausalPySetTest, CopyOfAGrownSetIsRebuiltInASmallerTable) {
  // Five adds grow the table to 32 slots; a copy sizes its table for 2 * 6 keys (16 slots), so
  // the copy iterates in another order (both orders as CPython 3.11 prints them).
  const PySet s = PySet::Of({32, 27, 12, 19, 18, 37});
  EXPECT_EQ(s.table_size(), 32);
  const PySet copy = s.Copy();
  EXPECT_EQ(copy.table_size(), 16);
  EXPECT_THAT(s.Elements(), ElementsAre(32, 37, 12, 18, 19, 27));
  EXPECT_THAT(copy.Elements(), ElementsAre(32, 18, 19, 37, 27, 12));
  EXPECT_THAT(PySet().Difference(s).Elements(), IsEmpty());
}

// Replays data/py_set_cases.txt.
TEST(CausalPySetTest, MatchesCpythonOnRecordedSequences) {
  absl::StatusOr<std::string> text = ReadFile(testing::TestDataPath("py_set_cases.txt"));
  ASSERT_TRUE(text.ok()) << text.status();
  std::array<PySet, 6> sets;
  int cases = 0;
  int checks = 0;
  int line_no = 0;
  for (absl::string_view line : absl::StrSplit(*text, '\n', absl::SkipEmpty())) {
    ++line_no;
    std::vector<std::string> f = absl::StrSplit(line, ' ', absl::SkipEmpty());
    std::vector<int> v;
    for (size_t i = 1; i < f.size(); ++i) {
      int x = 0;
      ASSERT_TRUE(absl::SimpleAtoi(f[i], &x)) << "line " << line_no;
      v.push_back(x);
    }
    const std::string& op = f[0];
    if (op == "CASE") {
      sets.fill(PySet());
      ++cases;
      continue;
    }
    if (op == "END") continue;
    ASSERT_FALSE(v.empty()) << "line " << line_no;
    PySet& s = sets[v[0]];
    if (op == "A") {
      s.Add(v[1]);
    } else if (op == "D") {
      s.Discard(v[1]);
    } else if (op == "L") {
      s = PySet::FromSequence(absl::MakeConstSpan(v).subspan(1));
    } else if (op == "C") {
      s = sets[v[1]].Copy();
    } else if (op == "U") {
      s = sets[v[1]].Union(sets[v[2]]);
    } else if (op == "I") {
      s = sets[v[1]].Intersection(sets[v[2]]);
    } else if (op == "S") {
      s = sets[v[1]].Difference(sets[v[2]]);
    } else if (op == "P") {
      s.Update(sets[v[1]]);
    } else if (op == "Q") {
      s.DifferenceUpdate(sets[v[1]]);
    } else if (op == "E") {
      ++checks;
      const std::vector<int> expected(v.begin() + 1, v.end());
      ASSERT_EQ(s.Elements(), expected) << "line " << line_no;
      ASSERT_EQ(s.size(), static_cast<int>(expected.size()));
    } else {
      FAIL() << "line " << line_no << ": unknown op " << op;
    }
  }
  EXPECT_GE(cases, 50);
  EXPECT_GE(checks, 1000);
}

}  // namespace
}  // namespace avdrl::causal
