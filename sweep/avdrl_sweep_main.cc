// avdrl-sweep: runs a training sweep (proto/sweep.proto, docs/tuning.md) through avdrl-train and
// avdrl-evaluator, resumable, with median-rule pruning; writes a ranked table and an HTML page.
#include <unistd.h>

#include <atomic>
#include <csignal>
#include <filesystem>
#include <iostream>
#include <string>
#include <thread>

#include "CLI/CLI.hpp"
#include "sweep/sweep.h"

namespace {

std::atomic<bool> g_stop{false};
void OnSignal(int) { g_stop.store(true); }

// The folder of this executable (where avdrl-train and avdrl-evaluator are built too).
std::string SelfDir() {
  std::error_code ec;
  const std::filesystem::path p = std::filesystem::read_symlink("/proc/self/exe", ec);
  return ec ? std::string(".") : p.parent_path().string();
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "avdrl-sweep: tune training. Reads a sweep file (protobuf text, proto/sweep.proto): a base\n"
      "RunConfig or preset, fixed --set overrides, the fields to vary (grid of values, or random\n"
      "draws from lists and uniform / log-uniform ranges), the seeds, the step budget, median-rule\n"
      "pruning rungs and the objective (an evaluator metric or a weighted sum, with crash and\n"
      "off-road bounds). Each trial (one configuration, one seed) is an avdrl-train run; finished\n"
      "trials are evaluated by avdrl-evaluator on fixed episodes. Writes into --out:\n"
      "  results.csv   the configurations, ranked (feasible first, by objective)\n"
      "  trials.csv    every trial: status, rungs, metrics\n"
      "  index.html    the table, the objective against every varied field, learning curves\n"
      "  trials/NAME/  each trial's run dir, evaluation, overrides, state and console log\n"
      "Ctrl-C stops the running trials at a checkpoint; the same command resumes the sweep.\n"
      "Example: avdrl-sweep deploy/experiments/sweeps/baseline_ppo.pbtxt --out sweeps/baseline"};
  std::string sweep_path, out, bin;
  int parallel = -1;
  bool plan_only = false, report_only = false;
  app.add_option("sweep", sweep_path, "the sweep file (SweepConfig in protobuf text)")->required()->check(CLI::ExistingFile);
  app.add_option("--out", out, "the sweep's folder (created; an existing one with the same sweep is resumed)")->required();
  app.add_option("--bin", bin, "folder with avdrl-train and avdrl-evaluator (default: this binary's folder)");
  app.add_option("--parallel", parallel, "trials at once (default: the sweep file's parallel; 0 there = the cores divided by a trial's update threads)")
      ->check(CLI::Range(1, 256));
  app.add_flag("--plan", plan_only, "print the trials and their overrides, run nothing");
  app.add_flag("--report", report_only, "only rewrite results.csv, trials.csv and index.html from the trials' states");
  CLI11_PARSE(app, argc, argv);

  absl::StatusOr<avdrl::proto::SweepConfig> sweep = avdrl::sweep::LoadSweepConfig(sweep_path);
  if (!sweep.ok()) {
    std::cerr << "avdrl-sweep: error: " << sweep.status().message() << "\n";
    return 1;
  }
  const std::string file_dir = std::filesystem::path(sweep_path).parent_path().string();
  absl::StatusOr<avdrl::sweep::SweepPlan> plan = avdrl::sweep::PlanSweep(*sweep, file_dir.empty() ? "." : file_dir);
  if (!plan.ok()) {
    std::cerr << "avdrl-sweep: error: " << sweep_path << ": " << plan.status().message() << "\n";
    return 1;
  }
  if (plan_only) {
    for (const avdrl::sweep::Trial& t : plan->trials) {
      std::cout << t.name;
      for (const std::string& s : t.sets) std::cout << " --set " << s;
      std::cout << " --seed " << t.seed << "\n";
    }
    return 0;
  }
  if (report_only) {
    if (absl::Status s = avdrl::sweep::CheckSameSweep(*plan, out); !s.ok()) {
      std::cerr << "avdrl-sweep: error: " << s.message() << "\n";
      return 1;
    }
    const auto states = avdrl::sweep::ReadTrialStates(*plan, out);
    if (!states.ok()) {
      std::cerr << "avdrl-sweep: error: " << states.status().message() << "\n";
      return 1;
    }
    if (absl::Status s = avdrl::sweep::WriteSweepResults(*plan, *states, out); !s.ok()) {
      std::cerr << "avdrl-sweep: error: " << s.message() << "\n";
      return 1;
    }
    std::cout << "avdrl-sweep: report " << out << "/index.html\n";
    return 0;
  }
  avdrl::sweep::RunnerOptions options;
  options.sweep_dir = out;
  options.bin_dir = bin.empty() ? SelfDir() : bin;
  // Default: the cores divided by a trial's update threads (the presets use 2).
  const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
  options.parallel = parallel > 0 ? parallel
                                  : (sweep->parallel() > 0 ? sweep->parallel()
                                                           : std::max(1, cores / plan->update_threads));
  options.stop = &g_stop;
  options.console = &std::cout;
  std::signal(SIGINT, OnSignal);
  std::signal(SIGTERM, OnSignal);
  absl::Status s = avdrl::sweep::RunSweep(*plan, options);
  if (absl::IsCancelled(s)) {
    std::cerr << "avdrl-sweep: " << s.message() << "\n";
    return 130;
  }
  if (!s.ok()) {
    std::cerr << "avdrl-sweep: error: " << s.message() << "\n";
    return 1;
  }
  std::cout << "avdrl-sweep: done; ranked results " << out << "/results.csv, report " << out << "/index.html\n";
  return 0;
}
