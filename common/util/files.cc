#include "common/util/files.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#include "absl/strings/str_cat.h"

namespace avdrl {
namespace {

absl::Status ErrnoError(absl::string_view what, const std::string& path) {
  return absl::InternalError(absl::StrCat(what, " '", path, "': ", std::strerror(errno)));
}

}  // namespace

absl::StatusOr<std::string> ReadFile(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::exists(path, ec)) {
    return absl::NotFoundError(absl::StrCat("no such file: '", path, "'"));
  }
  if (std::filesystem::is_directory(path, ec)) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "' is a directory, not a file"));
  }
  std::ifstream in(path, std::ios::binary);
  if (!in) return ErrnoError("cannot open", path);
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) return ErrnoError("cannot read", path);
  return std::move(ss).str();
}

absl::StatusOr<std::unique_ptr<AtomicFile>> AtomicFile::Create(const std::string& path, int mode) {
  const std::filesystem::path target(path);
  const std::filesystem::path dir =
      target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  std::string tmp = (dir / absl::StrCat(".", target.filename().string(), ".tmpXXXXXX")).string();
  const int fd = mkstemp(tmp.data());
  if (fd < 0) return ErrnoError("cannot create a temporary file for", path);
  // mkstemp creates the file 0600.
  mode_t m;
  if (mode == kUmaskMode) {
    const mode_t mask = ::umask(0);
    ::umask(mask);
    m = 0666 & ~mask;
  } else {
    m = static_cast<mode_t>(mode);
  }
  if (::fchmod(fd, m) != 0) {
    const absl::Status st = ErrnoError("cannot set the mode of", tmp);
    ::close(fd);
    ::unlink(tmp.c_str());
    return st;
  }
  return std::unique_ptr<AtomicFile>(new AtomicFile(path, std::move(tmp), fd));
}

AtomicFile::~AtomicFile() {
  if (fd_ >= 0) {
    ::close(fd_);
    ::unlink(tmp_.c_str());
  }
}

absl::Status AtomicFile::Append(absl::string_view data) {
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

absl::Status AtomicFile::Commit() {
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
  const std::filesystem::path target(path_);
  const std::filesystem::path dir =
      target.has_parent_path() ? target.parent_path() : std::filesystem::path(".");
  const int dfd = ::open(dir.c_str(), O_RDONLY | O_DIRECTORY);
  if (dfd >= 0) {
    ::fsync(dfd);  // Best effort: makes the rename itself durable.
    ::close(dfd);
  }
  return absl::OkStatus();
}

absl::Status WriteFileAtomic(const std::string& path, absl::string_view contents, int mode) {
  absl::StatusOr<std::unique_ptr<AtomicFile>> file = AtomicFile::Create(path, mode);
  if (!file.ok()) return file.status();
  if (absl::Status st = (*file)->Append(contents); !st.ok()) return st;
  return (*file)->Commit();
}

}  // namespace avdrl
