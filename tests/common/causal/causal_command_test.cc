// The causal command end to end: it reads the inputs, writes the five files, and the files parse
// back to the expected PAG, counts and separating sets.
#include "common/causal/causal_command.h"

#include <filesystem>
#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/causal/pag_format.h"
#include "common/util/files.h"
#include "tests/common/causal/test_util.h"

namespace avdrl::causal {
namespace {

namespace fs = std::filesystem;

testing::Json ReadJsonFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  EXPECT_TRUE(text.ok()) << text.status();
  if (!text.ok()) return {};
  absl::StatusOr<testing::Json> json = testing::ParseJson(*text);
  EXPECT_TRUE(json.ok()) << json.status();
  return json.ok() ? *json : testing::Json{};
}

std::vector<std::int64_t> Counts(const testing::Json& array) {
  std::vector<std::int64_t> out;
  for (const testing::Json& v : array.array) out.push_back(static_cast<std::int64_t>(v.number));
  return out;
}

std::vector<std::string> Lines(const std::string& text) {
  return absl::StrSplit(text, '\n', absl::SkipEmpty());
}

class CausalCommandTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = fs::path(AVDRL_BINARY_DIR) / "causal_command_test" / info->name();
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }

  std::string Path(const std::string& name) const { return (dir_ / name).string(); }

  std::string Write(const std::string& name, const std::string& contents) const {
    EXPECT_TRUE(WriteFileAtomic(Path(name), contents).ok());
    return Path(name);
  }

  // Checks the five files in `out_dir` against a worked example's json.
  void ExpectOutputsMatchExample(const std::string& out_dir, const testing::Json& expected) {
    absl::StatusOr<std::string> csv = ReadFile(out_dir + "/pag.csv");
    ASSERT_TRUE(csv.ok()) << csv.status();
    absl::StatusOr<NamedPag> pag = ParsePagCsv(*csv);
    ASSERT_TRUE(pag.ok()) << pag.status();
    std::vector<std::string> names;
    for (const testing::Json& v : expected["nodes"].array) names.push_back(v.string);
    EXPECT_EQ(pag->names, names);
    EXPECT_EQ(csv->substr(0, csv->find('\n')), "# " + absl::StrJoin(names, " "));
    for (int i = 0; i < pag->pag.num_nodes(); ++i) {
      for (int j = 0; j < pag->pag.num_nodes(); ++j) {
        EXPECT_EQ(static_cast<int>(pag->pag.MarkAt(i, j)),
                  static_cast<int>(expected["matrix"].array[i].array[j].number))
            << i << " " << j;
      }
    }
    absl::StatusOr<std::string> txt = ReadFile(out_dir + "/pag.txt");
    ASSERT_TRUE(txt.ok());
    std::vector<std::string> edges;
    for (const testing::Json& v : expected["edges"].array) edges.push_back(v.string);
    EXPECT_EQ(Lines(*txt), edges);

    const testing::Json tests = ReadJsonFile(out_dir + "/tests.json");
    EXPECT_EQ(tests["algorithm"].string, "icd");
    EXPECT_EQ(tests["n"].number, expected["n"].number);
    EXPECT_EQ(tests["alpha"].number, expected["alpha"].number);
    EXPECT_EQ(Counts(tests["ci_tests_per_cond_size"]), Counts(expected["ci_tests_per_cond_size"]));
    std::int64_t total = 0;
    for (std::int64_t c : Counts(expected["ci_tests_per_cond_size"])) total += c;
    EXPECT_EQ(tests["total_ci_tests"].number, total);
    ASSERT_EQ(static_cast<std::int64_t>(tests["tests"].array.size()), total);
    const testing::Json& first = tests["tests"].array[0];
    EXPECT_EQ(first["x"].string, names[0]);
    EXPECT_EQ(first["y"].string, names[1]);
    EXPECT_TRUE(first["z"].array.empty());
    EXPECT_EQ(first["independent"].boolean, first["p_value"].number > expected["alpha"].number);
    // Every pair has its separating set, equal to the example's (which lists every pair, [] for
    // adjacent ones, as causality-lab's SeparationSet).
    for (const auto& [key, value] : expected["sepsets"].object) {
      ASSERT_TRUE(tests["sepsets"].Has(key)) << key;
      std::vector<std::string> got;
      std::vector<std::string> want;
      for (const testing::Json& v : tests["sepsets"][key].array) got.push_back(v.string);
      for (const testing::Json& v : value.array) want.push_back(v.string);
      EXPECT_EQ(got, want) << key;
    }
    const int n = static_cast<int>(names.size());
    EXPECT_EQ(static_cast<int>(tests["sepsets"].object.size()), n * (n - 1) / 2);
    EXPECT_EQ(tests["sepsets"].object.size(), expected["sepsets"].object.size());

    absl::StatusOr<std::string> dot = ReadFile(out_dir + "/pag.dot");
    ASSERT_TRUE(dot.ok());
    EXPECT_EQ(dot->rfind("digraph", 0), 0u);
    absl::StatusOr<std::string> svg = ReadFile(out_dir + "/pag.svg");
    ASSERT_TRUE(svg.ok()) << svg.status();
    EXPECT_NE(svg->find("<svg"), std::string::npos);
    for (const std::string& name : names) {
      EXPECT_NE(svg->find(absl::StrCat(">", name, "</text>")), std::string::npos) << name;
    }
  }

  fs::path dir_;
};

