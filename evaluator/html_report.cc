#include "evaluator/html_report.h"

#include <algorithm>

#include "absl/strings/str_cat.h"

namespace avdrl::evaluator {
namespace {

constexpr char kStyle[] = R"css(
body { font-family: "DejaVu Sans", Helvetica, Arial, sans-serif; margin: 0 auto; max-width: 1180px;
       padding: 16px 28px 48px; color: #1d232a; background: #fff; line-height: 1.45; }
h1 { font-size: 1.7em; border-bottom: 2px solid #2b5b84; padding-bottom: 6px; }
h2 { font-size: 1.35em; margin-top: 2em; color: #2b5b84; border-bottom: 1px solid #d5dde5; }
h3 { font-size: 1.1em; margin-top: 1.4em; }
table { border-collapse: collapse; margin: 10px 0 18px; font-size: 0.92em; }
caption { text-align: left; font-weight: bold; padding: 4px 0; }
th, td { border: 1px solid #c9d2db; padding: 4px 10px; text-align: right; }
th { background: #eef3f7; }
td:first-child, th:first-child { text-align: left; }
tr:nth-child(even) td { background: #f8fafc; }
figure { margin: 14px 0 26px; }
figure img { max-width: 100%; border: 1px solid #d5dde5; }
figcaption { font-size: 0.9em; color: #444; margin-top: 4px; }
.files { font-size: 0.85em; color: #555; overflow-wrap: anywhere; }
.files a { margin-right: 10px; display: inline-block; }
.missing { background: #fff4e5; border: 1px solid #f0c36d; padding: 8px 12px; }
code { background: #f1f3f5; padding: 1px 4px; }
)css";

}  // namespace

std::string HtmlEscape(absl::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (char c : text) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&#39;"; break;
      default: out.push_back(c);
    }
  }
  return out;
}

void HtmlReport::Section(const std::string& heading) {
  absl::StrAppend(&body_, "<h2>", HtmlEscape(heading), "</h2>\n");
}

void HtmlReport::Subsection(const std::string& heading) {
  absl::StrAppend(&body_, "<h3>", HtmlEscape(heading), "</h3>\n");
}

void HtmlReport::Paragraph(const std::string& text) {
  absl::StrAppend(&body_, "<p>", HtmlEscape(text), "</p>\n");
}

void HtmlReport::Html(const std::string& html) { absl::StrAppend(&body_, html, "\n"); }

void HtmlReport::Table(const HtmlTable& t) {
  body_ += "<table>\n";
  if (!t.caption.empty()) absl::StrAppend(&body_, "<caption>", HtmlEscape(t.caption), "</caption>\n");
  const bool has_header =
      std::any_of(t.header.begin(), t.header.end(), [](const std::string& h) { return !h.empty(); });
  if (has_header) {
    body_ += "<tr>";
    for (const std::string& h : t.header) absl::StrAppend(&body_, "<th>", HtmlEscape(h), "</th>");
    body_ += "</tr>\n";
  }
  for (const auto& row : t.rows) {
    body_ += "<tr>";
    for (const std::string& c : row) absl::StrAppend(&body_, "<td>", HtmlEscape(c), "</td>");
    body_ += "</tr>\n";
  }
  body_ += "</table>\n";
}

void HtmlReport::AddFigure(const Figure& f, const std::string& prefix) {
  const std::string base = HtmlEscape(prefix + f.name);
  body_ += "<figure>\n";
  if (f.rendered) {
    absl::StrAppend(&body_, "<a href=\"", base, ".svg\"><img src=\"", base, ".png\" alt=\"",
                    HtmlEscape(f.title), "\"></a>\n");
  } else {
    absl::StrAppend(&body_, "<div class=\"missing\">Figure <b>", HtmlEscape(f.title),
                    "</b> was not rendered: ", HtmlEscape(f.error), "</div>\n");
  }
  absl::StrAppend(&body_, "<figcaption><b>", HtmlEscape(f.title), ".</b> ", HtmlEscape(f.caption),
                  "<div class=\"files\">");
  if (f.rendered) {
    absl::StrAppend(&body_, "<a href=\"", base, ".svg\">SVG</a><a href=\"", base, ".png\">PNG</a>");
  }
  absl::StrAppend(&body_, "<a href=\"", base, ".gp\">gnuplot script</a>");
  for (const std::string& d : f.data_files) {
    absl::StrAppend(&body_, "<a href=\"", HtmlEscape(prefix + d), "\">", HtmlEscape(d), "</a>");
  }
  body_ += "</div></figcaption>\n</figure>\n";
}

void HtmlReport::Links(const std::vector<std::pair<std::string, std::string>>& links) {
  body_ += "<ul>\n";
  for (const auto& [text, href] : links) {
    absl::StrAppend(&body_, "<li><a href=\"", HtmlEscape(href), "\">", HtmlEscape(text),
                    "</a></li>\n");
  }
  body_ += "</ul>\n";
}

std::string HtmlReport::Render() const {
  return absl::StrCat("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n",
                      "<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n",
                      "<title>", HtmlEscape(title_), "</title>\n<style>", kStyle,
                      "</style>\n</head>\n<body>\n<h1>", HtmlEscape(title_), "</h1>\n", body_,
                      "</body>\n</html>\n");
}

}  // namespace avdrl::evaluator
