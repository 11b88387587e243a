// A static HTML report (index.html): sections of text, tables and figures (PNG shown, linked to
// the SVG, the gnuplot script and the CSV files behind it). One self-contained file with inline
// CSS and relative links, so a report folder can be copied or served as it is.
// Not thread-safe.
#ifndef AVDRL_EVALUATOR_HTML_REPORT_H_
#define AVDRL_EVALUATOR_HTML_REPORT_H_

#include <string>
#include <utility>
#include <vector>

#include "absl/strings/string_view.h"
#include "evaluator/gnuplot.h"

namespace avdrl::evaluator {

struct HtmlTable {
  std::string caption;
  std::vector<std::string> header;             // no header row when empty (or all empty)
  std::vector<std::vector<std::string>> rows;  // cells as text (escaped when rendered)
};

class HtmlReport {
 public:
  explicit HtmlReport(std::string title) : title_(std::move(title)) {}

  // Subsequent content goes into a new section with this heading (h2) or subsection (h3).
  void Section(const std::string& heading);
  void Subsection(const std::string& heading);
  void Paragraph(const std::string& text);  // plain text, escaped
  void Html(const std::string& html);       // trusted markup, inserted as it is
  void Table(const HtmlTable& table);
  // A figure; `prefix` is the folder of its files relative to the report ("" or "explain/").
  void AddFigure(const Figure& figure, const std::string& prefix = "");
  // A list of links (text, relative href).
  void Links(const std::vector<std::pair<std::string, std::string>>& links);

  std::string Render() const;
  // The content added so far, without the page around it (to embed in another report).
  const std::string& body() const { return body_; }

 private:
  std::string title_;
  std::string body_;
};

std::string HtmlEscape(absl::string_view text);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_HTML_REPORT_H_
