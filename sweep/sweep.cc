#include "sweep/sweep.h"

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <limits>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/strip.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_replace.h"
#include "common/rl/checkpoint.h"
#include "common/rl/config.h"
#include "common/rl/presets.h"
#include "common/util/rng.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "evaluator/gnuplot.h"
#include "evaluator/html_report.h"
#include "evaluator/metrics.h"
#include "google/protobuf/util/message_differencer.h"

extern char** environ;

namespace avdrl::sweep {
namespace {

namespace fs = std::filesystem;
using proto::SweepTrialState;

constexpr int kMaxTrials = 10000;
constexpr int kMaxParallel = 256;
constexpr int kTopCurves = 5;  // configurations whose learning curves the report draws
constexpr double kNan = std::numeric_limits<double>::quiet_NaN();

std::string Join(const std::string& dir, const std::string& name) { return (fs::path(dir) / name).string(); }

bool KnownMetric(const std::string& name) {
  for (int k = 0; k < evaluator::kNumMetrics; ++k) {
    if (name == evaluator::MetricName(static_cast<evaluator::Metric>(k))) return true;
  }
  return false;
}

std::string KnownMetrics() {
  std::vector<std::string> names;
  for (int k = 0; k < evaluator::kNumMetrics; ++k) {
    names.push_back(evaluator::MetricName(static_cast<evaluator::Metric>(k)));
  }
  return absl::StrJoin(names, ", ");
}

// A drawn number as --set reads it: 17 significant digits, or an integer.
std::string NumberText(double v, bool integer) {
  if (integer) return absl::StrCat(static_cast<int64_t>(std::llround(v)));
  return absl::StrFormat("%.17g", v);
}

double OrMinusInf(double v) { return std::isnan(v) ? -std::numeric_limits<double>::infinity() : v; }

}  // namespace

absl::Status ValidateSweepConfig(const proto::SweepConfig& s) {
  auto bad = [](const std::string& m) { return absl::InvalidArgumentError(m); };
  if (s.has_base_config() == s.has_base_preset() || (s.base_config().empty() && s.base_preset().empty())) {
    return bad("give exactly one of base_config (a RunConfig file) or base_preset");
  }
  // The sweep's own fields set these; an override of them would be silently replaced.
  auto reserved = [](absl::string_view field) {
    return field == "train.seed" || field == "train.total_env_steps";
  };
  for (const std::string& a : s.set()) {
    const std::string field(absl::StripAsciiWhitespace(a.substr(0, a.find('='))));
    if (reserved(field)) {
      return bad(absl::StrCat("set '", a, "': use the sweep's ", field == "train.seed" ? "seeds" : "total_env_steps",
                              " field instead"));
    }
  }
  if (s.search() == proto::SEARCH_RANDOM && s.parameter_size() == 0) {
    return bad("random search without parameters would train the same configuration `trials` times");
  }
  std::set<std::string> fields;
  for (int i = 0; i < s.parameter_size(); ++i) {
    const proto::SweepParameter& p = s.parameter(i);
    const std::string where = absl::StrCat("parameter ", i + 1, " (", p.field(), ")");
    if (p.field().empty()) return bad(absl::StrCat("parameter ", i + 1, " has no field"));
    if (reserved(p.field())) {
      return bad(absl::StrCat(where, ": use the sweep's ", p.field() == "train.seed" ? "seeds" : "total_env_steps",
                              " field instead"));
    }
    std::set<std::string> texts;
    std::set<double> numbers;
    for (const std::string& v : p.values()) {
      double x;
      const bool numeric = absl::SimpleAtod(v, &x);
      if (!texts.insert(std::string(absl::StripAsciiWhitespace(v))).second || (numeric && !numbers.insert(x).second)) {
        return bad(absl::StrCat(where, ": value '", v, "' is listed twice"));
      }
    }
    if (p.integer() && p.has_min() && p.has_max() && std::ceil(p.min()) > std::floor(p.max())) {
      return bad(absl::StrCat(where, ": the integer range [", p.min(), ", ", p.max(), "] holds no integer"));
    }
    if (!fields.insert(p.field()).second) return bad(absl::StrCat(where, ": the field is varied twice"));
    const bool range = p.has_min() || p.has_max();
    if (p.values_size() > 0 && range) return bad(absl::StrCat(where, ": give values or min/max, not both"));
    if (p.values_size() == 0 && !range) return bad(absl::StrCat(where, ": give values or min and max"));
    if (range) {
      if (s.search() == proto::SEARCH_GRID) {
        return bad(absl::StrCat(where, ": a min/max range needs search: SEARCH_RANDOM (grid search takes values)"));
      }
      if (!p.has_min() || !p.has_max() || !std::isfinite(p.min()) || !std::isfinite(p.max()) ||
          !(p.min() < p.max())) {
        return bad(absl::StrCat(where, ": min and max must be finite with min < max, got [", p.min(), ", ",
                                p.max(), "]"));
      }
      if (p.log() && !(p.min() > 0)) return bad(absl::StrCat(where, ": a log range needs min > 0"));
    }
  }
  if (s.trials() < 1 || s.trials() > kMaxTrials) {
    return bad(absl::StrCat("trials must be in [1, ", kMaxTrials, "], got ", s.trials()));
  }
  if (s.parallel() < 0 || s.parallel() > kMaxParallel) {
    return bad(absl::StrCat("parallel must be in [0, ", kMaxParallel, "], got ", s.parallel()));
  }
  if (s.total_env_steps() < 0) return bad(absl::StrCat("total_env_steps must be >= 0, got ", s.total_env_steps()));
  std::set<uint64_t> seeds(s.seeds().begin(), s.seeds().end());
  if (static_cast<int>(seeds.size()) != s.seeds_size()) return bad("seeds lists a seed twice");
  double last = 0;
  for (double f : s.pruning().rung_fraction()) {
    if (!(f > last && f < 1)) {
      return bad(absl::StrCat("pruning.rung_fraction must increase within (0, 1), got ", f));
    }
    last = f;
  }
  if (s.pruning().min_trials() < 1) {
    return bad(absl::StrCat("pruning.min_trials must be >= 1, got ", s.pruning().min_trials()));
  }
  const proto::SweepObjective& o = s.objective();
  for (const proto::SweepTerm& t : o.term()) {
    if (!KnownMetric(t.metric())) {
      return bad(absl::StrCat("objective.term metric '", t.metric(), "' is not an evaluator metric (", KnownMetrics(), ")"));
    }
    if (!std::isfinite(t.weight())) return bad(absl::StrCat("objective.term ", t.metric(), ": weight must be finite"));
  }
  for (auto [name, v] : {std::pair<const char*, double>{"objective.max_crash_rate", o.max_crash_rate()},
                         {"objective.max_offroad_rate", o.max_offroad_rate()}}) {
    if (!(v >= 0 && v <= 1)) return bad(absl::StrCat(name, " must be in [0, 1], got ", v));
  }
  if (o.episodes() < 1 || o.episodes() > 1000000) {
    return bad(absl::StrCat("objective.episodes must be in [1, 1000000], got ", o.episodes()));
  }
  return absl::OkStatus();
}

absl::StatusOr<proto::SweepConfig> LoadSweepConfig(const std::string& path) {
  proto::SweepConfig s;
  if (absl::Status st = ReadTextProtoFile(path, &s); !st.ok()) return st;
  if (absl::Status st = ValidateSweepConfig(s); !st.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(path, ": ", st.message()));
  }
  return s;
}

