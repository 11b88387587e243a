#include "common/util/csv.h"

#include <cmath>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace avdrl {
namespace {

using ::testing::HasSubstr;

TEST(Csv, ParsesHeaderAndRows) {
  auto t = ParseNumericCsv("a, b\r\n1,2.5\n\n-3, 4e2\n", "t.csv", true);
  ASSERT_TRUE(t.ok()) << t.status();
  EXPECT_EQ(t->header, (std::vector<std::string>{"a", "b"}));
  ASSERT_EQ(t->rows.size(), 2u);
  EXPECT_EQ(t->rows[1][1], 400.0);
  EXPECT_EQ(t->Column("b"), 1);
  EXPECT_EQ(t->Column("c"), -1);
}

TEST(Csv, ParsesWithoutHeaderAndNonFiniteValues) {
  auto t = ParseNumericCsv("1,inf\nnan,-inf\n", "t.csv", false);
  ASSERT_TRUE(t.ok());
  EXPECT_TRUE(std::isinf(t->rows[0][1]));
  EXPECT_TRUE(std::isnan(t->rows[1][0]));
  EXPECT_THAT(ParseNumericCsv("1,inf\n", "t.csv", false, false).status().message(),
              HasSubstr("t.csv: line 1 column 2: 'inf' is not a finite number"));
}

TEST(Csv, NamesTheLineOfABadRow) {
  EXPECT_THAT(ParseNumericCsv("a,b\n1,2\n3\n", "t.csv", true).status().message(),
              HasSubstr("t.csv: line 3 has 1 columns, expected 2"));
  EXPECT_THAT(ParseNumericCsv("a,b\n1,zz\n", "t.csv", true).status().message(),
              HasSubstr("line 2 column 2: 'zz' is not a number"));
  EXPECT_THAT(ParseNumericCsv("", "t.csv", true).status().message(), HasSubstr("empty file"));
}

TEST(Csv, FormatDouble17RoundTrips) {
  EXPECT_EQ(FormatDouble17(0.1), "0.10000000000000001");
  EXPECT_EQ(FormatDouble17(201.1), "201.09999999999999");
  EXPECT_EQ(FormatDouble17(8), "8");
  EXPECT_EQ(FormatDouble17(-INFINITY), "-inf");
  EXPECT_EQ(std::stod(FormatDouble17(M_PI)), M_PI);
}

}  // namespace
}  // namespace avdrl