TEST_F(CausalCommandTest, CorrelationMatrixInput) {
  const testing::Json expected =
      ReadJsonFile(testing::IcdExamplePath("w2_discriminating_path_icd_pag.json"));
  absl::StatusOr<CausalCommandOptions> options = ParseCausalCommandArgs(
      {"--corr", testing::IcdExamplePath("w2_discriminating_path_corr.csv"), "--n", "5000",
       "--names", "D,A,B,C", "--alpha=0.01", "--out", Path("out")});
  ASSERT_TRUE(options.ok()) << options.status();
  ASSERT_TRUE(RunCausal(*options).ok());
  ExpectOutputsMatchExample(Path("out"), expected);
}

TEST_F(CausalCommandTest, DataInput) {
  const testing::Json expected =
      ReadJsonFile(testing::IcdExamplePath("w3_latent_bidirected_icd_pag.json"));
  absl::StatusOr<CausalCommandOptions> options = ParseCausalCommandArgs(
      {"--data", testing::IcdExamplePath("w3_latent_bidirected_data.csv"), "--out", Path("out")});
  ASSERT_TRUE(options.ok()) << options.status();
  EXPECT_EQ(options->alpha, kDefaultAlpha);
  const absl::Status status = RunCausal(*options);
  ASSERT_TRUE(status.ok()) << status;
  ExpectOutputsMatchExample(Path("out"), expected);
  // The colours: A o-> B green, B <-> C blue.
  absl::StatusOr<std::string> dot = ReadFile(Path("out/pag.dot"));
  ASSERT_TRUE(dot.ok());
  EXPECT_NE(dot->find("\"A\" -> \"B\" [arrowtail=odot, arrowhead=normal, color=limegreen"),
            std::string::npos);
  EXPECT_NE(dot->find("\"B\" -> \"C\" [arrowtail=normal, arrowhead=normal, color=blue"),
            std::string::npos);
}

