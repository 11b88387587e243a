#include "common/util/proto_io.h"

#include <memory>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/escaping.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/strip.h"
#include "absl/strings/ascii.h"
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

namespace {

std::string FieldNames(const google::protobuf::Descriptor& d) {
  std::vector<std::string> names;
  for (int i = 0; i < d.field_count(); ++i) names.push_back(d.field(i)->name());
  return absl::StrJoin(names, ", ");
}

std::string EnumNames(const google::protobuf::EnumDescriptor& e) {
  std::vector<std::string> names;
  for (int i = 0; i < e.value_count(); ++i) names.push_back(e.value(i)->name());
  return absl::StrJoin(names, ", ");
}

}  // namespace

static absl::Status SetFieldIn(absl::string_view assignment, google::protobuf::Message* msg) {
  const size_t eq = assignment.find('=');
  const std::string where = absl::StrCat("'", assignment, "'");
  if (eq == absl::string_view::npos || eq == 0) {
    return absl::InvalidArgumentError(absl::StrCat(where, ": expected FIELD=VALUE (e.g. ppo.learning_rate=1e-4)"));
  }
  const std::string path(absl::StripAsciiWhitespace(assignment.substr(0, eq)));
  const std::string value(absl::StripAsciiWhitespace(assignment.substr(eq + 1)));
  const std::vector<std::string> parts = absl::StrSplit(path, '.');
  google::protobuf::Message* target = msg;
  std::string prefix;  // the path walked so far, "" at the root
  for (size_t i = 0; i < parts.size(); ++i) {
    const google::protobuf::Descriptor& d = *target->GetDescriptor();
    const google::protobuf::FieldDescriptor* f = d.FindFieldByName(parts[i]);
    const std::string here = prefix.empty() ? d.name() : prefix;
    if (parts[i].empty() || f == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": ", here, " has no field '", parts[i],
                                                     "' (its fields: ", FieldNames(d), ")"));
    }
    const std::string full = prefix.empty() ? f->name() : absl::StrCat(prefix, ".", f->name());
    if (f->is_repeated()) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": ", full, " is a repeated field; set it in the config file"));
    }
    const bool last = i + 1 == parts.size();
    if (f->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_MESSAGE) {
      if (last) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": ", full, " is a section; set one of its fields (",
                                                       FieldNames(*f->message_type()), ")"));
      }
      target = target->GetReflection()->MutableMessage(target, f);
      prefix = full;
      continue;
    }
    if (!last) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": ", full, " is a ", f->type_name(), " field, not a section"));
    }
    if (value.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": no value for ", full));
    }
    std::string text = value;
    if (f->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_STRING &&
        !(value.size() >= 2 && (value.front() == '"' || value.front() == '\'') && value.back() == value.front())) {
      text = absl::StrCat("\"", absl::CEscape(value), "\"");
    }
    ErrorCollector errors;
    google::protobuf::TextFormat::Parser parser;
    parser.RecordErrorsTo(&errors);
    // Parses into the field itself; a value that does not parse leaves it as it was.
    const bool ok = parser.ParseFieldValueFromString(text, f, target);
    if (!ok) {
      std::string expected = f->type_name();
      if (f->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_ENUM) {
        expected = absl::StrCat("one of ", EnumNames(*f->enum_type()));
      } else if (f->cpp_type() == google::protobuf::FieldDescriptor::CPPTYPE_BOOL) {
        expected = "true or false";
      }
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": '", value, "' is not a valid value for ", full, " (expected ", expected, ")"));
    }
    return absl::OkStatus();
  }
  return absl::InvalidArgumentError(absl::StrCat(where, ": expected FIELD=VALUE"));
}

absl::Status SetTextProtoField(absl::string_view assignment, google::protobuf::Message* msg) {
  // On a copy, so that a failed assignment leaves `msg` exactly as it was (walking the path
  // creates the sections it passes through).
  std::unique_ptr<google::protobuf::Message> copy(msg->New());
  copy->CopyFrom(*msg);
  if (absl::Status s = SetFieldIn(assignment, copy.get()); !s.ok()) return s;
  msg->CopyFrom(*copy);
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
