#include "tests/common/causal/test_util.h"

#include <cstdio>
#include <cstdlib>

#include "absl/status/status.h"
#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"

namespace avdrl::causal::testing {
namespace {

class JsonParser {
 public:
  explicit JsonParser(absl::string_view text) : text_(text) {}

  absl::StatusOr<Json> Parse() {
    absl::StatusOr<Json> v = Value();
    if (!v.ok()) return v;
    SkipSpace();
    if (pos_ != text_.size()) return Error("trailing characters");
    return v;
  }

 private:
  absl::Status Error(absl::string_view what) const {
    return absl::InvalidArgumentError(absl::StrCat("JSON: ", what, " at offset ", pos_));
  }
  void SkipSpace() {
    while (pos_ < text_.size() && absl::ascii_isspace(static_cast<unsigned char>(text_[pos_]))) ++pos_;
  }
  bool Consume(absl::string_view token) {
    if (text_.substr(pos_, token.size()) != token) return false;
    pos_ += token.size();
    return true;
  }
  absl::StatusOr<std::string> String() {
    if (!Consume("\"")) return Error("expected a string");
    std::string out;
    while (pos_ < text_.size() && text_[pos_] != '"') {
      char c = text_[pos_++];
      if (c == '\\') {
        if (pos_ >= text_.size()) return Error("bad escape");
        const char e = text_[pos_++];
        switch (e) {
          case 'n': c = '\n'; break;
          case 't': c = '\t'; break;
          case 'u': {
            int code = 0;
            if (pos_ + 4 > text_.size() ||
                !absl::SimpleHexAtoi(text_.substr(pos_, 4), &code)) {
              return Error("bad \\u escape");
            }
            pos_ += 4;
            c = static_cast<char>(code);
            break;
          }
          default: c = e;
        }
      }
      out += c;
    }
    if (!Consume("\"")) return Error("unterminated string");
    return out;
  }
  absl::StatusOr<Json> Value() {
    SkipSpace();
    Json v;
    if (pos_ >= text_.size()) return Error("unexpected end");
    const char c = text_[pos_];
    if (c == '{') {
      ++pos_;
      v.type = Json::Type::kObject;
      SkipSpace();
      if (Consume("}")) return v;
      while (true) {
        SkipSpace();
        absl::StatusOr<std::string> key = String();
        if (!key.ok()) return key.status();
        SkipSpace();
        if (!Consume(":")) return Error("expected ':'");
        absl::StatusOr<Json> item = Value();
        if (!item.ok()) return item;
        v.object.emplace_back(*key, *std::move(item));
        SkipSpace();
        if (Consume("}")) return v;
        if (!Consume(",")) return Error("expected ',' or '}'");
      }
    }
    if (c == '[') {
      ++pos_;
      v.type = Json::Type::kArray;
      SkipSpace();
      if (Consume("]")) return v;
      while (true) {
        absl::StatusOr<Json> item = Value();
        if (!item.ok()) return item;
        v.array.push_back(*std::move(item));
        SkipSpace();
        if (Consume("]")) return v;
        if (!Consume(",")) return Error("expected ',' or ']'");
      }
    }
    if (c == '"') {
      absl::StatusOr<std::string> s = String();
      if (!s.ok()) return s.status();
      v.type = Json::Type::kString;
      v.string = *s;
      return v;
    }
    if (Consume("true")) {
      v.type = Json::Type::kBool;
      v.boolean = true;
      return v;
    }
    if (Consume("false")) {
      v.type = Json::Type::kBool;
      return v;
    }
    if (Consume("null")) return v;
    const size_t start = pos_;
    while (pos_ < text_.size() && (absl::ascii_isdigit(static_cast<unsigned char>(text_[pos_])) ||
                                   text_[pos_] == '-' || text_[pos_] == '+' || text_[pos_] == '.' ||
                                   text_[pos_] == 'e' || text_[pos_] == 'E')) {
      ++pos_;
    }
    v.type = Json::Type::kNumber;
    if (start == pos_ || !absl::SimpleAtod(text_.substr(start, pos_ - start), &v.number)) {
      return Error("bad value");
    }
    return v;
  }