absl::StatusOr<proto::RunConfig> TrialRunConfig(const SweepPlan& plan, const Trial& trial) {
  rl::ConfigOverrides o;
  o.sets = trial.sets;
  o.seed = trial.seed;
  absl::StatusOr<proto::RunConfig> config = rl::LoadConfigOrPreset(plan.base_config_path, plan.base_preset, o);
  if (!config.ok()) {
    return absl::Status(config.status().code(), absl::StrCat("trial ", trial.name, ": ", config.status().message()));
  }
  return config;
}

absl::StatusOr<SweepPlan> PlanSweep(const proto::SweepConfig& sweep, const std::string& sweep_file_dir) {
  if (absl::Status s = ValidateSweepConfig(sweep); !s.ok()) return s;
  SweepPlan plan;
  plan.sweep = sweep;
  if (!sweep.base_config().empty()) {
    const fs::path p(sweep.base_config());
    plan.base_config_path = p.is_absolute() ? p.string() : (fs::path(sweep_file_dir) / p).lexically_normal().string();
  } else {
    plan.base_preset = sweep.base_preset();
  }
  absl::StatusOr<proto::RunConfig> base = rl::LoadConfigOrPreset(plan.base_config_path, plan.base_preset);
  if (!base.ok()) return absl::InvalidArgumentError(absl::StrCat("base: ", base.status().message()));
  plan.total_env_steps = sweep.total_env_steps() > 0 ? sweep.total_env_steps() : base->train().total_env_steps();
  if (plan.total_env_steps <= 0) return absl::InvalidArgumentError("the trials' total_env_steps is 0");
  for (double f : sweep.pruning().rung_fraction()) {
    const int64_t steps = static_cast<int64_t>(std::llround(f * static_cast<double>(plan.total_env_steps)));
    if (steps <= 0 || (!plan.rung_steps.empty() && steps <= plan.rung_steps.back()) || steps >= plan.total_env_steps) {
      return absl::InvalidArgumentError(absl::StrCat("pruning.rung_fraction ", f, " is ", steps, " of ",
                                                     plan.total_env_steps,
                                                     " env steps: not a distinct rung between 0 and the end"));
    }
    plan.rung_steps.push_back(steps);
  }

  // The configurations: field -> value lists.
  std::vector<std::vector<std::pair<std::string, std::string>>> configs;
  const int np = sweep.parameter_size();
  if (sweep.search() == proto::SEARCH_GRID) {
    int64_t count = 1;
    for (const proto::SweepParameter& p : sweep.parameter()) {
      count *= p.values_size();
      if (count > kMaxTrials) {
        return absl::InvalidArgumentError(absl::StrCat("the grid has more than ", kMaxTrials, " configurations"));
      }
    }
    for (int64_t c = 0; c < count; ++c) {
      std::vector<std::pair<std::string, std::string>> v(np);
      int64_t rest = c;
      for (int i = np - 1; i >= 0; --i) {  // the last parameter varies fastest
        const proto::SweepParameter& p = sweep.parameter(i);
        v[i] = {p.field(), p.values(static_cast<int>(rest % p.values_size()))};
        rest /= p.values_size();
      }
      configs.push_back(std::move(v));
    }
  } else {
    Rng rng(sweep.sweep_seed());
    for (int c = 0; c < sweep.trials(); ++c) {
      std::vector<std::pair<std::string, std::string>> v;
      for (const proto::SweepParameter& p : sweep.parameter()) {
        if (p.values_size() > 0) {
          v.push_back({p.field(), p.values(static_cast<int>(rng.Integer(p.values_size())))});
        } else if (p.log()) {
          v.push_back({p.field(), NumberText(std::exp(rng.Uniform(std::log(p.min()), std::log(p.max()))), p.integer())});
        } else if (p.integer()) {
          const int64_t lo = static_cast<int64_t>(std::ceil(p.min())), hi = static_cast<int64_t>(std::floor(p.max()));
          v.push_back({p.field(), absl::StrCat(lo + rng.Integer(hi - lo + 1))});
        } else {
          v.push_back({p.field(), NumberText(rng.Uniform(p.min(), p.max()), false)});
        }
      }
      configs.push_back(std::move(v));
    }
  }
  std::vector<uint64_t> seeds(sweep.seeds().begin(), sweep.seeds().end());
  if (seeds.empty()) seeds.push_back(0);
  plan.configs = static_cast<int>(configs.size());
  if (static_cast<int64_t>(configs.size()) * static_cast<int64_t>(seeds.size()) > kMaxTrials) {
    return absl::InvalidArgumentError(absl::StrCat("more than ", kMaxTrials, " trials"));
  }
  for (int c = 0; c < plan.configs; ++c) {
    for (uint64_t seed : seeds) {
      Trial t;
      t.config = c;
      t.seed = seed;
      t.name = absl::StrFormat("c%03d-s%d", c, seed);
      t.varied = configs[c];
      for (const std::string& fixed : sweep.set()) {
        t.sets.push_back(absl::StrReplaceAll(fixed, {{"{seed}", absl::StrCat(seed)}}));
      }
      for (const auto& [field, value] : t.varied) t.sets.push_back(absl::StrCat(field, "=", value));
      t.sets.push_back(absl::StrCat("train.total_env_steps=", plan.total_env_steps));
      absl::StatusOr<proto::RunConfig> rc = TrialRunConfig(plan, t);
      if (!rc.ok()) return rc.status();
      // The one file a trial reads besides its config: fail now rather than in every trial.
      if (!rc->train().expert_checkpoint().empty() && !fs::exists(rc->train().expert_checkpoint())) {
        return absl::NotFoundError(absl::StrCat("trial ", t.name, ": train.expert_checkpoint '",
                                                rc->train().expert_checkpoint(),
                                                "' does not exist (relative paths are relative to the working directory)"));
      }
      plan.update_threads =
          std::max({plan.update_threads, rc->ppo().num_threads(), rc->imitation().num_threads()});
      plan.trials.push_back(std::move(t));
    }
  }
  return plan;
}

