// StreamingFile: a file written piece by piece into a temporary beside it and renamed onto its
// path by Commit(), so a reader never sees a half-written trace or CSV. Without Commit() (an error,
// an exception), the destructor removes the temporary and the old file stays.
// Not thread-safe.
#ifndef AVDRL_EVALUATOR_OUTPUT_FILE_H_
#define AVDRL_EVALUATOR_OUTPUT_FILE_H_

#include <memory>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/string_view.h"

namespace avdrl::evaluator {

class StreamingFile {
 public:
  // Creates the temporary. Internal error naming the path when the folder is not writable.
  static absl::StatusOr<std::unique_ptr<StreamingFile>> Create(const std::string& path);
  ~StreamingFile();
  StreamingFile(const StreamingFile&) = delete;
  StreamingFile& operator=(const StreamingFile&) = delete;

  absl::Status Append(absl::string_view data);
  // fsync, close and rename onto the path. REQUIRES: not committed yet.
  absl::Status Commit();

  const std::string& path() const { return path_; }

 private:
  StreamingFile(std::string path, std::string tmp, int fd)
      : path_(std::move(path)), tmp_(std::move(tmp)), fd_(fd) {}

  std::string path_;
  std::string tmp_;
  int fd_;  // -1 once closed
};

// Writes a whole report file the same way (readable by others: mode 0644, unlike mkstemp's 0600).
absl::Status WriteOutputFile(const std::string& path, absl::string_view contents);

}  // namespace avdrl::evaluator

#endif  // AVDRL_EVALUATOR_OUTPUT_FILE_H_