TEST_F(CausalCommandTest, TemporalInput) {
  // X(t) = 0.8 X(t-1) + e, Y(t) = 0.8 X(t-1) + e. In a window of 2 the lagged effects show as
  // X_t-1 o-> X_t and X_t-1 o-> Y_t (the tail needs the slice t-2), and X_t-1, Y_t-1 share the
  // cause X_t-2 that lies before the window: o-o.
  std::mt19937_64 rng(11);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::string csv = "X,Y\n";
  double x = 0.0;
  for (int t = 0; t < 3000; ++t) {
    const double previous = x;
    x = 0.8 * previous + normal(rng);
    const double y = 0.8 * previous + normal(rng);
    absl::StrAppend(&csv, absl::StrFormat("%.10g,%.10g\n", x, y));
  }
  absl::StatusOr<CausalCommandOptions> options = ParseCausalCommandArgs(
      {"--temporal", "--series", Write("series.csv", csv), "--window", "2", "--out", Path("out")});
  ASSERT_TRUE(options.ok()) << options.status();
  const absl::Status status = RunCausal(*options);
  ASSERT_TRUE(status.ok()) << status;
  absl::StatusOr<std::string> pag_csv = ReadFile(Path("out/pag.csv"));
  ASSERT_TRUE(pag_csv.ok());
  absl::StatusOr<NamedPag> pag = ParsePagCsv(*pag_csv);
  ASSERT_TRUE(pag.ok()) << pag.status();
  EXPECT_EQ(pag->names, (std::vector<std::string>{"X_t", "Y_t", "X_t-1", "Y_t-1"}));
  absl::StatusOr<std::string> txt = ReadFile(Path("out/pag.txt"));
  ASSERT_TRUE(txt.ok());
  const std::vector<std::string> lines = Lines(*txt);
  EXPECT_EQ(lines, (std::vector<std::string>{"X_t <-o X_t-1", "Y_t <-o X_t-1", "X_t-1 o-o Y_t-1"}));
  const testing::Json tests = ReadJsonFile(Path("out/tests.json"));
  EXPECT_EQ(tests["algorithm"].string, "ts-icd");
  EXPECT_EQ(tests["window"].number, 2);
  EXPECT_EQ(tests["n"].number, 3000 - 2 + 1);
  EXPECT_EQ(tests["nodes"].array.size(), 4u);
}

TEST_F(CausalCommandTest, MissingGraphvizStillWritesTheOtherFiles) {
  absl::StatusOr<CausalCommandOptions> options = ParseCausalCommandArgs(
      {"--corr", testing::IcdExamplePath("w1_chain_corr.csv"), "--n", "5000", "--out",
       Path("out")});
  ASSERT_TRUE(options.ok());
  options->dot_program = Path("no-such-dot");
  const absl::Status status = RunCausal(*options);
  EXPECT_EQ(status.code(), absl::StatusCode::kNotFound) << status;
  EXPECT_NE(status.message().find("Graphviz"), std::string::npos) << status;
  for (const char* name : {"pag.csv", "pag.txt", "pag.dot", "tests.json"}) {
    EXPECT_TRUE(fs::exists(Path(std::string("out/") + name))) << name;
  }
  EXPECT_FALSE(fs::exists(Path("out/pag.svg")));
  absl::StatusOr<std::string> txt = ReadFile(Path("out/pag.txt"));
  ASSERT_TRUE(txt.ok());
  EXPECT_EQ(*txt, "X0 o-o X1\nX1 o-o X2\n");  // default names
}