PruneDecision MedianRule(const std::vector<double>& earlier, double value, int min_trials) {
  PruneDecision d;
  d.median = kNan;
  if (static_cast<int>(earlier.size()) + 1 < min_trials || earlier.empty()) return d;
  std::vector<double> v;
  for (double e : earlier) v.push_back(OrMinusInf(e));
  std::sort(v.begin(), v.end());
  const size_t n = v.size();
  d.median = n % 2 == 1 ? v[n / 2] : (v[n / 2 - 1] + v[n / 2]) / 2;
  d.prune = OrMinusInf(value) < d.median;
  return d;
}

absl::StatusOr<double> Objective(const proto::SweepObjective& objective,
                                 const google::protobuf::Map<std::string, double>& metrics) {
  auto get = [&](const std::string& name) -> absl::StatusOr<double> {
    auto it = metrics.find(name);
    if (it == metrics.end()) return absl::InvalidArgumentError(absl::StrCat("the evaluation has no metric ", name));
    return it->second;
  };
  if (objective.term_size() == 0) return get("episode_return");
  double sum = 0;
  for (const proto::SweepTerm& t : objective.term()) {
    absl::StatusOr<double> v = get(t.metric());
    if (!v.ok()) return v.status();
    sum += t.weight() * *v;
  }
  return sum;
}

std::vector<ConfigResult> RankConfigs(const SweepPlan& plan, const std::vector<SweepTrialState>& states) {
  std::vector<ConfigResult> out(plan.configs);
  std::vector<std::vector<double>> objectives(plan.configs);
  std::vector<std::map<std::string, std::vector<double>>> metrics(plan.configs);
  for (size_t i = 0; i < plan.trials.size() && i < states.size(); ++i) {
    const int c = plan.trials[i].config;
    const SweepTrialState& s = states[i];
    if (s.status() == SweepTrialState::DONE) {
      objectives[c].push_back(s.objective());
      for (const auto& [k, v] : s.metric()) metrics[c][k].push_back(v);
    } else if (s.status() == SweepTrialState::PRUNED) {
      ++out[c].seeds_pruned;
    } else if (s.status() == SweepTrialState::FAILED) {
      ++out[c].seeds_failed;
    }
  }
  auto mean = [](const std::vector<double>& v) {
    double s = 0;
    for (double x : v) s += x;
    return v.empty() ? kNan : s / static_cast<double>(v.size());
  };
  const proto::SweepObjective& o = plan.sweep.objective();
  for (int c = 0; c < plan.configs; ++c) {
    ConfigResult& r = out[c];
    r.config = c;
    r.seeds_done = static_cast<int>(objectives[c].size());
    r.objective = mean(objectives[c]);
    double ss = 0;
    for (double x : objectives[c]) ss += (x - r.objective) * (x - r.objective);
    r.objective_sd = r.seeds_done > 1 ? std::sqrt(ss / (r.seeds_done - 1)) : 0;
    for (const auto& [k, v] : metrics[c]) r.metric_means.push_back({k, mean(v)});
    auto m = [&](const char* name) { return metrics[c].count(name) ? mean(metrics[c][name]) : kNan; };
    r.feasible = r.seeds_done > 0 && m("crash_rate") <= o.max_crash_rate() && m("offroad_rate") <= o.max_offroad_rate();
  }
  std::vector<ConfigResult> ranked = out;
  // Every seed evaluated and feasible, then every seed evaluated but infeasible, then those with a
  // pruned or failed seed (their mean would cover only the seeds that survived), then nothing
  // evaluated; within a tier by objective.
  auto tier = [](const ConfigResult& r) {
    if (r.seeds_done == 0) return 3;
    if (r.seeds_pruned > 0 || r.seeds_failed > 0) return 2;
    return r.feasible ? 0 : 1;
  };
  std::stable_sort(ranked.begin(), ranked.end(), [&](const ConfigResult& a, const ConfigResult& b) {
    if (tier(a) != tier(b)) return tier(a) < tier(b);
    if (tier(a) == 3) return false;
    return OrMinusInf(a.objective) > OrMinusInf(b.objective);
  });
  for (size_t i = 0; i < ranked.size(); ++i) ranked[i].rank = static_cast<int>(i) + 1;
  return ranked;
}

namespace {

const char* StatusName(SweepTrialState::Status s) {
  switch (s) {
    case SweepTrialState::PENDING: return "pending";
    case SweepTrialState::TRAINING: return "training";
    case SweepTrialState::PRUNED: return "pruned";
    case SweepTrialState::TRAINED: return "trained";
    case SweepTrialState::DONE: return "done";
    case SweepTrialState::FAILED: return "failed";
  }
  return "?";
}

// A CSV cell: quoted when it holds a comma or a quote.
std::string CsvCell(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char ch : s) q += ch == '"' ? std::string("\"\"") : std::string(1, ch);
  return q + "\"";
}

std::string Num(double v) { return FormatDouble17(v); }

std::vector<std::string> MetricColumns() {
  std::vector<std::string> cols;
  for (int k = 0; k < evaluator::kNumMetrics; ++k) cols.push_back(evaluator::MetricName(static_cast<evaluator::Metric>(k)));
  return cols;
}

}  // namespace

