// Small file-system helpers with Status results.
#ifndef AVDRL_COMMON_UTIL_FILES_H_
#define AVDRL_COMMON_UTIL_FILES_H_

#include <memory>
#include <string>
#include <utility>
#include "absl/strings/string_view.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace avdrl {

// Reads the whole file. NotFound if it does not exist, Internal on a read error.
absl::StatusOr<std::string> ReadFile(const std::string& path);

// The project's one atomic file writer. A file written piece by piece into a temporary beside its
// path (".<name>.tmpXXXXXX") and renamed onto it by Commit() after an fsync, then the folder is
// fsynced (best effort), so a reader sees either the old file or the whole new one, never a
// partial write. Without Commit() (an error, an exception), the destructor removes the temporary
// and the old file stays. Used for checkpoints, configs, reports, traces, CSVs and key files.
// Not thread-safe.
class AtomicFile {
 public:
  // The mode of a new file: 0666 less the process's umask, as for any ordinary file (so that
  // reports and checkpoints are readable by others as usual).
  static constexpr int kUmaskMode = -1;

  // Creates the temporary with `mode` (exactly, e.g. 0600 for a secret key; or kUmaskMode).
  // Internal error naming the path when the folder is not writable.
  static absl::StatusOr<std::unique_ptr<AtomicFile>> Create(const std::string& path, int mode = kUmaskMode);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  absl::Status Append(absl::string_view data);
  // fsync, close, rename onto the path, fsync the folder. FailedPrecondition when called twice.
  absl::Status Commit();

  const std::string& path() const { return path_; }

 private:
  AtomicFile(std::string path, std::string tmp, int fd)
      : path_(std::move(path)), tmp_(std::move(tmp)), fd_(fd) {}

  std::string path_;
  std::string tmp_;
  int fd_;  // -1 once closed
};

// Writes `contents` to `path` atomically (AtomicFile, one Append).
absl::Status WriteFileAtomic(const std::string& path, absl::string_view contents,
                             int mode = AtomicFile::kUmaskMode);

}  // namespace avdrl

#endif  // AVDRL_COMMON_UTIL_FILES_H_
