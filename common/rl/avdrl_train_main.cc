// avdrl-train: trains a policy in one process (vectorised highway env + PPO, optionally after an
// imitation stage from an expert checkpoint). The reference the distributed learner must match.
#include <atomic>
#include <filesystem>
#include <csignal>
#include <iostream>
#include <memory>
#include <string>
#include <thread>
#include <algorithm>

#include "CLI/CLI.hpp"
#include "common/rl/config.h"
#include "common/rl/config_flags.h"
#include "common/rl/presets.h"
#include "absl/strings/str_join.h"
#include "common/rl/trainer.h"
#include "spdlog/sinks/basic_file_sink.h"
#include "spdlog/sinks/stdout_color_sinks.h"
#include "spdlog/spdlog.h"

namespace {

std::atomic<bool> g_stop{false};

void OnSignal(int) { g_stop.store(true); }

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "avdrl-train: train a driving policy with PPO in one process.\n"
      "Reads a RunConfig (protobuf text, e.g. deploy/configs/paper.pbtxt, or a built-in --preset),\n"
      "changed by --set FIELD=VALUE and --seed N, steps train.num_envs\n"
      "highway environment copies for train.steps_per_env steps per update, and trains with PPO\n"
      "(after an imitation stage when train.expert_checkpoint is set). Writes into the run dir:\n"
      "  config.pbtxt        the config of the run\n"
      "  metrics.csv         one row per update: losses, approx-KL, clip fraction, explained\n"
      "                      variance, episode returns/lengths/crash rates (last 100 episodes)\n"
      "  train.log           the log printed to the console\n"
      "  checkpoints/        ckpt-<version>.pb (the newest train.keep_checkpoints) and latest.pb\n"
      "Ctrl-C finishes the current update, writes a checkpoint and exits; --resume continues."};
  std::string config_path, run_dir;
  bool resume = false;
  std::string preset;
  auto* config_opt =
      app.add_option("--config", config_path, "RunConfig in protobuf text format")->check(CLI::ExistingFile);
  app.add_option("--preset", preset,
                 "a built-in RunConfig instead of --config: " + absl::StrJoin(avdrl::rl::PresetNames(), ", ") +
                     " (deploy/configs/<name>.pbtxt)")
      ->excludes(config_opt);
  app.add_option("--run-dir", run_dir, "folder for the run's outputs (created if missing)")->required();
  app.add_flag("--resume", resume,
               "continue the run in --run-dir from checkpoints/latest.pb (the config may only "
               "change train.total_env_steps, checkpoint_every_updates, keep_checkpoints)");
  int64_t stop_at_env_steps = 0;
  app.add_option("--stop-at-env-steps", stop_at_env_steps,
                 "stop (with a checkpoint) after this many PPO env steps, leaving the config's "
                 "train.total_env_steps (and so a linear learning-rate schedule) unchanged; "
                 "--resume continues")
      ->check(CLI::NonNegativeNumber);
  int collect_threads = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  app.add_option("--collect-threads", collect_threads,
                 "threads that step the env copies (default: the cores; capped at train.num_envs); "
                 "the run is bit-identical for any value")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  avdrl::rl::ConfigOverrides overrides;
  avdrl::rl::AddConfigOverrideFlags(&app, &overrides);
  CLI11_PARSE(app, argc, argv);

  if (config_path.empty() == preset.empty()) {
    std::cerr << "avdrl-train: error: give one of --config or --preset (see --help)\n";
    return 1;
  }
  absl::StatusOr<avdrl::proto::RunConfig> config = avdrl::rl::LoadConfigOrPreset(config_path, preset, overrides);
  if (!config.ok()) {
    std::cerr << "avdrl-train: error: " << config.status().message() << "\n";
    return 1;
  }
  std::error_code ec;
  std::filesystem::create_directories(run_dir, ec);
  auto console = std::make_shared<spdlog::sinks::stdout_color_sink_mt>();
  std::shared_ptr<spdlog::sinks::basic_file_sink_mt> file;
  try {
    file = std::make_shared<spdlog::sinks::basic_file_sink_mt>(run_dir + "/train.log", /*truncate=*/false);
  } catch (const spdlog::spdlog_ex& e) {
    std::cerr << "avdrl-train: error: cannot open the log in '" << run_dir << "': " << e.what() << "\n";
    return 1;
  }
  auto log = std::make_shared<spdlog::logger>("train", spdlog::sinks_init_list{console, file});
  log->flush_on(spdlog::level::info);
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);

  if (!overrides.empty()) {
    log->info("config {} with {}", preset.empty() ? config_path : "preset " + preset, overrides.ToString());
  }
  avdrl::rl::TrainerOptions options;
  options.run_dir = run_dir;
  options.resume = resume;
  options.stop = &g_stop;
  options.stop_at_env_steps = stop_at_env_steps;
  options.collect_threads = collect_threads;
  if (absl::Status s = avdrl::rl::RunTraining(*config, options, log); !s.ok()) {
    log->error("{}", s.ToString());
    return 1;
  }
  return 0;
}
