#include "common/util/proto_io.h"

#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/util/files.h"
#include "google/protobuf/io/tokenizer.h"
#include "google/protobuf/text_format.h"

namespace avdrl {
namespace {

// Collects the parser's messages so the Status can carry all of them.
class ErrorCollector : public google::protobuf::io::ErrorCollector {
 public:
  void AddError(int line, google::protobuf::io::ColumnNumber column,
                const std::string& message) override {
    errors_.push_back(absl::StrCat("line ", line + 1, " column ", column + 1, ": ", message));
  }
  void AddWarning(int line, google::protobuf::io::ColumnNumber column,
                  const std::string& message) override {
    AddError(line, column, message);
  }
  std::string Joined() const { return absl::StrJoin(errors_, "; "); }

 private:
  std::vector<std::string> errors_;
};

}  // namespace

absl::Status ParseTextProto(absl::string_view text, const std::string& source_name,
                            google::protobuf::Message* msg) {
  msg->Clear();
  ErrorCollector errors;
  google::protobuf::TextFormat::Parser parser;
  parser.RecordErrorsTo(&errors);
  parser.AllowUnknownField(false);
  parser.AllowUnknownExtension(false);
  if (!parser.ParseFromString(std::string(text), msg)) {
    return absl::InvalidArgumentError(absl::StrCat(source_name, ": not a valid ",
                                                   msg->GetDescriptor()->name(), ": ",
                                                   errors.Joined()));
  }
  return absl::OkStatus();
}

absl::Status ReadTextProtoFile(const std::string& path, google::protobuf::Message* msg) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseTextProto(*text, path, msg);
}

absl::Status WriteTextProtoFile(const std::string& path, const google::protobuf::Message& msg) {
  std::string text;
  if (!google::protobuf::TextFormat::PrintToString(msg, &text)) {
    return absl::InternalError(absl::StrCat("cannot print ", msg.GetDescriptor()->name()));
  }
  return WriteFileAtomic(path, text);
}

absl::Status WriteBinaryProtoFile(const std::string& path, const google::protobuf::Message& msg) {
  std::string bytes;
  if (!msg.SerializeToString(&bytes)) {
    return absl::InternalError(absl::StrCat("cannot serialise ", msg.GetDescriptor()->name()));
  }
  return WriteFileAtomic(path, bytes);
}

absl::Status ReadBinaryProtoFile(const std::string& path, google::protobuf::Message* msg) {
  absl::StatusOr<std::string> bytes = ReadFile(path);
  if (!bytes.ok()) return bytes.status();
  if (!msg->ParseFromString(*bytes)) {
    return absl::DataLossError(absl::StrCat("'", path, "' is not a valid ",
                                            msg->GetDescriptor()->name(),
                                            " (corrupt or truncated file)"));
  }
  return absl::OkStatus();
}

}  // namespace avdrl
