// Reading and writing protobuf messages in text format, with errors that name the file, line and field.
#ifndef AVDRL_COMMON_UTIL_PROTO_IO_H_
#define AVDRL_COMMON_UTIL_PROTO_IO_H_

#include <string>
#include "absl/strings/string_view.h"

#include "absl/status/status.h"
#include "google/protobuf/message.h"

namespace avdrl {

// Parses protobuf text format into `msg` (cleared first). Unknown fields are errors. `source_name`
// (a file name, or "<string>") prefixes the error message, with the line and column of the problem.
absl::Status ParseTextProto(absl::string_view text, const std::string& source_name,
                            google::protobuf::Message* msg);

// Sets one singular scalar field of `msg` from an assignment "PATH=VALUE", PATH being field names
// joined by '.' from `msg` down (e.g. "ppo.learning_rate=1e-4", "model.architecture=ARCH_MLP").
// VALUE is read as protobuf text reads it: numbers (inf and nan included; the caller validates
// ranges), enum names or numbers, true/false, and strings with or without quotes. Errors
// (InvalidArgument) name the assignment and what is wrong: no '=', an unknown field (listing the
// fields that exist there), a section or repeated field, a value of the wrong type.
absl::Status SetTextProtoField(absl::string_view assignment, google::protobuf::Message* msg);

// Reads `path` and parses it as above.
absl::Status ReadTextProtoFile(const std::string& path, google::protobuf::Message* msg);

// Serialises `msg` in text format and writes it atomically.
absl::Status WriteTextProtoFile(const std::string& path, const google::protobuf::Message& msg);

// Binary wire format, written atomically / read with a clear error on a corrupt file.
absl::Status WriteBinaryProtoFile(const std::string& path, const google::protobuf::Message& msg);
absl::Status ReadBinaryProtoFile(const std::string& path, google::protobuf::Message* msg);

}  // namespace avdrl

#endif  // AVDRL_COMMON_UTIL_PROTO_IO_H_
