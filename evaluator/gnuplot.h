// Figures through gnuplot (a Debian package): a figure is a gnuplot script of plotting commands
// beside the data files it reads; FigureRenderer writes NAME.gp into a folder and runs gnuplot in
// that folder to make NAME.svg and NAME.png. Without gnuplot the scripts and data are still
// written and the figure is reported as not rendered, so a report can say so.
// Not thread-safe.
#ifndef AVDRL_EVALUATOR_GNUPLOT_H_
#define AVDRL_EVALUATOR_GNUPLOT_H_

#include <chrono>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/string_view.h"

namespace avdrl::evaluator {

struct FigureSize {
  int width_px = 900;
  int height_px = 600;
};

// What a report needs to show one figure.
struct Figure {
  std::string name;                     // NAME: NAME.svg, NAME.png, NAME.gp in the folder
  std::string title;
  std::string caption;
  std::vector<std::string> data_files;  // the CSV files behind it (relative to the folder)
  bool rendered = false;                // NAME.svg and NAME.png exist
  std::string error;                    // why not, when not rendered
};

class FigureRenderer {
 public:
  // `binary`: the gnuplot executable (looked up on PATH); empty: the AVDRL_GNUPLOT environment
  // variable, else "gnuplot". Whether it runs is checked once, here.
  explicit FigureRenderer(std::string binary = "",
                          std::chrono::seconds timeout = std::chrono::seconds(60));

  bool available() const { return available_; }
  const std::string& binary() const { return binary_; }

  // Writes dir/NAME.gp with `commands` and renders it. The commands must not set the terminal or
  // the output; they should start with `reset` (the script runs twice, for SVG and PNG) and read
  // data files by names relative to `dir`. A gnuplot failure is recorded in figure.error (and
  // returned), never fatal to the caller's other figures.
  absl::Status Render(const std::string& dir, const std::string& commands, FigureSize size,
                      Figure* figure);

 private:
  std::string binary_;
  std::chrono::seconds timeout_;
  bool available_ = false;
};

// A gnuplot single-quoted string literal of `s` ('' stands for a quote inside).
std::string GnuplotQuote(absl::string_view s);

// Runs `argv` (argv[0] looked up on PATH) in folder `cwd` with stdin from /dev/null, collecting
// stdout and stderr together into *output; kills it (SIGKILL, by its pid) after `timeout`.
// Returns the exit status; Internal when it cannot be started, DeadlineExceeded on timeout.
absl::Status RunProcess(const std::vector<std::string>& argv, const std::string& cwd,
                        std::chrono::milliseconds timeout, std::string* output);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_GNUPLOT_H_
