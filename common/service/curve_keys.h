// CURVE keys for the service's sockets (ZeroMQ RFC 26 CurveZMQ): key pairs, their files, the
// learner's allow-list of client keys, and the client side's socket options. The server side (the
// ZAP handler enforcing the allow-list) is common/service/curve_server.h.
//
// The learner is the CURVE server on all three of its sockets; actors, the evaluator and the status
// command are clients. A client needs its own key pair and the learner's public key; the learner
// needs its key pair and an allow-list of client public keys.
//
// Key files (written by avdrl-keygen) use czmq's certificate layout, so czmq tools read them too:
//   NAME.key  (mode 0600)  public-key = "<Z85>" and secret-key = "<Z85>"
//   NAME.pub               public-key = "<Z85>"
// Z85 keys are 40 characters (32 bytes).
#ifndef AVDRL_COMMON_SERVICE_CURVE_KEYS_H_
#define AVDRL_COMMON_SERVICE_CURVE_KEYS_H_

#include <cstddef>
#include <set>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/service/endpoint.h"

namespace avdrl::service {

// The ZAP domain the learner's CURVE sockets use.
inline constexpr char kZapDomain[] = "avdrl";

struct CurveKeyPair {
  std::string public_key;  // Z85, 40 characters
  std::string secret_key;  // Z85, 40 characters (empty when only the public key is known)
};

// True when the linked libzmq supports CURVE (built with libsodium; Debian's is).
bool CurveAvailable();

// A fresh key pair from libzmq (zmq_curve_keypair). Unimplemented when CURVE is unavailable.
absl::StatusOr<CurveKeyPair> GenerateCurveKeyPair();

// InvalidArgument unless `z85` is a 40-character Z85 string that decodes to 32 bytes; `what` names
// the key in the message.
absl::Status ValidateZ85Key(const std::string& z85, const std::string& what);

// InvalidArgument unless `prefix` names a file (not "", not a folder such as "keys/" or ".."):
// avdrl-keygen "" once wrote ".key" and ".pub".
absl::Status ValidateKeyPrefix(const std::string& prefix);

// Writes `<prefix>.key` (both keys, mode 0600) and `<prefix>.pub` (the public key), each atomically.
// Fails (AlreadyExists) rather than overwrite an existing key unless `overwrite`;
// ValidateKeyPrefix's error for a bad prefix.
absl::Status WriteKeyFiles(const CurveKeyPair& keys, const std::string& prefix, bool overwrite = false);

// Reads a key pair file (`NAME.key`). NotFound / InvalidArgument naming the file and what is wrong
// (no secret-key line, a malformed key).
absl::StatusOr<CurveKeyPair> ReadKeyPairFile(const std::string& path);

// Reads the public key of a `NAME.pub` or `NAME.key` file, or of a file holding just the Z85 key.
absl::StatusOr<std::string> ReadPublicKeyFile(const std::string& path);

// The allow-list of client keys: a folder (every `*.pub` file in it; names starting with '.' are
// skipped, as Kubernetes' secret volumes keep their bookkeeping there) or one file with one key per
// line (bare Z85 or `public-key = "..."`, '#' comments). InvalidArgument when it holds no key.
absl::StatusOr<std::set<std::string>> ReadAllowList(const std::string& path);

// The client side: sets ZMQ_CURVE_SERVERKEY, _PUBLICKEY and _SECRETKEY. REQUIRES: valid keys.
SocketSetup CurveClientSetup(const CurveKeyPair& client, const std::string& server_public_key);

// A Z85 key's 32 bytes (ValidateZ85Key's error otherwise), and bytes as Z85.
absl::StatusOr<std::string> DecodeZ85(const std::string& z85, const std::string& what);
std::string EncodeZ85(const void* data, size_t size);

}  // namespace avdrl::service

#endif  // AVDRL_COMMON_SERVICE_CURVE_KEYS_H_
