#include "evaluator/progress.h"

#include <unistd.h>

#include <algorithm>

#include "absl/strings/str_format.h"

namespace avdrl::evaluator {
namespace {

constexpr int kBarWidth = 30;  // characters
constexpr std::chrono::milliseconds kRedrawInterval{100};

}  // namespace

ProgressBar::ProgressBar(std::string label, int total, bool enabled, std::FILE* stream, std::string unit)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), enabled_(enabled && total > 0), stream_(stream),
      tty_(::isatty(::fileno(stream)) != 0), start_(std::chrono::steady_clock::now()),
      last_draw_(start_ - kRedrawInterval) {}

std::string ProgressBar::Format(const std::string& label, int done, int total, double elapsed_s,
                                const std::string& unit) {
  const double frac = total > 0 ? std::clamp(static_cast<double>(done) / total, 0.0, 1.0) : 1.0;
  const int fill = static_cast<int>(frac * kBarWidth);
  std::string bar(fill, '#');
  bar.append(kBarWidth - fill, '.');
  const double rate = elapsed_s > 0 ? done / elapsed_s : 0;
  std::string eta = "";
  if (done > 0 && done < total && rate > 0) eta = absl::StrFormat(", ETA %.0f s", (total - done) / rate);
  return absl::StrFormat("%s [%s] %d/%d %s, %.1f/s%s", label, bar, done, total, unit, rate, eta);
}

void ProgressBar::Update(int done) {
  if (!enabled_ || finished_) return;
  done_ = done;
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  if (tty_) {
    if (now - last_draw_ < kRedrawInterval && done < total_) return;
    last_draw_ = now;
    std::fprintf(stream_, "\r%s\033[K", Format(label_, done, total_, elapsed, unit_).c_str());
    std::fflush(stream_);
    return;
  }
  const int decile = done * 10 / total_;
  if (decile == last_decile_) return;
  last_decile_ = decile;
  std::fprintf(stream_, "%s\n", Format(label_, done, total_, elapsed, unit_).c_str());
  std::fflush(stream_);
}

void ProgressBar::Finish() {
  if (!enabled_ || finished_) return;
  if (tty_) {
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
    std::fprintf(stream_, "\r%s\033[K\n", Format(label_, done_, total_, elapsed, unit_).c_str());
    std::fflush(stream_);
  }
  finished_ = true;
}

}  // namespace avdrl::evaluator
