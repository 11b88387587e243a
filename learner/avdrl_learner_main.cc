// avdrl-learner: the distributed learner, and `avdrl-learner status` to look at a running one.
#include <csignal>
#include <filesystem>
#include <iostream>

#include "CLI/CLI.hpp"
#include "common/rl/config.h"
#include "common/service/endpoint.h"
#include "learner/learner.h"
#include "learner/presets.h"
#include "learner/status_client.h"
#include "spdlog/sinks/basic_file_sink.h"
#include "spdlog/sinks/stdout_color_sinks.h"
#include "spdlog/spdlog.h"

namespace {

std::atomic<bool> g_stop{false};
std::atomic<bool> g_checkpoint{false};
void OnStop(int) { g_stop = true; }
void OnCheckpoint(int) { g_checkpoint = true; }

int Fail(const std::string& what) {
  std::cerr << "avdrl-learner: error: " << what << "\n";
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "avdrl-learner: the distributed learner. Binds the trajectory (PULL), weights (PUB) and\n"
      "control (ROUTER) sockets, welcomes actors, runs imitation then PPO with the pieces\n"
      "avdrl-train uses, and writes into the run dir: config.pbtxt, checkpoints/ (ckpt-<version>.pb\n"
      "and latest.pb), metrics.csv (a row per update) and learner.log.\n"
      "Ctrl-C / SIGTERM: final checkpoint, then exit. SIGUSR1: checkpoint now and go on.\n"
      "`avdrl-learner status --connect tcp://HOST:PORT` prints a running learner's state."};
  std::string config_path, run_dir, trajectory_bind, weights_bind, control_bind;
  bool resume = false, insecure = false;
  std::string preset;
  int64_t total_env_steps = 0;
  auto* config_opt =
      app.add_option("--config", config_path, "RunConfig in protobuf text format")->check(CLI::ExistingFile);
  app.add_option("--preset", preset,
                 "a built-in RunConfig instead of --config: paper (2-head attention, PPO) or "
                 "paper_baseline (MLP)")
      ->excludes(config_opt);
  app.add_option("--total-env-steps", total_env_steps,
                 "override train.total_env_steps (e.g. for a short run of a preset)")
      ->check(CLI::PositiveNumber);
  app.add_option("--run-dir", run_dir, "the run's folder (created if missing)");
  app.add_flag("--resume", resume, "continue the run in --run-dir from checkpoints/latest.pb");
  app.add_option("--trajectory-bind", trajectory_bind, "override learner.trajectory_bind");
  app.add_option("--weights-bind", weights_bind, "override learner.weights_bind");
  app.add_option("--control-bind", control_bind, "override learner.control_bind");
  app.add_flag("--insecure", insecure,
               "allow binding a non-loopback address without CURVE keys (traffic in the clear)");

  CLI::App* status = app.add_subcommand("status", "print a running learner's live state");
  std::string connect;
  bool json = false;
  double timeout_s = 3;
  status->add_option("--connect", connect, "the learner's control socket, tcp://HOST:PORT")->required();
  status->add_flag("--json", json, "print JSON instead of text");
  status->add_option("--timeout-s", timeout_s, "deadline of the request")
      ->check(CLI::PositiveNumber)->capture_default_str();
  CLI11_PARSE(app, argc, argv);

  if (status->parsed()) {
    zmq::context_t context;
    absl::StatusOr<avdrl::proto::Status> st = avdrl::learner::FetchStatus(
        &context, connect, std::chrono::milliseconds(static_cast<int64_t>(timeout_s * 1000)));
    if (!st.ok()) return Fail(std::string(st.status().message()));
    std::cout << (json ? avdrl::learner::StatusToJson(*st) : avdrl::learner::FormatStatus(*st));
    return 0;
  }
  if ((config_path.empty() && preset.empty()) || run_dir.empty()) {
    return Fail("--run-dir and one of --config / --preset are required (or use the status "
                "subcommand); see --help");
  }
  absl::StatusOr<avdrl::proto::RunConfig> config =
      preset.empty() ? avdrl::rl::LoadRunConfig(config_path) : avdrl::learner::LoadPreset(preset);
  if (!config.ok()) return Fail(std::string(config.status().message()));
  if (total_env_steps > 0) config->mutable_train()->set_total_env_steps(total_env_steps);
  avdrl::proto::LearnerConfig* lc = config->mutable_learner();
  if (!trajectory_bind.empty()) lc->set_trajectory_bind(trajectory_bind);
  if (!weights_bind.empty()) lc->set_weights_bind(weights_bind);
  if (!control_bind.empty()) lc->set_control_bind(control_bind);
  if (absl::Status s = avdrl::learner::ValidateServiceConfig(*config); !s.ok()) {
    return Fail(std::string(s.message()));
  }
  for (const std::string& addr : {lc->trajectory_bind(), lc->weights_bind(), lc->control_bind()}) {
    absl::StatusOr<avdrl::service::Endpoint> ep = avdrl::service::ParseEndpoint(addr, true);
    if (!ep.ok()) return Fail(std::string(ep.status().message()));
    if (!ep->IsLoopback() && !insecure) {
      return Fail("binding " + addr +
                  " exposes the learner beyond this machine without CURVE keys; configure keys "
                  "or pass --insecure");
    }
  }

  std::error_code ec;
  std::filesystem::create_directories(run_dir, ec);
  auto console = std::make_shared<spdlog::sinks::stdout_color_sink_mt>();
  std::shared_ptr<spdlog::sinks::basic_file_sink_mt> file;
  try {
    file = std::make_shared<spdlog::sinks::basic_file_sink_mt>(run_dir + "/learner.log", false);
  } catch (const spdlog::spdlog_ex& e) {
    return Fail(std::string("cannot open the log in '") + run_dir + "': " + e.what());
  }
  auto log = std::make_shared<spdlog::logger>("learner", spdlog::sinks_init_list{console, file});
  log->flush_on(spdlog::level::info);
  spdlog::set_default_logger(log);
  if (insecure) log->warn("--insecure: traffic to and from this learner is not encrypted");

  std::signal(SIGINT, OnStop);
  std::signal(SIGTERM, OnStop);
  std::signal(SIGUSR1, OnCheckpoint);
  avdrl::learner::LearnerOptions options;
  options.run_dir = run_dir;
  options.resume = resume;
  options.stop = &g_stop;
  options.checkpoint_now = &g_checkpoint;
  zmq::context_t context;
  if (absl::Status s = avdrl::learner::RunLearner(*config, options, &context, log); !s.ok()) {
    log->error("{}", s.ToString());
    return 1;
  }
  return 0;
}