  absl::string_view text_;
  size_t pos_ = 0;
};

absl::Status LineError(const std::string& path, int line, absl::string_view what) {
  return absl::InvalidArgumentError(absl::StrCat(path, ":", line, ": ", what));
}

}  // namespace

const Json& Json::operator[](absl::string_view key) const {
  for (const auto& [k, v] : object) {
    if (k == key) return v;
  }
  std::fprintf(stderr, "JSON key '%s' not found\n", std::string(key).c_str());
  std::abort();
}

bool Json::Has(absl::string_view key) const {
  for (const auto& [k, v] : object) {
    if (k == key) return true;
  }
  return false;
}

absl::StatusOr<Json> ParseJson(absl::string_view text) { return JsonParser(text).Parse(); }

std::string IcdExamplePath(absl::string_view name) {
  return absl::StrCat(AVDRL_SOURCE_DIR, "/tests/data/icd/", name);
}

std::string TestDataPath(absl::string_view name) {
  return absl::StrCat(AVDRL_SOURCE_DIR, "/tests/common/causal/data/", name);
}

absl::StatusOr<std::vector<ReferenceCase>> ReadReferenceCases(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  std::vector<absl::string_view> lines = absl::StrSplit(*text, '\n', absl::SkipEmpty());
  std::vector<ReferenceCase> cases;
  size_t i = 0;
  auto numbers = [](absl::string_view line, std::vector<double>* out) {
    out->clear();
    for (absl::string_view cell : absl::StrSplit(line, ' ', absl::SkipEmpty())) {
      double v = 0;
      if (!absl::SimpleAtod(cell, &v)) return false;
      out->push_back(v);
    }
    return true;
  };
  std::vector<double> row;
  while (i < lines.size()) {
    std::vector<std::string> head = absl::StrSplit(lines[i], ' ', absl::SkipEmpty());
    const int line_no = static_cast<int>(i) + 1;
    if (head.size() != 2 || head[0] != "CASE") return LineError(path, line_no, "expected CASE");
    ReferenceCase c;
    c.name = head[1];
    ++i;
    while (i < lines.size() && lines[i] != "END") {
      std::vector<std::string> f = absl::StrSplit(lines[i], ' ', absl::SkipEmpty());
      const int ln = static_cast<int>(i) + 1;
      ++i;
      if (f.empty()) continue;
      const std::string& key = f[0];
      auto int_field = [&](int index, auto* out) {
        return index < static_cast<int>(f.size()) && absl::SimpleAtoi(f[index], out);
      };
      bool ok = true;
      if (key == "KIND") {
        c.kind = f.size() > 1 ? f[1] : "";
      } else if (key == "NODES") {
        ok = int_field(1, &c.nodes);
      } else if (key == "VARS") {
        ok = int_field(1, &c.vars);
      } else if (key == "WINDOW") {
        ok = int_field(1, &c.window);
      } else if (key == "N") {
        ok = int_field(1, &c.n);
      } else if (key == "ALPHA") {
        ok = f.size() > 1 && absl::SimpleAtod(f[1], &c.alpha);
      } else if (key == "SELECTION") {
        int s = 1;
        ok = int_field(1, &s);
        c.selection_bias = s != 0;
      } else if (key == "DAG") {
        ok = int_field(1, &c.dag_nodes) && f.size() % 2 == 0;
        for (size_t e = 2; ok && e + 1 < f.size(); e += 2) {
          int p = 0, q = 0;
          ok = absl::SimpleAtoi(f[e], &p) && absl::SimpleAtoi(f[e + 1], &q);
          c.dag_edges.emplace_back(p, q);
        }
      } else if (key == "CORR" || key == "ATTENTION" || key == "SERIES") {
        c.matrix_kind = key;
        int rows = 0;
        if (key == "CORR") rows = c.kind == "tsicd_corr" ? c.vars * c.window : c.nodes;
        if (key == "ATTENTION") rows = c.nodes;
        if (key == "SERIES") ok = int_field(1, &rows);
        std::vector<std::vector<double>> data;
        for (int r = 0; ok && r < rows && i < lines.size(); ++r, ++i) {
          ok = numbers(lines[i], &row);
          data.push_back(row);
        }
        ok = ok && static_cast<int>(data.size()) == rows && rows > 0;
        if (ok) {
          c.matrix.resize(rows, static_cast<Eigen::Index>(data[0].size()));
          for (int r = 0; ok && r < rows; ++r) {
            ok = data[r].size() == data[0].size();
            for (size_t k = 0; ok && k < data[r].size(); ++k) c.matrix(r, k) = data[r][k];
          }
        }
      } else if (key == "COUNTS") {
        for (size_t k = 1; ok && k < f.size(); ++k) {
          std::int64_t v = 0;
          ok = absl::SimpleAtoi(f[k], &v);
          c.counts.push_back(v);
        }
      } else if (key == "PAG") {
        const int p = absl::StartsWith(c.kind, "tsicd") ? c.vars * c.window : c.nodes;
        c.pag.resize(p, p);
        for (int r = 0; ok && r < p && i < lines.size(); ++r, ++i) {
          ok = numbers(lines[i], &row) && static_cast<int>(row.size()) == p;
          for (int k = 0; ok && k < p; ++k) c.pag(r, k) = static_cast<int>(row[k]);
        }
      } else {
        return LineError(path, ln, absl::StrCat("unknown field '", key, "'"));
      }
      if (!ok) return LineError(path, ln, absl::StrCat("bad field '", key, "'"));
    }
    if (i >= lines.size()) return LineError(path, static_cast<int>(i), "missing END");
    ++i;
    cases.push_back(std::move(c));
  }
  return cases;
}

}  // namespace avdrl::causal::testing
