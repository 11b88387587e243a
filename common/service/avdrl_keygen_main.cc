// avdrl-keygen: writes a CURVE key pair for the service's encrypted sockets.
#include <filesystem>
#include <iostream>
#include <system_error>

#include "CLI/CLI.hpp"
#include "common/service/curve_keys.h"

int main(int argc, char** argv) {
  CLI::App app{
      "avdrl-keygen: writes a CURVE key pair: NAME.key (public and secret key, mode 0600; keep it on\n"
      "the machine that uses it) and NAME.pub (the public key, to hand out). The learner needs\n"
      "learner.key and the clients' .pub files (--curve-allow); each actor, avdrl-evaluator run or\n"
      "avdrl-learner status needs a listed .key and learner.pub (--curve-server-key). Files use czmq's\n"
      "certificate layout."};
  std::string prefix;
  bool force = false, print = false;
  app.add_option("prefix", prefix, "path without extension, e.g. keys/learner (writes keys/learner.key and .pub; creates keys/)")
      ->required();
  app.add_flag("--force", force, "overwrite existing files");
  app.add_flag("--print-public", print, "also print the public key (Z85) on stdout");
  CLI11_PARSE(app, argc, argv);
  if (absl::Status s = avdrl::service::ValidateKeyPrefix(prefix); !s.ok()) {
    std::cerr << "avdrl-keygen: error: " << s.message() << "\n";
    return 2;
  }

  absl::StatusOr<avdrl::service::CurveKeyPair> keys = avdrl::service::GenerateCurveKeyPair();
  if (!keys.ok()) {
    std::cerr << "avdrl-keygen: error: " << keys.status().message() << "\n";
    return 1;
  }
  // The folder of `prefix` is created (0777 & ~umask), as `mkdir -p` would.
  const std::filesystem::path folder = std::filesystem::path(prefix).parent_path();
  if (!folder.empty()) {
    std::error_code ec;
    std::filesystem::create_directories(folder, ec);
    if (ec) {
      std::cerr << "avdrl-keygen: error: cannot create folder '" << folder.string()
                << "': " << ec.message() << "\n";
      return 1;
    }
  }
  if (absl::Status s = avdrl::service::WriteKeyFiles(*keys, prefix, force); !s.ok()) {
    std::cerr << "avdrl-keygen: error: " << s.message() << "\n";
    return 1;
  }
  if (print) std::cout << keys->public_key << "\n";
  std::cerr << "avdrl-keygen: wrote " << prefix << ".key and " << prefix << ".pub\n";
  return 0;
}