std::string ResultsCsv(const SweepPlan& plan, const std::vector<ConfigResult>& ranked) {
  std::vector<std::string> header = {"rank", "config", "seeds_done", "seeds_pruned", "seeds_failed", "feasible",
                                     "objective", "objective_sd"};
  for (const proto::SweepParameter& p : plan.sweep.parameter()) header.push_back(p.field());
  for (const std::string& m : MetricColumns()) header.push_back(m);
  std::string out = absl::StrCat(absl::StrJoin(header, ","), "\n");
  for (const ConfigResult& r : ranked) {
    std::vector<std::string> row = {absl::StrCat(r.rank), absl::StrFormat("c%03d", r.config), absl::StrCat(r.seeds_done),
                                    absl::StrCat(r.seeds_pruned), absl::StrCat(r.seeds_failed), r.feasible ? "1" : "0",
                                    Num(r.objective), Num(r.objective_sd)};
    const Trial* t = nullptr;
    for (const Trial& tr : plan.trials) {
      if (tr.config == r.config) { t = &tr; break; }
    }
    for (int i = 0; i < plan.sweep.parameter_size(); ++i) row.push_back(t ? CsvCell(t->varied[i].second) : "");
    for (const std::string& m : MetricColumns()) {
      double v = kNan;
      for (const auto& [k, x] : r.metric_means) if (k == m) v = x;
      row.push_back(Num(v));
    }
    absl::StrAppend(&out, absl::StrJoin(row, ","), "\n");
  }
  return out;
}

std::string TrialsCsv(const SweepPlan& plan, const std::vector<SweepTrialState>& states) {
  std::vector<std::string> header = {"trial", "config", "seed", "status", "objective", "last_rung_env_steps",
                                     "last_rung_train_return"};
  for (const proto::SweepParameter& p : plan.sweep.parameter()) header.push_back(p.field());
  for (const std::string& m : MetricColumns()) header.push_back(m);
  std::string out = absl::StrCat(absl::StrJoin(header, ","), "\n");
  for (size_t i = 0; i < plan.trials.size(); ++i) {
    const Trial& t = plan.trials[i];
    const SweepTrialState& s = states[i];
    const bool done = s.status() == SweepTrialState::DONE;
    std::vector<std::string> row = {t.name, absl::StrFormat("c%03d", t.config), absl::StrCat(t.seed),
                                    StatusName(s.status()), Num(done ? s.objective() : kNan),
                                    s.rung_size() ? absl::StrCat(s.rung(s.rung_size() - 1).env_steps()) : "",
                                    Num(s.rung_size() ? s.rung(s.rung_size() - 1).train_return() : kNan)};
    for (const auto& [field, value] : t.varied) row.push_back(CsvCell(value));
    for (const std::string& m : MetricColumns()) {
      auto it = s.metric().find(m);
      row.push_back(Num(it == s.metric().end() ? kNan : it->second));
    }
    absl::StrAppend(&out, absl::StrJoin(row, ","), "\n");
  }
  return out;
}

// ---- the runner ---------------------------------------------------------------------------------

