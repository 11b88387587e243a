// Helpers for the deployment tests: temporary folders, commands with deadlines, finding system
// tools, and reaping every process a test started (also those its children left behind).
#ifndef AVDRL_TESTS_DEPLOY_DEPLOY_UTIL_H_
#define AVDRL_TESTS_DEPLOY_DEPLOY_UTIL_H_

#include <dirent.h>
#include <sys/socket.h>
#include <netinet/in.h>
#include <arpa/inet.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "tests/service/process.h"

namespace avdrl::testing {

inline std::string MakeTempDir(const std::string& stem) {
  std::string tmpl = (std::filesystem::temp_directory_path() / (stem + "_XXXXXX")).string();
  return mkdtemp(tmpl.data());
}

inline std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

inline void WriteText(const std::string& path, const std::string& text) { std::ofstream(path) << text; }

// The tool's path in $PATH or the sbin folders (daemons live there and ctest's PATH may lack them).
inline std::optional<std::string> FindTool(const std::string& name) {
  std::vector<std::string> dirs;
  if (const char* path = getenv("PATH")) dirs = absl::StrSplit(path, ':', absl::SkipEmpty());
  for (const char* d : {"/usr/sbin", "/sbin", "/usr/local/sbin", "/usr/bin", "/bin"}) dirs.push_back(d);
  for (const std::string& d : dirs) {
    const std::string p = absl::StrCat(d, "/", name);
    if (access(p.c_str(), X_OK) == 0) return p;
  }
  return std::nullopt;
}

struct CommandResult {
  int code = -1;  // exit code, 128 + signal, or -1 when it ran past the deadline (then killed)
  std::string output;  // stdout and stderr
};

// Runs argv (argv[0] a path) to completion or `timeout`, whichever comes first.
inline CommandResult RunCommand(const std::vector<std::string>& argv, std::chrono::milliseconds timeout,
                                const std::string& log_dir = "/tmp") {
  static int counter = 0;
  const std::string log = absl::StrCat(log_dir, "/cmd-", getpid(), "-", counter++, ".log");
  CommandResult r;
  {
    Process p(argv, log);
    const std::optional<int> code = p.Wait(timeout);
    r.code = code.value_or(-1);
    r.output = p.Log();
  }  // a process still running is killed here
  std::filesystem::remove(log);
  return r;
}

// Makes this process the subreaper of everything it starts, so that grandchildren orphaned by a
// dying daemon come back to it, and KillAll ends them all. Only this process's descendants are
// touched.
class ChildReaper {
 public:
  ChildReaper() { prctl(PR_SET_CHILD_SUBREAPER, 1); }
  ~ChildReaper() {
    KillAll();
    prctl(PR_SET_CHILD_SUBREAPER, 0);
  }

  // Direct children now (orphans of our children are among them).
  static std::vector<pid_t> Children() {
    std::vector<pid_t> out;
    const pid_t self = getpid();
    DIR* d = opendir("/proc");
    if (d == nullptr) return out;
    while (dirent* e = readdir(d)) {
      char* end = nullptr;
      const long pid = strtol(e->d_name, &end, 10);
      if (*end != '\0' || pid <= 0) continue;
      const std::string stat = ReadText(absl::StrCat("/proc/", pid, "/stat"));
      const size_t close = stat.rfind(')');
      if (close == std::string::npos) continue;
      std::istringstream rest(stat.substr(close + 2));
      char state;
      long ppid = 0;
      rest >> state >> ppid;
      if (ppid == self) out.push_back(static_cast<pid_t>(pid));
    }
    closedir(d);
    return out;
  }

  // SIGTERM, a grace period, SIGKILL; repeated while orphans keep arriving (bounded).
  static void KillAll(std::chrono::milliseconds grace = std::chrono::milliseconds(2000)) {
    for (int round = 0; round < 20; ++round) {
      std::vector<pid_t> kids = Children();
      if (kids.empty()) return;
      for (pid_t k : kids) kill(k, SIGTERM);
      const auto deadline = std::chrono::steady_clock::now() + grace;
      while (std::chrono::steady_clock::now() < deadline) {
        while (waitpid(-1, nullptr, WNOHANG) > 0) {
        }
        bool alive = false;
        for (pid_t k : kids) alive |= kill(k, 0) == 0;
        if (!alive) break;
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      for (pid_t k : kids) kill(k, SIGKILL);
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
      while (waitpid(-1, nullptr, WNOHANG) > 0) {
      }
    }
  }
};

// Whether a TCP port can be bound on every address now (as the learner binds 0.0.0.0).
inline bool PortFree(int port) {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) return false;
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_ANY);
  addr.sin_port = htons(static_cast<uint16_t>(port));
  const bool ok = bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)) == 0;
  close(fd);
  return ok;
}

// The first of `n` consecutive free ports, outside the kernel's ephemeral range: srun, slurmstepd
// and every outgoing connection take ports there at any time, so a block found free there (the
// job's four ports, AVDRL_PORT_BASE + 0..3) can be taken before the learner binds it.
inline int FreePortBlock(int n) {
  int lo = 32768, hi = 60999;
  std::ifstream("/proc/sys/net/ipv4/ip_local_port_range") >> lo >> hi;
  int first = 10000, last = lo - n;
  if (last - first < 1000) first = hi + 1, last = 65535 - n;  // an unusual range: above it
  std::mt19937 rng(std::random_device{}());
  std::uniform_int_distribution<int> pick(first, std::max(first, last));
  for (int attempt = 0; attempt < 1000; ++attempt) {
    const int base = pick(rng);
    bool free = true;
    for (int k = 0; k < n && free; ++k) free = PortFree(base + k);
    if (free) return base;
  }
  return FreePort();
}

}  // namespace avdrl::testing

#endif  // AVDRL_TESTS_DEPLOY_DEPLOY_UTIL_H_
