// Small file-system helpers with Status results.
#ifndef AVDRL_COMMON_UTIL_FILES_H_
#define AVDRL_COMMON_UTIL_FILES_H_

#include <string>
#include "absl/strings/string_view.h"

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace avdrl {

// Reads the whole file. NotFound if it does not exist, Internal on a read error.
absl::StatusOr<std::string> ReadFile(const std::string& path);

// Writes `contents` to `path` atomically: a temporary file in the same folder, fsync, rename, and an
// fsync of the folder. A reader sees either the old file or the whole new one, never a partial write.
absl::Status WriteFileAtomic(const std::string& path, absl::string_view contents);

}  // namespace avdrl

#endif  // AVDRL_COMMON_UTIL_FILES_H_