namespace {

std::string TrialDir(const std::string& sweep_dir, const Trial& t) {
  return Join(Join(sweep_dir, "trials"), t.name);
}

absl::Status WriteState(const std::string& dir, const SweepTrialState& s) {
  return WriteTextProtoFile(Join(dir, "state.pbtxt"), s);
}

// Runs argv (argv[0] a path) with stdout and stderr appended to log_path; polls `stop` and, once
// it is raised, sends the child SIGINT (avdrl-train then checkpoints) and waits for it. Returns
// the exit code (128 + signal when killed by one), or Internal when it cannot start.
absl::StatusOr<int> RunChild(const std::vector<std::string>& argv, const std::string& log_path,
                             const std::atomic<bool>* stop, bool* interrupted) {
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 0, "/dev/null", O_RDONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 1, log_path.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
  posix_spawn_file_actions_adddup2(&actions, 1, 2);
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  pid_t pid = 0;
  const int rc = posix_spawn(&pid, argv[0].c_str(), &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0) return absl::InternalError(absl::StrCat("cannot start ", argv[0], ": ", std::strerror(rc)));
  bool signalled = false;
  while (true) {
    int status = 0;
    const pid_t w = waitpid(pid, &status, WNOHANG);
    if (w == pid) {
      if (interrupted != nullptr) *interrupted = signalled;
      if (WIFEXITED(status)) return WEXITSTATUS(status);
      if (WIFSIGNALED(status)) return 128 + WTERMSIG(status);
      return 1;
    }
    if (w < 0 && errno != EINTR) return absl::InternalError(absl::StrCat("waitpid: ", std::strerror(errno)));
    if (!signalled && stop != nullptr && stop->load()) {
      kill(pid, SIGINT);
      signalled = true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
}

// The last PPO row of a run's metrics.csv: (env_steps, ep_return_mean100); env_steps -1 without one.
std::pair<int64_t, double> LastPpoRow(const std::string& run_dir) {
  absl::StatusOr<CsvTable> t = ReadNumericCsv(Join(run_dir, "metrics.csv"), true);
  if (!t.ok()) return {-1, kNan};
  const int phase = t->Column("phase"), steps = t->Column("env_steps"), ret = t->Column("ep_return_mean100");
  if (phase < 0 || steps < 0 || ret < 0) return {-1, kNan};
  for (auto it = t->rows.rbegin(); it != t->rows.rend(); ++it) {
    if ((*it)[phase] == 2) return {static_cast<int64_t>((*it)[steps]), (*it)[ret]};
  }
  return {-1, kNan};
}

class Runner {
 public:
  Runner(const SweepPlan& plan, const RunnerOptions& o, std::vector<SweepTrialState> states)
      : plan_(plan), o_(o), states_(std::move(states)) {}

  absl::Status Run() {
    const int n = static_cast<int>(plan_.trials.size());
    for (int i = 0; i < n; ++i) {
      // A trial interrupted while training or evaluating goes on from its checkpoint.
      if (states_[i].status() == SweepTrialState::FAILED) {
        states_[i].set_status(SweepTrialState::PENDING);
        states_[i].clear_error();
      }
    }
    Print(absl::StrFormat("sweep: %d configurations x %d seed(s) = %d trials, %d env steps each, %d at once%s", plan_.configs,
                          plan_.trials.empty() ? 0 : n / plan_.configs, n, plan_.total_env_steps, o_.parallel,
                          plan_.rung_steps.empty() ? "" : absl::StrCat(", median-rule pruning at ",
                                                                         absl::StrJoin(plan_.rung_steps, ", "), " steps")));
    Print(Counts());
    std::vector<std::thread> workers;
    for (int w = 0; w < std::max(1, o_.parallel); ++w) {
      workers.emplace_back([this] {
        while (!Stopped()) {
          const int i = next_.fetch_add(1);
          if (i >= static_cast<int>(plan_.trials.size())) break;
          RunTrial(i);
        }
      });
    }
    for (std::thread& t : workers) t.join();
    if (absl::Status s = WriteSweepResults(plan_, states_, o_.sweep_dir); !s.ok()) return s;
    Print(Counts());
    if (Stopped()) {
      return absl::CancelledError("sweep stopped; run the same command again to resume it");
    }
    return absl::OkStatus();
  }

 private:
  bool Stopped() const { return write_failed_.load() || (o_.stop != nullptr && o_.stop->load()); }

  void Print(const std::string& line) {
    if (o_.console == nullptr) return;
    std::lock_guard<std::mutex> lock(print_mu_);
    *o_.console << line << std::endl;
  }

  std::string Counts() {
    std::lock_guard<std::mutex> lock(mu_);
    int c[6] = {0, 0, 0, 0, 0, 0};
    for (const SweepTrialState& s : states_) ++c[s.status()];
    return absl::StrFormat("sweep: %d done, %d pruned, %d failed, %d running, %d to go", c[SweepTrialState::DONE],
                           c[SweepTrialState::PRUNED], c[SweepTrialState::FAILED],
                           c[SweepTrialState::TRAINING] + c[SweepTrialState::TRAINED], c[SweepTrialState::PENDING]);
  }

  void Save(int i, const std::string& dir) {
    SweepTrialState copy;
    {
      std::lock_guard<std::mutex> lock(mu_);
      copy = states_[i];
    }
    if (absl::Status s = WriteState(dir, copy); !s.ok()) {
      // The state is what a resume continues from: without it the sweep cannot go on safely.
      Print(absl::StrCat("sweep: error: ", s.message(), "; stopping"));
      write_failed_ = true;
    }
    cv_.notify_all();
  }

  void SetStatus(int i, SweepTrialState::Status st, const std::string& dir) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      states_[i].set_status(st);
    }
    Save(i, dir);
  }

  void Fail(int i, const std::string& dir, const std::string& why) {
    {
      std::lock_guard<std::mutex> lock(mu_);
      states_[i].set_status(SweepTrialState::FAILED);
      states_[i].set_error(why);
    }
    Save(i, dir);
    Print(absl::StrCat("sweep: ", plan_.trials[i].name, " failed: ", why, " (", Join(dir, "console.log"), ")"));
  }

  // Whether trial j is past rung r: it recorded the rung, or stopped (pruned, failed) before it.
  bool PastRung(int j, size_t r) const {
    const SweepTrialState& s = states_[j];
    if (static_cast<size_t>(s.rung_size()) > r) return true;
    return s.status() == SweepTrialState::PRUNED || s.status() == SweepTrialState::FAILED ||
           s.status() == SweepTrialState::DONE || s.status() == SweepTrialState::TRAINED;
  }

  void RunTrial(int i) {
    const Trial& t = plan_.trials[i];
    const std::string dir = TrialDir(o_.sweep_dir, t);
    SweepTrialState::Status status;
    {
      std::lock_guard<std::mutex> lock(mu_);
      status = states_[i].status();
    }
    if (status == SweepTrialState::DONE || status == SweepTrialState::PRUNED) return;
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) return Fail(i, dir, absl::StrCat("cannot create ", dir, ": ", ec.message()));
    (void)WriteFileAtomic(Join(dir, "overrides.txt"), absl::StrCat(absl::StrJoin(t.sets, "\n"), "\n"));
    const std::string run_dir = Join(dir, "run");
    const std::string log = Join(dir, "console.log");
    if (status != SweepTrialState::TRAINED) {
      SetStatus(i, SweepTrialState::TRAINING, dir);
      Print(absl::StrCat("sweep: ", t.name, " training (", absl::StrJoin(t.varied, " ", absl::PairFormatter("=")), ", seed ",
                         t.seed, ")"));
      std::vector<int64_t> stops = plan_.rung_steps;
      stops.push_back(plan_.total_env_steps);
      for (size_t r = 0; r < stops.size(); ++r) {
        const bool final_segment = r + 1 == stops.size();
        int recorded;
        {
          std::lock_guard<std::mutex> lock(mu_);
          recorded = states_[i].rung_size();
        }
        if (!final_segment && static_cast<int>(r) < recorded) continue;  // this rung was passed before a restart
        if (LastPpoRow(run_dir).first < stops[r]) {
          std::vector<std::string> argv = {Join(o_.bin_dir, "avdrl-train")};
          if (plan_.base_config_path.empty()) {
            argv.insert(argv.end(), {"--preset", plan_.base_preset});
          } else {
            argv.insert(argv.end(), {"--config", plan_.base_config_path});
          }
          for (const std::string& s : t.sets) argv.insert(argv.end(), {"--set", s});
          argv.insert(argv.end(), {"--seed", absl::StrCat(t.seed), "--run-dir", run_dir});
          // The cores left to each trial of `parallel` step its env copies (bit-identical for any count).
          const int cores = static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
          argv.insert(argv.end(), {"--collect-threads", absl::StrCat(std::max(1, cores / std::max(1, o_.parallel)))});
          // As rl::StartRun decides: a run dir with any checkpoint is resumed (a kill between the
          // first ckpt-N and latest.pb leaves only the numbered one).
          if (fs::exists(Join(run_dir, "checkpoints/latest.pb")) ||
              !rl::CheckpointStore(Join(run_dir, "checkpoints"), 1).List().empty()) {
            argv.push_back("--resume");
          }
          if (!final_segment) argv.insert(argv.end(), {"--stop-at-env-steps", absl::StrCat(stops[r])});
          bool interrupted = false;
          absl::StatusOr<int> rc = RunChild(argv, log, o_.stop, &interrupted);
          if (interrupted || Stopped()) return;  // resumable: the state stays TRAINING
          if (!rc.ok()) return Fail(i, dir, std::string(rc.status().message()));
          if (*rc != 0) return Fail(i, dir, absl::StrCat("avdrl-train exited with ", *rc));
          // avdrl-train also exits 0 when it was stopped by a signal of its own: check the target.
          const int64_t reached = LastPpoRow(run_dir).first;
          if (reached < stops[r]) {
            return Fail(i, dir, absl::StrCat("avdrl-train stopped at ", std::max<int64_t>(reached, 0), " of ", stops[r],
                                             " env steps"));
          }
        }
        if (final_segment) break;
        const double value = LastPpoRow(run_dir).second;
        // The median rule against the earlier trials, once each has passed this rung.
        std::vector<double> earlier;
        {
          std::unique_lock<std::mutex> lock(mu_);
          // Polled as well as notified: a stop raised while waiting wakes it within 100 ms.
          while (!cv_.wait_for(lock, std::chrono::milliseconds(100), [&] {
            if (Stopped()) return true;
            for (int j = 0; j < i; ++j) {
              if (!PastRung(j, r)) return false;
            }
            return true;
          })) {
          }
          if (Stopped()) return;
          for (int j = 0; j < i; ++j) {
            if (states_[j].rung_size() > static_cast<int>(r)) earlier.push_back(states_[j].rung(static_cast<int>(r)).train_return());
          }
        }
        const PruneDecision d = MedianRule(earlier, value, plan_.sweep.pruning().min_trials());
        {
          std::lock_guard<std::mutex> lock(mu_);
          SweepTrialState::Rung* rung = states_[i].add_rung();
          rung->set_env_steps(stops[r]);
          rung->set_train_return(value);
          rung->set_median(d.median);
          if (d.prune) states_[i].set_status(SweepTrialState::PRUNED);
        }
        Save(i, dir);
        Print(absl::StrFormat("sweep: %s at %d steps: training return %.2f, median of %d earlier %s -> %s", t.name,
                              stops[r], value, earlier.size(), std::isnan(d.median) ? "n/a" : absl::StrFormat("%.2f", d.median),
                              d.prune ? "pruned" : "continues"));
        if (d.prune) {
          Print(Counts());
          return;
        }
      }
      SetStatus(i, SweepTrialState::TRAINED, dir);
    }
    // Evaluation on the fixed episodes.
    const proto::SweepObjective& ob = plan_.sweep.objective();
    const std::string eval_dir = Join(dir, "eval");
    std::vector<std::string> argv = {Join(o_.bin_dir, "avdrl-evaluator"), "run",
                                     "--checkpoint", Join(run_dir, "checkpoints/latest.pb"),
                                     "--episodes", absl::StrCat(ob.episodes()),
                                     "--seed", absl::StrCat(ob.seed()),
                                     "--threads", "1", "--quiet", "--no-trace", "--no-explain",
                                     "--label", t.name, "--out", eval_dir};
    bool interrupted = false;
    absl::StatusOr<int> rc = RunChild(argv, log, o_.stop, &interrupted);
    if (interrupted || Stopped()) return;
    if (!rc.ok()) return Fail(i, dir, std::string(rc.status().message()));
    if (*rc != 0) return Fail(i, dir, absl::StrCat("avdrl-evaluator exited with ", *rc));
    absl::StatusOr<std::vector<evaluator::EpisodeMetrics>> eps = evaluator::ReadEpisodesCsv(Join(eval_dir, "episodes.csv"));
    if (!eps.ok()) return Fail(i, dir, std::string(eps.status().message()));
    const evaluator::Summary summary = evaluator::Summarise(*eps, evaluator::kDefaultTtcCapS);
    SweepTrialState done;
    {
      std::lock_guard<std::mutex> lock(mu_);
      done = states_[i];
    }
    for (int k = 0; k < evaluator::kNumMetrics; ++k) {
      (*done.mutable_metric())[evaluator::MetricName(static_cast<evaluator::Metric>(k))] = summary.metric[k].mean;
    }
    absl::StatusOr<double> obj = Objective(ob, done.metric());
    if (!obj.ok()) return Fail(i, dir, std::string(obj.status().message()));
    done.set_objective(*obj);
    done.set_status(SweepTrialState::DONE);
    {
      std::lock_guard<std::mutex> lock(mu_);
      states_[i] = done;
    }
    Save(i, dir);
    Print(absl::StrFormat("sweep: %s done: objective %.3f (return %.2f, crash %.2f, off-road %.2f, distance %.0f m)", t.name,
                          *obj, done.metric().at("episode_return"), done.metric().at("crash_rate"),
                          done.metric().at("offroad_rate"), done.metric().at("distance_m")));
    Print(Counts());
  }

