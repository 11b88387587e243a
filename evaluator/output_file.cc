#include "evaluator/output_file.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>

#include "absl/strings/str_cat.h"

namespace avdrl::evaluator {
namespace {

absl::Status ErrnoError(absl::string_view what, const std::string& path) {
  return absl::InternalError(absl::StrCat(what, " '", path, "': ", std::strerror(errno)));
}

}  // namespace

absl::StatusOr<std::unique_ptr<StreamingFile>> StreamingFile::Create(const std::string& path) {
  const std::filesystem::path target(path);
  const std::filesystem::path dir =
      target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  std::string tmp = (dir / absl::StrCat(".", target.filename().string(), ".tmpXXXXXX")).string();
  const int fd = mkstemp(tmp.data());
  if (fd < 0) return ErrnoError("cannot create a temporary file for", path);
  ::fchmod(fd, 0644);  // mkstemp's 0600 would make reports unreadable to others
  return std::unique_ptr<StreamingFile>(new StreamingFile(path, std::move(tmp), fd));
}

StreamingFile::~StreamingFile() {
  if (fd_ >= 0) {
    ::close(fd_);
    ::unlink(tmp_.c_str());
  }
}

absl::Status StreamingFile::Append(absl::string_view data) {
  if (fd_ < 0) return absl::FailedPreconditionError(absl::StrCat("'", path_, "' is closed"));
  size_t written = 0;
  while (written < data.size()) {
    const ssize_t n = ::write(fd_, data.data() + written, data.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      return ErrnoError("cannot write", tmp_);
    }
    written += static_cast<size_t>(n);
  }
  return absl::OkStatus();
}

absl::Status StreamingFile::Commit() {
  if (fd_ < 0) return absl::FailedPreconditionError(absl::StrCat("'", path_, "' is closed"));
  const int fd = fd_;
  fd_ = -1;
  if (::fsync(fd) != 0) {
    const absl::Status st = ErrnoError("cannot flush", tmp_);
    ::close(fd);
    ::unlink(tmp_.c_str());
    return st;
  }
  if (::close(fd) != 0) {
    const absl::Status st = ErrnoError("cannot close", tmp_);
    ::unlink(tmp_.c_str());
    return st;
  }
  if (::rename(tmp_.c_str(), path_.c_str()) != 0) {
    const absl::Status st = ErrnoError("cannot rename the temporary file onto", path_);
    ::unlink(tmp_.c_str());
    return st;
  }
  return absl::OkStatus();
}

absl::Status WriteOutputFile(const std::string& path, absl::string_view contents) {
  absl::StatusOr<std::unique_ptr<StreamingFile>> file = StreamingFile::Create(path);
  if (!file.ok()) return file.status();
  if (absl::Status st = (*file)->Append(contents); !st.ok()) return st;
  return (*file)->Commit();
}

}  // namespace avdrl::evaluator
