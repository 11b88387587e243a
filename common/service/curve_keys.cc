#include "common/service/curve_keys.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <ctime>
#include <filesystem>
#include <optional>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/util/files.h"
#include "spdlog/spdlog.h"

namespace avdrl::service {
namespace {

constexpr size_t kBinaryKeyLength = 32;  // bytes
constexpr size_t kZ85KeyLength = 40;     // characters

// The value of `name = "..."` on a certificate line, or empty.
std::string CertValue(absl::string_view line, absl::string_view name) {
  line = absl::StripAsciiWhitespace(line);
  if (!absl::StartsWith(line, name)) return "";
  line.remove_prefix(name.size());
  line = absl::StripLeadingAsciiWhitespace(line);
  if (!absl::StartsWith(line, "=")) return "";
  line.remove_prefix(1);
  line = absl::StripAsciiWhitespace(line);
  if (line.size() >= 2 && line.front() == '"' && line.back() == '"') {
    line = line.substr(1, line.size() - 2);
  }
  return std::string(line);
}

// The current UTC time, ISO 8601 (the key files' "created" line).
std::string Now() {
  const std::time_t t = std::time(nullptr);
  char buf[64];
  std::tm tm{};
  gmtime_r(&t, &tm);
  std::strftime(buf, sizeof(buf), "%Y-%m-%dT%H:%M:%SZ", &tm);
  return buf;
}

}  // namespace

absl::StatusOr<std::string> DecodeZ85(const std::string& z85, const std::string& what) {
  if (absl::Status s = ValidateZ85Key(z85, what); !s.ok()) return s;
  std::string out(kBinaryKeyLength, '\0');
  zmq_z85_decode(reinterpret_cast<uint8_t*>(out.data()), z85.c_str());
  return out;
}

std::string EncodeZ85(const void* data, size_t size) {
  std::string out(size * 5 / 4 + 1, '\0');
  zmq_z85_encode(out.data(), static_cast<const uint8_t*>(data), size);
  out.resize(size * 5 / 4);
  return out;
}


bool CurveAvailable() { return zmq_has("curve") == 1; }

absl::StatusOr<CurveKeyPair> GenerateCurveKeyPair() {
  if (!CurveAvailable()) {
    return absl::UnimplementedError("this libzmq was built without CURVE support (libsodium)");
  }
  char pub[kZ85KeyLength + 1] = {0}, sec[kZ85KeyLength + 1] = {0};
  if (zmq_curve_keypair(pub, sec) != 0) {
    return absl::InternalError(absl::StrCat("zmq_curve_keypair failed: ", zmq_strerror(zmq_errno())));
  }
  return CurveKeyPair{pub, sec};
}

absl::Status ValidateZ85Key(const std::string& z85, const std::string& what) {
  static constexpr absl::string_view kAlphabet =
      "0123456789abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ.-:+=^!/*?&<>()[]{}@%$#";
  if (z85.size() != kZ85KeyLength) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": a CURVE key is ", kZ85KeyLength,
                                                   " Z85 characters, got ", z85.size()));
  }
  for (char c : z85) {
    if (kAlphabet.find(c) == absl::string_view::npos) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, ": '", std::string(1, c), "' is not a Z85 character"));
    }
  }
  uint8_t out[kBinaryKeyLength];
  if (zmq_z85_decode(out, z85.c_str()) == nullptr) {
    return absl::InvalidArgumentError(absl::StrCat(what, ": not a valid Z85 key"));
  }
  return absl::OkStatus();
}

absl::Status ValidateKeyPrefix(const std::string& prefix) {
  const std::string name = std::filesystem::path(prefix).filename().string();
  if (name.empty() || name == "." || name == "..") {
    return absl::InvalidArgumentError(absl::StrCat(
        "key prefix '", prefix, "' names no file: give a path without extension, e.g. keys/learner"));
  }
  return absl::OkStatus();
}

absl::Status WriteKeyFiles(const CurveKeyPair& keys, const std::string& prefix, bool overwrite) {
  if (absl::Status s = ValidateKeyPrefix(prefix); !s.ok()) return s;
  if (absl::Status s = ValidateZ85Key(keys.public_key, "public key"); !s.ok()) return s;
  if (absl::Status s = ValidateZ85Key(keys.secret_key, "secret key"); !s.ok()) return s;
  const std::string key_path = prefix + ".key", pub_path = prefix + ".pub";
  for (const std::string& p : {key_path, pub_path}) {
    if (!overwrite && std::filesystem::exists(p)) {
      return absl::AlreadyExistsError(absl::StrCat("'", p, "' exists; remove it or pass --force"));
    }
  }
  const std::string header = absl::StrCat("#   ****  Generated on ", Now(), " by avdrl-keygen  ****\n");
  const std::string secret = absl::StrCat(
      header,
      "#   ZeroMQ CURVE **Secret** Certificate\n"
      "#   DO NOT PROVIDE THIS FILE TO OTHER USERS nor change its permissions.\n\n"
      "metadata\ncurve\n    public-key = \"", keys.public_key, "\"\n    secret-key = \"",
      keys.secret_key, "\"\n");
  const std::string pub = absl::StrCat(header,
                                       "#   ZeroMQ CURVE Public Certificate\n"
                                       "#   Exchange securely, or use a secure mechanism to verify the contents\n"
                                       "#   of this file after exchange. Store public certificates in your home\n"
                                       "#   directory, in the .curve subdirectory.\n\n"
                                       "metadata\ncurve\n    public-key = \"",
                                       keys.public_key, "\"\n");
  if (absl::Status s = WriteFileAtomic(key_path, secret, 0600); !s.ok()) return s;
  return WriteFileAtomic(pub_path, pub, 0644);
}

