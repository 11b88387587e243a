// LogLimiter: bounds how often one kind of log line is written. A client that sends 2,000 bad
// frames must not add 2,000 lines to learner.log; the counts stay exact in the status and the
// metrics, the log keeps the first few of each kind per window and says how many it left out.
//
// Not thread-safe: the caller serialises (the learner's network thread owns its limiter).
#ifndef AVDRL_COMMON_SERVICE_LOG_LIMITER_H_
#define AVDRL_COMMON_SERVICE_LOG_LIMITER_H_

#include <chrono>
#include <cstdint>
#include <map>
#include <string>

namespace avdrl::service {

class LogLimiter {
 public:
  using Clock = std::chrono::steady_clock;

  // Up to `burst` lines per key in each `window`.
  LogLimiter(int burst, std::chrono::milliseconds window) : burst_(burst), window_(window) {}

  // Whether a line of kind `key` may be written at `now`. When it may, *suppressed (if not null)
  // gets the number of lines of that kind left out since the last one written, for the caller to
  // mention; keys are kept for at most kMaxKeys kinds (the oldest window is dropped beyond that).
  bool Allow(const std::string& key, Clock::time_point now, int64_t* suppressed = nullptr) {
    auto it = keys_.find(key);
    if (it == keys_.end()) {
      if (keys_.size() >= kMaxKeys) keys_.erase(keys_.begin());
      it = keys_.emplace(key, Entry{now, 0, 0}).first;
    }
    Entry& e = it->second;
    if (now - e.window_start >= window_) {
      e.window_start = now;
      e.written = 0;
    }
    if (e.written >= burst_) {
      ++e.suppressed;
      return false;
    }
    ++e.written;
    if (suppressed != nullptr) *suppressed = e.suppressed;
    e.suppressed = 0;
    return true;
  }

 private:
  static constexpr size_t kMaxKeys = 256;
  struct Entry {
    Clock::time_point window_start;
    int written;
    int64_t suppressed;
  };
  int burst_;
  std::chrono::milliseconds window_;
  std::map<std::string, Entry> keys_;
};

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_LOG_LIMITER_H_