  const SweepPlan& plan_;
  const RunnerOptions& o_;
  std::mutex mu_;  // guards states_
  std::condition_variable cv_;
  std::vector<SweepTrialState> states_;
  std::atomic<int> next_{0};
  std::atomic<bool> write_failed_{false};
  std::mutex print_mu_;
};

}  // namespace

absl::StatusOr<std::vector<SweepTrialState>> ReadTrialStates(const SweepPlan& plan, const std::string& sweep_dir) {
  std::vector<SweepTrialState> states(plan.trials.size());
  for (size_t i = 0; i < plan.trials.size(); ++i) {
    const std::string path = Join(TrialDir(sweep_dir, plan.trials[i]), "state.pbtxt");
    if (!fs::exists(path)) continue;
    if (absl::Status s = ReadTextProtoFile(path, &states[i]); !s.ok()) {
      return absl::DataLossError(absl::StrCat("trial ", plan.trials[i].name, ": ", s.message(),
                                              " (fix or delete the file to run the trial again)"));
    }
  }
  return states;
}

absl::Status CheckSameSweep(const SweepPlan& plan, const std::string& sweep_dir) {
  const std::string copy = Join(sweep_dir, "sweep.pbtxt");
  if (!fs::exists(copy)) return absl::OkStatus();
  proto::SweepConfig before;
  if (absl::Status s = ReadTextProtoFile(copy, &before); !s.ok()) return s;
  proto::SweepConfig now = plan.sweep;
  // How many trials run at once does not change what they compute.
  before.clear_parallel();
  now.clear_parallel();
  if (!google::protobuf::util::MessageDifferencer::Equivalent(before, now)) {
    return absl::FailedPreconditionError(absl::StrCat(
        sweep_dir, " holds a different sweep (", copy, "); use another --out, or the same sweep file to resume"));
  }
  return absl::OkStatus();
}

