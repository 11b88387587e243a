// A progress bar on stderr: redrawn in place on a terminal (at most every 100 ms), one line per
// 10% otherwise (logs, CI). Not thread-safe: call it from one thread.
#ifndef AVDRL_EVALUATOR_PROGRESS_H_
#define AVDRL_EVALUATOR_PROGRESS_H_

#include <chrono>
#include <cstdio>
#include <string>

namespace avdrl::evaluator {

class ProgressBar {
 public:
  // `enabled` false: prints nothing. `stream` defaults to stderr.
  // `unit` names what is counted ("episodes", "lane changes").
  ProgressBar(std::string label, int total, bool enabled, std::FILE* stream = stderr,
              std::string unit = "episodes");
  ~ProgressBar() { Finish(); }

  void Update(int done);
  // Draws the final state and ends the line (idempotent).
  void Finish();

  // The bar's text for `done` of `total` after `elapsed_s` (exposed for tests).
  static std::string Format(const std::string& label, int done, int total, double elapsed_s,
                            const std::string& unit = "episodes");

 private:
  std::string label_;
  std::string unit_;
  int total_;
  bool enabled_;
  std::FILE* stream_;
  bool tty_;
  bool finished_ = false;
  int done_ = 0;
  int last_decile_ = -1;
  std::chrono::steady_clock::time_point start_, last_draw_;
};

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_PROGRESS_H_