// Each bad input gives InvalidArgument with a message naming the problem.
TEST_F(CausalCommandTest, InputErrors) {
  struct Case {
    std::string what;
    std::vector<std::string> args;
    std::string message;
  };
  const std::string out = Path("out");
  const std::vector<Case> cases = {
      {"non-square", {"--corr", Write("a.csv", "1,0.5,0.1\n0.5,1,0.2\n"), "--n", "100", "--out", out},
       "not square"},
      {"non-symmetric",
       {"--corr", Write("b.csv", "1,0.5,0.1\n0.4,1,0.2\n0.1,0.2,1\n"), "--n", "100", "--out", out},
       "not symmetric"},
      {"bad CSV", {"--corr", Write("c.csv", "1,0.5\n0.5,abc\n"), "--n", "100", "--out", out},
       "'abc' is not a number"},
      {"ragged CSV", {"--data", Write("d.csv", "A,B\n1,2\n3\n"), "--out", out}, "has 1 columns"},
      {"NaN", {"--data", Write("e.csv", "A,B,C\n1,2,3\n4,nan,6\n7,8,10\n"), "--out", out},
       "NaN in the data at data row 2, column 'B'"},
      {"singular",
       {"--corr", Write("f.csv", "1,.8,.5,.5\n.8,1,.5,.5\n.5,.5,1,1\n.5,.5,1,1\n"), "--n", "1000",
        "--out", out},
       "singular"},
      {"n too small",
       {"--corr", Write("g.csv", "1,.9,.9\n.9,1,.9\n.9,.9,1\n"), "--n", "4", "--alpha", "0.5",
        "--out", out},
       "too small"},
      {"names", {"--corr", Write("h.csv", "1,.5\n.5,1\n"), "--n", "10", "--names", "A", "--out", out},
       "--names has 1 names"},
      {"duplicate header", {"--data", Write("i.csv", "A,A\n1,2\n2,1\n3,5\n"), "--out", out},
       "duplicate node name 'A'"},
  };
  for (const Case& c : cases) {
    absl::StatusOr<CausalCommandOptions> options = ParseCausalCommandArgs(c.args);
    ASSERT_TRUE(options.ok()) << c.what << ": " << options.status();
    const absl::Status status = RunCausal(*options);
    EXPECT_EQ(status.code(), absl::StatusCode::kInvalidArgument) << c.what << ": " << status;
    EXPECT_NE(status.message().find(c.message), std::string::npos) << c.what << ": " << status;
  }
  EXPECT_FALSE(fs::exists(Path("out/pag.csv")));
}

TEST(CausalCommandArgsTest, FlagErrors) {
  struct Case {
    std::vector<std::string> args;
    std::string message;
  };
  const std::vector<Case> cases = {
      {{"--data", "x.csv"}, "--out DIR is required"},
      {{"--data", "x.csv", "--corr", "r.csv", "--out", "o"}, "exactly one of"},
      {{"--corr", "r.csv", "--out", "o"}, "--corr needs --n"},
      {{"--corr", "r.csv", "--n", "0", "--out", "o"}, "--n must be a positive integer"},
      {{"--data", "x.csv", "--alpha", "1.5", "--out", "o"}, "--alpha must be a number in (0, 1)"},
      {{"--data", "x.csv", "--out", "o", "--bogus"}, "unknown flag '--bogus'"},
      {{"--temporal", "--series", "s.csv", "--out", "o"}, "--temporal needs --window"},
      {{"--temporal", "--series", "s.csv", "--window", "1", "--out", "o"}, "--window must be"},
      {{"--series", "s.csv", "--window", "3", "--out", "o"}, "need --temporal"},
      {{"--data", "x.csv", "--n", "5", "--out", "o"}, "drop --n"},
      {{"--out"}, "flag --out needs a value"},
  };
  for (const Case& c : cases) {
    absl::StatusOr<CausalCommandOptions> options = ParseCausalCommandArgs(c.args);
    ASSERT_FALSE(options.ok()) << absl::StrJoin(c.args, " ");
    EXPECT_EQ(options.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_NE(options.status().message().find(c.message), std::string::npos)
        << absl::StrJoin(c.args, " ") << ": " << options.status();
  }
  absl::StatusOr<CausalCommandOptions> ok = ParseCausalCommandArgs(
      {"--temporal", "--series=s.csv", "--window=3", "--alpha", "0.001", "--out", "o"});
  ASSERT_TRUE(ok.ok()) << ok.status();
  EXPECT_TRUE(ok->temporal);
  EXPECT_EQ(ok->series_path, "s.csv");
  EXPECT_EQ(ok->window, 3);
  EXPECT_EQ(ok->alpha, 0.001);
}

}  // namespace
}  // namespace avdrl::causal