absl::Status RunSweep(const SweepPlan& plan, const RunnerOptions& options) {
  std::error_code ec;
  fs::create_directories(Join(options.sweep_dir, "trials"), ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create ", options.sweep_dir, ": ", ec.message()));
  // One avdrl-sweep per folder: two would run two trainers in one run dir.
  const std::string lock_path = Join(options.sweep_dir, ".lock");
  const int lock_fd = ::open(lock_path.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (lock_fd < 0) return absl::InternalError(absl::StrCat("cannot open ", lock_path, ": ", std::strerror(errno)));
  if (::flock(lock_fd, LOCK_EX | LOCK_NB) != 0) {
    ::close(lock_fd);
    return absl::FailedPreconditionError(absl::StrCat(
        options.sweep_dir, " is in use by another avdrl-sweep (", lock_path,
        " is locked); wait for it, or stop it (its trainers stop with it)"));
  }
  struct Unlock {
    int fd;
    ~Unlock() { ::close(fd); }
  } unlock{lock_fd};
  // The sweep file as read; a different sweep in the same folder is refused (its trial names
  // would mean other configurations).
  if (absl::Status s = CheckSameSweep(plan, options.sweep_dir); !s.ok()) return s;
  const std::string copy = Join(options.sweep_dir, "sweep.pbtxt");
  if (!fs::exists(copy)) {
    if (absl::Status s = WriteTextProtoFile(copy, plan.sweep); !s.ok()) return s;
  }
  for (const char* b : {"avdrl-train", "avdrl-evaluator"}) {
    if (access(Join(options.bin_dir, b).c_str(), X_OK) != 0) {
      return absl::NotFoundError(absl::StrCat(Join(options.bin_dir, b), " not found (--bin)"));
    }
  }
  absl::StatusOr<std::vector<SweepTrialState>> states = ReadTrialStates(plan, options.sweep_dir);
  if (!states.ok()) return states.status();
  Runner runner(plan, options, std::move(*states));
  return runner.Run();
}

// ---- the report ---------------------------------------------------------------------------------

absl::Status WriteSweepResults(const SweepPlan& plan, const std::vector<SweepTrialState>& states,
                               const std::string& sweep_dir) {
  const std::vector<ConfigResult> ranked = RankConfigs(plan, states);
  if (absl::Status s = WriteFileAtomic(Join(sweep_dir, "results.csv"), ResultsCsv(plan, ranked)); !s.ok()) return s;
  if (absl::Status s = WriteFileAtomic(Join(sweep_dir, "trials.csv"), TrialsCsv(plan, states)); !s.ok()) return s;

  evaluator::HtmlReport report("avdrl sweep");
  report.Section("Sweep");
  evaluator::HtmlTable info;
  const int per = plan.configs > 0 ? static_cast<int>(plan.trials.size()) / plan.configs : 0;
  info.rows = {{"base", plan.base_config_path.empty() ? "preset " + plan.base_preset : plan.base_config_path},
               {"fixed overrides", absl::StrJoin(plan.sweep.set(), " ")},
               {"search", plan.sweep.search() == proto::SEARCH_GRID ? "grid" : "random"},
               {"trials", absl::StrFormat("%d configurations x %d seed(s), %d env steps each", plan.configs, per,
                                          plan.total_env_steps)},
               {"pruning", plan.rung_steps.empty() ? "none"
                                                   : absl::StrCat("median rule at ", absl::StrJoin(plan.rung_steps, ", "),
                                                                  " env steps")},
               {"objective", plan.sweep.objective().term_size() == 0 ? "mean episode_return" : "weighted sum"},
               {"constraints", absl::StrFormat("crash rate <= %g, off-road rate <= %g (%d episodes from seed %d, mean actions)",
                                               plan.sweep.objective().max_crash_rate(),
                                               plan.sweep.objective().max_offroad_rate(),
                                               plan.sweep.objective().episodes(), plan.sweep.objective().seed())}};
  report.Table(info);
  report.Section("Configurations, ranked");
  evaluator::HtmlTable table;
  table.caption = "Feasible configurations first (mean crash and off-road rates within the bounds), by objective; "
                  "means over the evaluated seeds. results.csv has every metric.";
  table.header = {"rank", "config", "seeds (done/pruned/failed)", "feasible", "objective", "sd"};
  for (const proto::SweepParameter& p : plan.sweep.parameter()) table.header.push_back(p.field());
  for (const char* m : {"episode_return", "crash_rate", "offroad_rate", "distance_m"}) table.header.push_back(m);
  for (const ConfigResult& r : ranked) {
    std::vector<std::string> row = {absl::StrCat(r.rank), absl::StrFormat("c%03d", r.config),
                                    absl::StrFormat("%d/%d/%d", r.seeds_done, r.seeds_pruned, r.seeds_failed),
                                    r.seeds_done ? (r.feasible ? "yes" : "no") : "", absl::StrFormat("%.4g", r.objective),
                                    absl::StrFormat("%.3g", r.objective_sd)};
    for (const Trial& t : plan.trials) {
      if (t.config != r.config) continue;
      for (const auto& [f, v] : t.varied) row.push_back(v);
      break;
    }
    for (const char* m : {"episode_return", "crash_rate", "offroad_rate", "distance_m"}) {
      double v = kNan;
      for (const auto& [k, x] : r.metric_means) if (k == m) v = x;
      row.push_back(absl::StrFormat("%.4g", v));
    }
    table.rows.push_back(std::move(row));
  }
  report.Table(table);

  // Figures: the objective against each varied field, and the learning curves of the best.
  const std::string fig_dir = Join(sweep_dir, "figures");
  std::error_code ec;
  fs::create_directories(fig_dir, ec);
  evaluator::FigureRenderer renderer;
  report.Section("Objective against each varied field");
  for (int k = 0; k < plan.sweep.parameter_size(); ++k) {
    const proto::SweepParameter& p = plan.sweep.parameter(k);
    // Numeric values on their axis; other values (enum names, booleans) by their index in the list.
    bool numeric = true;
    std::vector<std::string> labels;
    for (const Trial& t : plan.trials) {
      double v;
      if (!absl::SimpleAtod(t.varied[k].second, &v)) numeric = false;
      if (std::find(labels.begin(), labels.end(), t.varied[k].second) == labels.end()) labels.push_back(t.varied[k].second);
    }
    std::string csv = "x,objective,feasible\n";
    int points = 0;
    for (size_t i = 0; i < plan.trials.size(); ++i) {
      if (states[i].status() != SweepTrialState::DONE) continue;
      const Trial& t = plan.trials[i];
      double x = 0;
      if (numeric) {
        (void)absl::SimpleAtod(t.varied[k].second, &x);
      } else {
        x = static_cast<double>(std::find(labels.begin(), labels.end(), t.varied[k].second) - labels.begin());
      }
      const double crash = states[i].metric().count("crash_rate") ? states[i].metric().at("crash_rate") : kNan;
      const double off = states[i].metric().count("offroad_rate") ? states[i].metric().at("offroad_rate") : kNan;
      const bool feasible = crash <= plan.sweep.objective().max_crash_rate() && off <= plan.sweep.objective().max_offroad_rate();
      absl::StrAppend(&csv, Num(x), ",", Num(states[i].objective()), ",", feasible ? 1 : 0, "\n");
      ++points;
    }
    const std::string name = absl::StrFormat("param%d", k + 1);
    if (absl::Status s = WriteFileAtomic(Join(fig_dir, name + ".csv"), csv); !s.ok()) return s;
    std::string xtics;
    if (!numeric) {
      std::vector<std::string> tics;
      for (size_t l = 0; l < labels.size(); ++l) tics.push_back(absl::StrCat(evaluator::GnuplotQuote(labels[l]), " ", l));
      xtics = absl::StrCat("set xtics (", absl::StrJoin(tics, ", "), ")\nset xrange [-0.5:", labels.size() - 0.5, "]\n");
    }
    const std::string script = absl::StrCat(
        "reset\nset datafile separator ','\nset key outside below horizontal\nset grid\n",
        numeric ? "set offsets graph 0.05, graph 0.05, graph 0.05, graph 0.05\n" : "", xtics,
        numeric && p.log() ? "set logscale x\n" : "", "set xlabel ", evaluator::GnuplotQuote(p.field()),
        "\nset ylabel 'objective'\n",
        points == 0 ? "set label 1 'no finished trial yet' at graph 0.4, graph 0.5\nplot [0:1] [0:1] NaN notitle\n"
                    : absl::StrCat("plot '", name, ".csv' every ::1 using 1:($3==1?$2:1/0) with points pt 7 ps 1.2 title 'within the constraints', \\\n",
                                   "     '", name, ".csv' every ::1 using 1:($3==0?$2:1/0) with points pt 6 ps 1.2 title 'outside'\n"));
    evaluator::Figure fig;
    fig.name = name;
    fig.title = p.field();
    fig.caption = absl::StrCat("Objective of every evaluated trial against ", p.field(), " (", points, " trials).");
    fig.data_files = {name + ".csv"};
    (void)renderer.Render(fig_dir, script, evaluator::FigureSize{700, 450}, &fig);
    report.AddFigure(fig, "figures/");
  }
  // Learning curves: training return (metrics.csv ep_return_mean100) of every seed of the best
  // kTopCurves configurations.
  std::vector<std::string> plots;
  std::vector<std::string> data_files;
  for (size_t r = 0; r < ranked.size() && static_cast<int>(r) < kTopCurves; ++r) {
    if (ranked[r].seeds_done == 0) break;
    for (size_t i = 0; i < plan.trials.size(); ++i) {
      const Trial& t = plan.trials[i];
      if (t.config != ranked[r].config) continue;
      absl::StatusOr<CsvTable> m = ReadNumericCsv(Join(Join(TrialDir(sweep_dir, t), "run"), "metrics.csv"), true);
      if (!m.ok()) continue;
      const int phase = m->Column("phase"), steps = m->Column("env_steps"), ret = m->Column("ep_return_mean100");
      if (phase < 0 || steps < 0 || ret < 0) continue;
      std::string csv = "env_steps,ep_return_mean100\n";
      for (const std::vector<double>& row : m->rows) {
        if (row[phase] == 2) absl::StrAppend(&csv, Num(row[steps]), ",", Num(row[ret]), "\n");
      }
      const std::string file = absl::StrCat("curve-", t.name, ".csv");
      if (absl::Status s = WriteFileAtomic(Join(fig_dir, file), csv); !s.ok()) return s;
      data_files.push_back(file);
      plots.push_back(absl::StrCat("'", file, "' every ::1 using 1:2 with lines lw 1.5 lc ", r + 1, " title ",
                                   evaluator::GnuplotQuote(absl::StrCat("#", r + 1, " ", t.name))));
    }
  }
  report.Section("Learning curves of the best configurations");
  evaluator::Figure curves;
  curves.name = "curves";
  curves.title = "Training return";
  curves.caption = absl::StrCat("Mean return of the last 100 training episodes (metrics.csv) against PPO env steps, every "
                                "seed of the ", kTopCurves, " best configurations (one colour each).");
  curves.data_files = data_files;
  const std::string script =
      absl::StrCat("reset\nset datafile separator ','\nset key bottom right\nset grid\nset xlabel 'PPO env steps'\n"
                   "set ylabel 'training return (last 100 episodes)'\n",
                   plots.empty() ? "set label 1 'no finished trial yet' at graph 0.4, graph 0.5\nplot [0:1] [0:1] NaN notitle\n"
                                 : absl::StrCat("plot ", absl::StrJoin(plots, ", \\\n     "), "\n"));
  (void)renderer.Render(fig_dir, script, evaluator::FigureSize{900, 500}, &curves);
  report.AddFigure(curves, "figures/");
  report.Links({{"results.csv: the configurations, ranked", "results.csv"},
                {"trials.csv: every trial", "trials.csv"},
                {"sweep.pbtxt: the sweep file", "sweep.pbtxt"}});
  return WriteFileAtomic(Join(sweep_dir, "index.html"), report.Render());
}

}  // namespace avdrl::sweep
