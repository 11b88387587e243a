// DeferredFileSink: an spdlog sink that keeps the formatted lines in memory until Open(path), then
// writes them and everything after to that file (appending). A process that must not write into a
// folder before it owns it (the learner's run dir: lock and binds first) logs from its first line
// and loses nothing; if it never opens the file, the folder is left untouched.
#ifndef AVDRL_COMMON_UTIL_DEFERRED_FILE_SINK_H_
#define AVDRL_COMMON_UTIL_DEFERRED_FILE_SINK_H_

#include <cstdio>
#include <mutex>
#include <string>
#include <vector>

#include "spdlog/details/file_helper.h"
#include "spdlog/sinks/base_sink.h"

namespace avdrl::util {

class DeferredFileSink final : public spdlog::sinks::base_sink<std::mutex> {
 public:
  // Opens `path` for appending and writes the lines kept so far. Throws spdlog::spdlog_ex when
  // the file cannot be opened (the lines stay kept).
  void Open(const std::string& path) {
    std::lock_guard<std::mutex> lock(mutex_);
    file_.open(path, /*truncate=*/false);
    open_ = true;
    for (const std::string& line : kept_) {
      spdlog::memory_buf_t buf;
      buf.append(line.data(), line.data() + line.size());
      file_.write(buf);
    }
    kept_.clear();
    file_.flush();
  }

 protected:
  void sink_it_(const spdlog::details::log_msg& msg) override {
    spdlog::memory_buf_t formatted;
    formatter_->format(msg, formatted);
    if (open_) {
      file_.write(formatted);
    } else if (kept_.size() < kMaxKept) {
      kept_.emplace_back(formatted.data(), formatted.size());
    }
  }
  void flush_() override {
    if (open_) file_.flush();
  }

 private:
  static constexpr size_t kMaxKept = 10000;  // a bound, in case Open never comes
  spdlog::details::file_helper file_;
  bool open_ = false;
  std::vector<std::string> kept_;
};

}  // namespace avdrl::util

#endif  // AVDRL_COMMON_UTIL_DEFERRED_FILE_SINK_H_
