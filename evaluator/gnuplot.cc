#include "evaluator/gnuplot.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <cstdlib>
#include <cstring>
#include <filesystem>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/util/files.h"

extern char** environ;

namespace avdrl::evaluator {
namespace {

// How long the availability probe may take.
constexpr std::chrono::milliseconds kProbeTimeout{10000};
// Fonts: DejaVu Sans is what Debian's gnuplot falls back to anyway; naming it keeps sizes stable.
constexpr char kSvgTerminal[] = "set terminal svg size %d,%d fixed noenhanced font 'DejaVu Sans,13' background rgb 'white'";
constexpr char kPngTerminal[] = "set terminal pngcairo size %d,%d noenhanced font 'DejaVu Sans,10' background rgb 'white'";

}  // namespace

std::string GnuplotQuote(absl::string_view s) {
  std::string out = "'";
  for (char c : s) {
    if (c == '\'') out += "''";
    else out.push_back(c);
  }
  return out + "'";
}

absl::Status RunProcess(const std::vector<std::string>& argv, const std::string& cwd,
                        std::chrono::milliseconds timeout, std::string* output) {
  output->clear();
  int fds[2];
  if (::pipe2(fds, O_CLOEXEC) != 0) {
    return absl::InternalError(absl::StrCat("pipe: ", std::strerror(errno)));
  }
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_adddup2(&actions, fds[1], 1);
  posix_spawn_file_actions_adddup2(&actions, fds[1], 2);
  if (!cwd.empty()) posix_spawn_file_actions_addchdir_np(&actions, cwd.c_str());
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  ::close(fds[1]);
  if (rc != 0) {
    ::close(fds[0]);
    return absl::InternalError(absl::StrCat("cannot run '", argv[0], "': ", std::strerror(rc)));
  }
  const auto deadline = std::chrono::steady_clock::now() + timeout;
  bool timed_out = false;
  char buf[4096];
  while (true) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) {
      timed_out = true;
      break;
    }
    pollfd p{fds[0], POLLIN, 0};
    const int n = ::poll(&p, 1, static_cast<int>(left.count()));
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) continue;
    const ssize_t r = ::read(fds[0], buf, sizeof buf);
    if (r < 0 && errno == EINTR) continue;
    if (r <= 0) break;  // EOF: the child closed its output
    output->append(buf, static_cast<size_t>(r));
  }
  ::close(fds[0]);
  if (timed_out) ::kill(pid, SIGKILL);
  int wstatus = 0;
  while (::waitpid(pid, &wstatus, 0) < 0 && errno == EINTR) {
  }
  if (timed_out) {
    return absl::DeadlineExceededError(
        absl::StrCat("'", argv[0], "' did not finish within ", timeout.count(), " ms"));
  }
  if (WIFEXITED(wstatus) && WEXITSTATUS(wstatus) == 0) return absl::OkStatus();
  return absl::InternalError(absl::StrCat(
      "'", argv[0], "' failed (",
      WIFEXITED(wstatus) ? absl::StrCat("exit ", WEXITSTATUS(wstatus))
                         : absl::StrCat("signal ", WTERMSIG(wstatus)),
      "): ", output->substr(0, 2000)));
}

FigureRenderer::FigureRenderer(std::string binary, std::chrono::seconds timeout)
    : binary_(std::move(binary)), timeout_(timeout) {
  if (binary_.empty()) {
    const char* env = std::getenv("AVDRL_GNUPLOT");
    binary_ = env != nullptr && *env != '\0' ? env : "gnuplot";
  }
  std::string out;
  available_ = RunProcess({binary_, "-e", "print 1"}, "", kProbeTimeout, &out).ok();
}

absl::Status FigureRenderer::Render(const std::string& dir, const std::string& commands,
                                    FigureSize size, Figure* figure) {
  const std::string script = absl::StrCat(figure->name, ".gp");
  const std::string script_path = (std::filesystem::path(dir) / script).string();
  if (absl::Status st = WriteFileAtomic(script_path, commands); !st.ok()) {
    figure->error = std::string(st.message());
    return st;
  }
  figure->rendered = false;
  if (!available_) {
    figure->error = absl::StrCat("gnuplot ('", binary_, "') is not available; run gnuplot on ",
                                 script, " to draw it");
    return absl::FailedPreconditionError(figure->error);
  }
  const std::vector<std::string> argv = {
      binary_,
      "-e", absl::StrCat(absl::StrFormat(kSvgTerminal, size.width_px, size.height_px),
                         "; set output ", GnuplotQuote(figure->name + ".svg")),
      script,
      "-e", absl::StrCat("set output; ",
                         absl::StrFormat(kPngTerminal, size.width_px, size.height_px),
                         "; set output ", GnuplotQuote(figure->name + ".png")),
      script,
      "-e", "set output"};
  std::string output;
  absl::Status st = RunProcess(argv, dir, timeout_, &output);
  if (!st.ok()) {
    figure->error = absl::StrCat("gnuplot failed on ", script, ": ", st.message());
    return absl::InternalError(figure->error);
  }
  figure->rendered = true;
  figure->error.clear();
  return absl::OkStatus();
}

}  // namespace avdrl::evaluator
