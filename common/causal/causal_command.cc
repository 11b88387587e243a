#include "common/causal/causal_command.h"

#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <set>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/causal/correlation.h"
#include "common/causal/pag_format.h"
#include "common/util/csv.h"
#include "common/util/files.h"

extern char** environ;

namespace avdrl::causal {
namespace {

absl::Status CheckNames(const std::vector<std::string>& names, absl::string_view what) {
  std::set<std::string> seen;
  for (const std::string& name : names) {
    if (name.empty()) return absl::InvalidArgumentError(absl::StrCat(what, ": empty node name"));
    for (char c : name) {
      if (absl::ascii_isspace(static_cast<unsigned char>(c)) || c == ',' || c == '"') {
        return absl::InvalidArgumentError(absl::StrCat(
            what, ": node name '", name, "' contains whitespace, a comma or a quote"));
      }
    }
    if (!seen.insert(name).second) {
      return absl::InvalidArgumentError(absl::StrCat(what, ": duplicate node name '", name, "'"));
    }
  }
  return absl::OkStatus();
}

Eigen::MatrixXd ToMatrix(const CsvTable& table) {
  const Eigen::Index rows = static_cast<Eigen::Index>(table.rows.size());
  const Eigen::Index cols = rows == 0 ? 0 : static_cast<Eigen::Index>(table.rows[0].size());
  Eigen::MatrixXd m(rows, cols);
  for (Eigen::Index i = 0; i < rows; ++i) {
    for (Eigen::Index j = 0; j < cols; ++j) m(i, j) = table.rows[i][j];
  }
  return m;
}

// Reads a CSV with a header of names and numeric rows; NaN is reported with its column's name.
absl::StatusOr<CsvTable> ReadNamedTable(const std::string& path, absl::string_view what) {
  absl::StatusOr<CsvTable> table = ReadNumericCsv(path, /*has_header=*/true);
  if (!table.ok()) return table.status();
  if (absl::Status s = CheckNames(table->header, absl::StrCat(what, " ", path)); !s.ok()) return s;
  if (table->rows.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(what, " ", path, ": no data rows"));
  }
  if (table->rows[0].size() != table->header.size()) {
    return absl::InvalidArgumentError(absl::StrCat(what, " ", path, ": the header has ",
                                                   table->header.size(), " names but rows have ",
                                                   table->rows[0].size(), " values"));
  }
  for (size_t i = 0; i < table->rows.size(); ++i) {
    for (size_t j = 0; j < table->rows[i].size(); ++j) {
      if (!std::isfinite(table->rows[i][j])) {
        return absl::InvalidArgumentError(absl::StrCat(
            what, " ", path, ": ", std::isnan(table->rows[i][j]) ? "NaN" : "infinite value",
            " in the data at data row ", i + 1, ", column '", table->header[j], "'"));
      }
    }
  }
  return table;
}

std::string JsonString(absl::string_view s) {
  std::string out = "\"";
  for (char c : s) {
    switch (c) {
      case '"': out += "\\\""; break;
      case '\\': out += "\\\\"; break;
      case '\n': out += "\\n"; break;
      case '\t': out += "\\t"; break;
      default:
        if (static_cast<unsigned char>(c) < 0x20) {
          absl::StrAppendFormat(&out, "\\u%04x", static_cast<unsigned char>(c));
        } else {
          out += c;
        }
    }
  }
  return out + "\"";
}

std::string JsonNumber(double v) {
  if (!std::isfinite(v)) return "null";
  return absl::StrFormat("%.17g", v);
}

std::string JsonNames(const std::vector<std::string>& names, const std::vector<int>& ids) {
  std::vector<std::string> quoted;
  for (int id : ids) quoted.push_back(JsonString(names[id]));
  return absl::StrCat("[", absl::StrJoin(quoted, ", "), "]");
}

// Runs `program -Tsvg dot_path -o svg_path` without a shell.
absl::Status RenderSvg(const std::string& program, const std::string& dot_path,
                       const std::string& svg_path, absl::string_view written) {
  std::vector<std::string> args = {program, "-Tsvg", dot_path, "-o", svg_path};
  std::vector<char*> argv;
  for (std::string& a : args) argv.push_back(a.data());
  argv.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, program.c_str(), nullptr, nullptr, argv.data(), environ);
  if (rc != 0) {
    return absl::NotFoundError(absl::StrCat("cannot run Graphviz '", program,
                                            "' to render pag.svg (", std::strerror(rc),
                                            "); install graphviz. Written: ", written));
  }
  int status = 0;
  while (waitpid(pid, &status, 0) < 0) {
    if (errno != EINTR) {
      return absl::InternalError(absl::StrCat("waiting for '", program, "': ", std::strerror(errno)));
    }
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    // posix_spawnp may report a missing binary only through the child's exit code 127.
    if (WIFEXITED(status) && WEXITSTATUS(status) == 127) {
      return absl::NotFoundError(absl::StrCat("Graphviz '", program,
                                              "' was not found; install graphviz. Written: ",
                                              written));
    }
    return absl::InternalError(absl::StrCat("Graphviz '", program, "' failed rendering ", dot_path,
                                            " (status ", status, "). Written: ", written));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::string> FlagValue(const std::vector<std::string>& args, size_t* i,
                                      absl::string_view flag, const std::string& inline_value,
                                      bool has_inline) {
  if (has_inline) return inline_value;
  if (*i + 1 >= args.size()) {
    return absl::InvalidArgumentError(absl::StrCat("flag ", flag, " needs a value"));
  }
  ++*i;
  return args[*i];
}

}  // namespace

std::vector<std::string> TemporalNodeNames(const std::vector<std::string>& variable_names,
                                           int window) {
  std::vector<std::string> names;
  for (int lag = 0; lag < window; ++lag) {
    for (const std::string& v : variable_names) {
      names.push_back(lag == 0 ? absl::StrCat(v, "_t") : absl::StrCat(v, "_t-", lag));
    }
  }
  return names;
}

absl::StatusOr<CausalAnalysis> AnalyzeCorrelation(const Eigen::MatrixXd& correlation,
                                                  std::int64_t num_samples, double alpha,
                                                  std::vector<std::string> names,
                                                  const IcdOptions& options) {
  if (absl::Status s = ValidateCorrelationMatrix(correlation); !s.ok()) return s;
  if (static_cast<Eigen::Index>(names.size()) != correlation.rows()) {
    return absl::InvalidArgumentError(absl::StrCat(names.size(), " node names for a ",
                                                   correlation.rows(), "-variable matrix"));
  }
  if (num_samples < 1) {
    return absl::InvalidArgumentError(absl::StrCat("n must be positive, got ", num_samples));
  }
  if (!(alpha > 0.0 && alpha < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("alpha must be in (0, 1), got ", alpha));
  }
  PartialCorrelationTest ci(correlation, num_samples, alpha);
  absl::StatusOr<IcdResult> result =
      RunIcd(static_cast<int>(correlation.rows()), &ci, options);
  if (!result.ok()) return result.status();
  CausalAnalysis analysis;
  analysis.algorithm = "icd";
  analysis.names = std::move(names);
  analysis.result = *std::move(result);
  analysis.tests_per_size = ci.tests_per_size();
  analysis.tests = ci.records();
  analysis.alpha = alpha;
  analysis.num_samples = num_samples;
  return analysis;
}

absl::StatusOr<CausalAnalysis> AnalyzeTimeSeries(const Eigen::MatrixXd& series, int window,
                                                 double alpha,
                                                 const std::vector<std::string>& variable_names,
                                                 const TsIcdOptions& options) {
  if (static_cast<Eigen::Index>(variable_names.size()) != series.cols()) {
    return absl::InvalidArgumentError(absl::StrCat(variable_names.size(), " variable names for ",
                                                   series.cols(), " series columns"));
  }
  if (!(alpha > 0.0 && alpha < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("alpha must be in (0, 1), got ", alpha));
  }
  absl::StatusOr<Eigen::MatrixXd> unrolled = UnrollTimeSeries(series, window);
  if (!unrolled.ok()) return unrolled.status();
  absl::StatusOr<Eigen::MatrixXd> correlation = PearsonCorrelation(*unrolled);
  if (!correlation.ok()) return correlation.status();
  const std::int64_t n = unrolled->rows();
  PartialCorrelationTest ci(*std::move(correlation), n, alpha);
  absl::StatusOr<IcdResult> result =
      RunTsIcd(static_cast<int>(series.cols()), window, &ci, options);
  if (!result.ok()) return result.status();
  CausalAnalysis analysis;
  analysis.algorithm = "ts-icd";
  analysis.names = TemporalNodeNames(variable_names, window);
  analysis.result = *std::move(result);
  analysis.tests_per_size = ci.tests_per_size();
  analysis.tests = ci.records();
  analysis.alpha = alpha;
  analysis.num_samples = n;
  analysis.window = window;
  return analysis;
}

std::string TestsJson(const CausalAnalysis& a) {
  const std::vector<std::string>& names = a.names;
  const Pag& pag = a.result.pag;
  std::string out = "{\n";
  absl::StrAppend(&out, "  \"algorithm\": ", JsonString(a.algorithm), ",\n");
  absl::StrAppend(&out, "  \"alpha\": ", JsonNumber(a.alpha), ",\n");
  absl::StrAppend(&out, "  \"n\": ", a.num_samples, ",\n");
  if (a.window > 0) absl::StrAppend(&out, "  \"window\": ", a.window, ",\n");
  std::vector<int> all(names.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  absl::StrAppend(&out, "  \"nodes\": ", JsonNames(names, all), ",\n");
  absl::StrAppend(&out, "  \"ci_tests_per_cond_size\": [", absl::StrJoin(a.tests_per_size, ", "),
                  "],\n");
  std::int64_t total = 0;
  for (std::int64_t c : a.tests_per_size) total += c;
  absl::StrAppend(&out, "  \"total_ci_tests\": ", total, ",\n");
  absl::StrAppend(&out, "  \"sepsets\": {");
  bool first = true;
  for (int i = 0; i < pag.num_nodes(); ++i) {
    for (int j = i + 1; j < pag.num_nodes(); ++j) {
      // Every pair, as causality-lab's SeparationSet (and tests/data/icd): [] for adjacent ones.
      absl::StrAppend(&out, first ? "\n" : ",\n", "    ",
                      JsonString(absl::StrCat(names[i], "|", names[j])), ": ",
                      JsonNames(names, a.result.sepsets.Get(i, j)));
      first = false;
    }
  }
  absl::StrAppend(&out, first ? "},\n" : "\n  },\n");
  absl::StrAppend(&out, "  \"tests\": [");
  for (size_t t = 0; t < a.tests.size(); ++t) {
    const CiRecord& r = a.tests[t];
    absl::StrAppend(&out, t == 0 ? "\n" : ",\n", "    {\"x\": ", JsonString(names[r.x]),
                    ", \"y\": ", JsonString(names[r.y]), ", \"z\": ", JsonNames(names, r.z),
                    ", \"p_value\": ", JsonNumber(r.score),
                    ", \"independent\": ", r.independent ? "true" : "false", "}");
  }
  absl::StrAppend(&out, a.tests.empty() ? "]\n" : "\n  ]\n", "}\n");
  return out;
}

absl::Status WriteCausalOutputs(const CausalAnalysis& analysis, const std::string& out_dir,
                                const std::string& dot_program) {
  std::error_code ec;
  std::filesystem::create_directories(out_dir, ec);
  if (ec) {
    return absl::InternalError(
        absl::StrCat("cannot create output folder '", out_dir, "': ", ec.message()));
  }
  const std::filesystem::path dir(out_dir);
  const Pag& pag = analysis.result.pag;
  const std::pair<const char*, std::string> files[] = {
      {"pag.csv", PagToCsv(pag, analysis.names)},
      {"pag.txt", PagToText(pag, analysis.names)},
      {"pag.dot", PagToDot(pag, analysis.names)},
      {"tests.json", TestsJson(analysis)},
  };
  for (const auto& [name, contents] : files) {
    if (absl::Status s = WriteFileAtomic((dir / name).string(), contents); !s.ok()) return s;
  }
  return RenderSvg(dot_program, (dir / "pag.dot").string(), (dir / "pag.svg").string(),
                   "pag.csv, pag.txt, pag.dot, tests.json");
}

absl::StatusOr<std::int64_t> ParseSampleCount(const std::string& text) {
  std::int64_t n = 0;
  if (!absl::SimpleAtoi(text, &n) || n < 1) {
    return absl::InvalidArgumentError(absl::StrCat("--n must be a positive integer, got '", text, "'"));
  }
  return n;
}

absl::StatusOr<double> ParseAlpha(const std::string& text) {
  double alpha = 0;
  if (!absl::SimpleAtod(text, &alpha) || !(alpha > 0.0 && alpha < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("--alpha must be a number in (0, 1), got '", text, "'"));
  }
  return alpha;
}

absl::StatusOr<int> ParseWindow(const std::string& text) {
  int window = 0;
  if (!absl::SimpleAtoi(text, &window) || window < 2) {
    return absl::InvalidArgumentError(absl::StrCat("--window must be an integer >= 2, got '", text, "'"));
  }
  return window;
}

absl::Status CheckCausalCommandOptions(const CausalCommandOptions& o) {
  const bool have_n = o.num_samples != 0, have_window = o.window != 0;
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out DIR is required");
  if (have_n && o.num_samples < 1) {
    return absl::InvalidArgumentError(absl::StrCat("--n must be a positive integer, got ", o.num_samples));
  }
  if (!(o.alpha > 0.0 && o.alpha < 1.0)) {
    return absl::InvalidArgumentError(absl::StrCat("--alpha must be a number in (0, 1), got ", o.alpha));
  }
  if (have_window && o.window < 2) {
    return absl::InvalidArgumentError(absl::StrCat("--window must be an integer >= 2, got ", o.window));
  }
  if (o.temporal) {
    if (o.series_path.empty()) return absl::InvalidArgumentError("--temporal needs --series X.csv");
    if (!have_window) return absl::InvalidArgumentError("--temporal needs --window W");
    if (!o.data_path.empty() || !o.corr_path.empty() || have_n || !o.names.empty()) {
      return absl::InvalidArgumentError(
          "--temporal takes --series and --window, not --data, --corr, --n or --names");
    }
    return absl::OkStatus();
  }
  if (!o.series_path.empty() || have_window) {
    return absl::InvalidArgumentError("--series and --window need --temporal");
  }
  if (o.data_path.empty() == o.corr_path.empty()) {
    return absl::InvalidArgumentError("give exactly one of --data X.csv or --corr R.csv");
  }
  if (!o.corr_path.empty() && !have_n) {
    return absl::InvalidArgumentError("--corr needs --n N (the number of samples)");
  }
  if (!o.data_path.empty() && (have_n || !o.names.empty())) {
    return absl::InvalidArgumentError(
        "--data takes the node names from its header and n from its rows; drop --n and --names");
  }
  return absl::OkStatus();
}

absl::StatusOr<CausalCommandOptions> ParseCausalCommandArgs(const std::vector<std::string>& args) {
  CausalCommandOptions o;
  for (size_t i = 0; i < args.size(); ++i) {
    std::string flag = args[i];
    std::string inline_value;
    bool has_inline = false;
    if (const size_t eq = flag.find('='); absl::StartsWith(flag, "--") && eq != std::string::npos) {
      inline_value = flag.substr(eq + 1);
      flag = flag.substr(0, eq);
      has_inline = true;
    }
    auto value = [&]() { return FlagValue(args, &i, flag, inline_value, has_inline); };
    if (flag == "--temporal") {
      if (has_inline) return absl::InvalidArgumentError("flag --temporal takes no value");
      o.temporal = true;
      continue;
    }
    absl::StatusOr<std::string> v;
    if (flag == "--data" || flag == "--corr" || flag == "--series" || flag == "--out" ||
        flag == "--n" || flag == "--names" || flag == "--alpha" || flag == "--window") {
      v = value();
      if (!v.ok()) return v.status();
    } else {
      return absl::InvalidArgumentError(absl::StrCat("unknown flag '", args[i], "'"));
    }
    if (flag == "--data") {
      o.data_path = *v;
    } else if (flag == "--corr") {
      o.corr_path = *v;
    } else if (flag == "--series") {
      o.series_path = *v;
    } else if (flag == "--out") {
      o.out_dir = *v;
    } else if (flag == "--n") {
      absl::StatusOr<std::int64_t> n = ParseSampleCount(*v);
      if (!n.ok()) return n.status();
      o.num_samples = *n;
    } else if (flag == "--names") {
      o.names = absl::StrSplit(*v, ',');
    } else if (flag == "--alpha") {
      absl::StatusOr<double> a = ParseAlpha(*v);
      if (!a.ok()) return a.status();
      o.alpha = *a;
    } else if (flag == "--window") {
      absl::StatusOr<int> w = ParseWindow(*v);
      if (!w.ok()) return w.status();
      o.window = *w;
    }
  }
  if (absl::Status s = CheckCausalCommandOptions(o); !s.ok()) return s;
  return o;
}

absl::Status RunCausal(const CausalCommandOptions& o) {
  absl::StatusOr<CausalAnalysis> analysis;
  if (o.temporal) {
    absl::StatusOr<CsvTable> table = ReadNamedTable(o.series_path, "series");
    if (!table.ok()) return table.status();
    analysis = AnalyzeTimeSeries(ToMatrix(*table), o.window, o.alpha, table->header);
  } else if (!o.data_path.empty()) {
    absl::StatusOr<CsvTable> table = ReadNamedTable(o.data_path, "data");
    if (!table.ok()) return table.status();
    absl::StatusOr<Eigen::MatrixXd> correlation = PearsonCorrelation(ToMatrix(*table));
    if (!correlation.ok()) {
      return absl::InvalidArgumentError(absl::StrCat("data ", o.data_path, ": ",
                                                     correlation.status().message()));
    }
    analysis = AnalyzeCorrelation(*correlation, static_cast<std::int64_t>(table->rows.size()),
                                  o.alpha, table->header);
  } else {
    absl::StatusOr<CsvTable> table = ReadNumericCsv(o.corr_path, /*has_header=*/false);
    if (!table.ok()) return table.status();
    const size_t p = table->rows.size();
    if (p == 0 || table->rows[0].size() != p) {
      return absl::InvalidArgumentError(absl::StrCat(
          "correlation matrix ", o.corr_path, " is ", p, " x ", p == 0 ? 0 : table->rows[0].size(),
          ", not square"));
    }
    std::vector<std::string> names = o.names;
    if (names.empty()) {
      for (size_t i = 0; i < p; ++i) names.push_back(absl::StrCat("X", i));
    }
    if (absl::Status s = CheckNames(names, "--names"); !s.ok()) return s;
    if (names.size() != p) {
      return absl::InvalidArgumentError(absl::StrCat("--names has ", names.size(),
                                                     " names for a ", p, "-variable matrix"));
    }
    analysis = AnalyzeCorrelation(ToMatrix(*table), o.num_samples, o.alpha, std::move(names));
  }
  if (!analysis.ok()) return analysis.status();
  return WriteCausalOutputs(*analysis, o.out_dir, o.dot_program);
}

}  // namespace avdrl::causal