absl::StatusOr<CurveKeyPair> ReadKeyPairFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  CurveKeyPair keys;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    if (std::string v = CertValue(line, "public-key"); !v.empty()) keys.public_key = v;
    if (std::string v = CertValue(line, "secret-key"); !v.empty()) keys.secret_key = v;
  }
  if (keys.secret_key.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "'", path, "' holds no secret-key line: pass the NAME.key file avdrl-keygen wrote, not NAME.pub"));
  }
  if (absl::Status s = ValidateZ85Key(keys.secret_key, absl::StrCat(path, ": secret-key")); !s.ok()) {
    return s;
  }
  // The public key follows from the secret one; derive it rather than trust the file.
  char pub[kZ85KeyLength + 1] = {0};
  if (zmq_curve_public(pub, keys.secret_key.c_str()) != 0) {
    return absl::InvalidArgumentError(absl::StrCat("'", path, "': cannot derive the public key: ",
                                                   zmq_strerror(zmq_errno())));
  }
  if (!keys.public_key.empty() && keys.public_key != pub) {
    return absl::InvalidArgumentError(
        absl::StrCat("'", path, "': its public-key does not belong to its secret-key"));
  }
  keys.public_key = pub;
  // As ssh does with private keys: a secret key others can read or anyone else can write is
  // refused. Group read is allowed only on a file this process does not own: a secret mounted by
  // the platform (Kubernetes mounts Secrets root-owned, readable through the pod's fsGroup).
  struct stat st{};
  if (stat(path.c_str(), &st) != 0) {
    return absl::NotFoundError(absl::StrCat("cannot stat '", path, "': ", std::strerror(errno)));
  }
  const unsigned mode = st.st_mode & 0777;
  const bool others = (mode & 0007) != 0, writable = (mode & 0022) != 0;
  const bool group_read = (mode & 0040) != 0 && st.st_uid == geteuid();
  if (others || writable || group_read) {
    return absl::PermissionDeniedError(absl::StrFormat(
        "the secret key file '%s' has mode %04o: %s can %s it; chmod 600 it", path, mode,
        others ? "other users" : "its group", writable ? "write" : "read"));
  }
  return keys;
}

absl::StatusOr<std::string> ReadPublicKeyFile(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  std::string key;
  for (absl::string_view line : absl::StrSplit(*text, '\n')) {
    if (std::string v = CertValue(line, "public-key"); !v.empty()) key = v;
  }
  if (key.empty()) key = std::string(absl::StripAsciiWhitespace(*text));  // a bare Z85 key
  if (absl::Status s = ValidateZ85Key(key, absl::StrCat(path, ": public key")); !s.ok()) return s;
  return key;
}

absl::StatusOr<std::set<std::string>> ReadAllowList(const std::string& path) {
  std::set<std::string> keys;
  std::error_code ec;
  if (std::filesystem::is_directory(path, ec)) {
    std::vector<std::string> files;
    for (const auto& entry : std::filesystem::directory_iterator(path, ec)) {
      const std::string name = entry.path().filename().string();
      if (absl::StartsWith(name, ".") || !absl::EndsWith(name, ".pub")) continue;
      files.push_back(entry.path().string());
    }
    if (ec) return absl::InternalError(absl::StrCat("cannot list '", path, "': ", ec.message()));
    std::sort(files.begin(), files.end());
    for (const std::string& f : files) {
      absl::StatusOr<std::string> k = ReadPublicKeyFile(f);
      if (!k.ok()) return k.status();
      keys.insert(*k);
    }
  } else {
    absl::StatusOr<std::string> text = ReadFile(path);
    if (!text.ok()) return text.status();
    int line_no = 0;
    for (absl::string_view line : absl::StrSplit(*text, '\n')) {
      ++line_no;
      line = absl::StripAsciiWhitespace(line);
      if (line.empty() || absl::StartsWith(line, "#") || line == "metadata" || line == "curve") continue;
      std::string key = CertValue(line, "public-key");
      if (key.empty()) key = std::string(line);
      if (absl::Status s = ValidateZ85Key(key, absl::StrCat(path, ":", line_no)); !s.ok()) return s;
      keys.insert(key);
    }
  }
  if (keys.empty()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the allow-list '", path, "' holds no public key (a folder needs NAME.pub files)"));
  }
  return keys;
}

SocketSetup CurveClientSetup(const CurveKeyPair& client, const std::string& server_public_key) {
  return [client, server_public_key](zmq::socket_t& socket) {
    socket.set(zmq::sockopt::curve_serverkey, server_public_key);
    socket.set(zmq::sockopt::curve_publickey, client.public_key);
    socket.set(zmq::sockopt::curve_secretkey, client.secret_key);
  };
}

}  // namespace avdrl::service
