#include "common/rl/trainer.h"

#include <algorithm>
#include <atomic>
#include <filesystem>
#include <chrono>
#include <fstream>
#include <regex>
#include <sstream>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

#include "common/rl/checkpoint.h"
#include "common/nn/model_spec.h"
#include "common/rl/config.h"
#include "common/util/csv.h"
#include "common/util/proto_io.h"
#include "common/util/files.h"
#include "absl/strings/str_cat.h"
#include "common/rl/run_start.h"
#include "gtest/gtest.h"
#include "spdlog/sinks/null_sink.h"
#include "spdlog/sinks/ostream_sink.h"

namespace avdrl::rl {
namespace {

std::shared_ptr<spdlog::logger> QuietLog() {
  return std::make_shared<spdlog::logger>("test", std::make_shared<spdlog::sinks::null_sink_mt>());
}

// Deletes the folders the tests made when the test program exits.
struct CreatedDirs {
  std::vector<std::string> dirs;
  ~CreatedDirs() {
    std::error_code ec;
    for (const std::string& d : dirs) std::filesystem::remove_all(d, ec);
  }
};
CreatedDirs& Created() {
  static CreatedDirs created;
  return created;
}

std::string RunDir(const std::string& name) {
  // The process id keeps concurrent test runs (ctest -j, several build folders) apart.
  const std::string dir = ::testing::TempDir() + "/avdrl_trainer_" + std::to_string(getpid()) + "_" + name;
  std::filesystem::remove_all(dir);
  Created().dirs.push_back(dir);
  return dir;
}

// A small, fast run: the paper's highway with 20 vehicles, a small MLP, 2 envs x 32 steps per
// update, 4 PPO updates, a checkpoint every 2.
proto::RunConfig SmallConfig() {
  proto::RunConfig c;
  const absl::Status s = ParseTextProto(R"pb(
    sim { lanes_count: 3 vehicles_count: 20 policy_frequency_hz: 5 duration_s: 10 }
    model { architecture: ARCH_MLP mlp_hidden_size: 32 feature_size: 16 head_hidden_size: 16 }
    ppo { minibatch_size: 32 num_epochs: 2 }
    imitation { minibatch_size: 32 num_epochs: 2 }
    train { seed: 3 num_envs: 2 steps_per_env: 32 total_env_steps: 256
            checkpoint_every_updates: 2 keep_checkpoints: 1 }
  )pb", "<test>", &c);
  EXPECT_TRUE(s.ok()) << s;
  EXPECT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
  return c;
}

absl::Status Train(const proto::RunConfig& c, const std::string& dir, bool resume) {
  TrainerOptions o;
  o.run_dir = dir;
  o.resume = resume;
  return RunTraining(c, o, QuietLog());
}

proto::Checkpoint Latest(const std::string& dir) {
  absl::StatusOr<proto::Checkpoint> c = ReadCheckpoint(dir + "/checkpoints/latest.pb");
  EXPECT_TRUE(c.ok()) << c.status();
  return c.ok() ? *c : proto::Checkpoint();
}

int MetricsRows(const std::string& dir) {
  absl::StatusOr<CsvTable> t = ReadNumericCsv(dir + "/metrics.csv", true);
  EXPECT_TRUE(t.ok()) << t.status();
  if (!t.ok()) return -1;
  EXPECT_EQ(t->header, MetricsColumns());
  return static_cast<int>(t->rows.size());
}

TEST(TrainerTest, SameConfigAndSeedGiveBitIdenticalWeights) {
  const proto::RunConfig c = SmallConfig();
  const std::string a = RunDir("a"), b = RunDir("b");
  ASSERT_TRUE(Train(c, a, false).ok());
  ASSERT_TRUE(Train(c, b, false).ok());
  const proto::Checkpoint ca = Latest(a), cb = Latest(b);
  EXPECT_EQ(ca.counters().policy_version(), 4);
  EXPECT_EQ(ca.counters().env_steps(), 256);
  EXPECT_EQ(ca.counters().phase(), proto::PHASE_PPO);
  EXPECT_EQ(ca.adam().step(), 4 * 2 * 2);  // 4 updates x 2 epochs x 2 minibatches
  EXPECT_EQ(ca.parameters().size(), cb.parameters().size());
  EXPECT_TRUE(std::equal(ca.parameters().begin(), ca.parameters().end(), cb.parameters().begin()));
  EXPECT_EQ(ca.SerializeAsString(), cb.SerializeAsString());
  EXPECT_EQ(MetricsRows(a), 4);
  EXPECT_TRUE(std::filesystem::exists(a + "/config.pbtxt"));
  EXPECT_EQ(CheckpointStore(a + "/checkpoints", 1).List(), (std::vector<int64_t>{4}));
  // A different seed trains differently.
  proto::RunConfig other = c;
  other.mutable_train()->set_seed(4);
  const std::string d = RunDir("d");
  ASSERT_TRUE(Train(other, d, false).ok());
  EXPECT_NE(Latest(d).parameters(0), ca.parameters(0));
}

TEST(TrainerTest, ResumeContinuesAndGuardsTheRunDir) {
  proto::RunConfig c = SmallConfig();
  const std::string dir = RunDir("resume");
  ASSERT_TRUE(Train(c, dir, false).ok());
  // A second fresh start in the same folder is refused; resuming a folder without a run too.
  EXPECT_EQ(Train(c, dir, false).code(), absl::StatusCode::kFailedPrecondition);
  EXPECT_EQ(Train(c, RunDir("empty"), true).code(), absl::StatusCode::kNotFound);
  // Other training settings are refused on resume.
  proto::RunConfig changed = c;
  changed.mutable_ppo()->set_gamma(0.5);
  EXPECT_EQ(Train(changed, dir, true).code(), absl::StatusCode::kInvalidArgument);
  // Extending the run is allowed.
  c.mutable_train()->set_total_env_steps(384);
  const proto::Checkpoint before = Latest(dir);
  ASSERT_TRUE(Train(c, dir, true).ok());
  const proto::Checkpoint after = Latest(dir);
  EXPECT_EQ(after.counters().policy_version(), 6);
  EXPECT_EQ(after.counters().env_steps(), 384);
  EXPECT_EQ(after.adam().step(), before.adam().step() + 2 * 2 * 2);
  EXPECT_EQ(MetricsRows(dir), 6);
}

// With observation normalisation: the same seed gives the same weights and statistics; a resume
// carries the statistics on (a resumed run is reproducible, though not bit-identical to an
// uninterrupted one: its episodes restart) and the checkpoint's parameters are the folded ones: the
// first-minibatch ratio of every update stays within ObsNormalizer::kRatioTolerance of 1, so
// actors acting with them on raw observations are on-policy.
TEST(TrainerTest, ObservationNormalisationIsReproducibleResumableAndOnPolicy) {
  proto::RunConfig c = SmallConfig();
  c.mutable_train()->set_normalize_observations(true);
  const std::string a = RunDir("norm_a"), a2 = RunDir("norm_a2");
  ASSERT_TRUE(Train(c, a, false).ok());
  ASSERT_TRUE(Train(c, a2, false).ok());
  const proto::Checkpoint full = Latest(a);
  ASSERT_TRUE(full.has_obs_normalizer());
  EXPECT_EQ(full.obs_normalizer().ego_count(), 256);  // every observation trained on
  EXPECT_EQ(Latest(a2).SerializeAsString(), full.SerializeAsString());
  // Stop halfway and resume to the end, twice: the statistics carry on through the checkpoint
  // (all 256 observations counted) and the two resumed runs agree bit for bit.
  proto::RunConfig half = c;
  half.mutable_train()->set_total_env_steps(128);
  std::string resumed_bytes;
  for (const char* name : {"norm_b", "norm_c"}) {
    const std::string dir = RunDir(name);
    ASSERT_TRUE(Train(half, dir, false).ok());
    EXPECT_EQ(Latest(dir).obs_normalizer().ego_count(), 128);
    ASSERT_TRUE(Train(c, dir, true).ok());
    const proto::Checkpoint resumed = Latest(dir);
    EXPECT_EQ(resumed.obs_normalizer().ego_count(), 256);
    if (resumed_bytes.empty()) {
      resumed_bytes = resumed.SerializeAsString();
    } else {
      EXPECT_EQ(resumed.SerializeAsString(), resumed_bytes);
    }
  }
  // Without normalisation the same seed trains other weights (the option is not a no-op).
  proto::RunConfig plain = SmallConfig();
  const std::string p = RunDir("norm_plain");
  ASSERT_TRUE(Train(plain, p, false).ok());
  EXPECT_FALSE(Latest(p).has_obs_normalizer());
  EXPECT_FALSE(std::equal(full.parameters().begin(), full.parameters().end(), Latest(p).parameters().begin()));
  absl::StatusOr<CsvTable> m = ReadNumericCsv(a + "/metrics.csv", true);
  ASSERT_TRUE(m.ok()) << m.status();
  const auto col = std::find(m->header.begin(), m->header.end(), "first_ratio_deviation") - m->header.begin();
  ASSERT_LT(col, static_cast<long>(m->header.size()));
  for (const auto& row : m->rows) EXPECT_LE(row[col], ObsNormalizer::kRatioTolerance);
}

// A resume after a crash: latest.pb corrupt (resume falls back to the newest valid numbered
// checkpoint), metrics.csv holding rows past that checkpoint (cut back, so no version is counted
// twice), and a temporary left by an interrupted write (removed).
TEST(TrainerTest, ResumeFallsBackToTheNewestValidCheckpointAndCutsMetrics) {
  proto::RunConfig c = SmallConfig();
  c.mutable_train()->set_checkpoint_every_updates(1);
  c.mutable_train()->set_keep_checkpoints(3);
  const std::string dir = RunDir("crash");
  ASSERT_TRUE(Train(c, dir, false).ok());  // versions 1-4, ckpt-2..4 kept
  // latest.pb (version 4) and ckpt-4 corrupted: version 3 is the newest valid.
  for (const char* name : {"latest.pb", "ckpt-0000000004.pb"}) {
    const std::string path = dir + "/checkpoints/" + name;
    absl::StatusOr<std::string> bytes = ReadFile(path);
    ASSERT_TRUE(bytes.ok());
    ASSERT_TRUE(WriteFileAtomic(path, bytes->substr(0, bytes->size() - 100)).ok());
  }
  ASSERT_TRUE(WriteFileAtomic(dir + "/checkpoints/.latest.pb.tmpQ1w2E3", "torn").ok());
  EXPECT_EQ(MetricsRows(dir), 4);
  c.mutable_train()->set_total_env_steps(384);  // to version 6
  ASSERT_TRUE(Train(c, dir, true).ok());
  const proto::Checkpoint after = Latest(dir);
  EXPECT_EQ(after.counters().policy_version(), 6);
  EXPECT_EQ(after.counters().env_steps(), 384);
  // Rows 1-3, then 4-6 redone from version 3: every version once.
  absl::StatusOr<CsvTable> t = ReadNumericCsv(dir + "/metrics.csv", true);
  ASSERT_TRUE(t.ok());
  const int v = t->Column("policy_version");
  std::vector<int> versions;
  for (const auto& row : t->rows) versions.push_back(static_cast<int>(row[v]));
  EXPECT_EQ(versions, (std::vector<int>{1, 2, 3, 4, 5, 6}));
  EXPECT_FALSE(std::filesystem::exists(dir + "/checkpoints/.latest.pb.tmpQ1w2E3"));
}

// One writer per run dir: a second trainer (or learner) on it fails before reading or writing
// anything, naming the holder; the lock goes with the process that holds it.
TEST(TrainerTest, ARunDirIsLockedByItsWriter) {
  const std::string dir = RunDir("locked");
  std::filesystem::create_directories(dir);
  absl::StatusOr<std::unique_ptr<RunDirLock>> held = RunDirLock::Acquire(dir);
  ASSERT_TRUE(held.ok()) << held.status();
  absl::StatusOr<std::unique_ptr<RunDirLock>> second = RunDirLock::Acquire(dir);
  ASSERT_FALSE(second.ok());
  EXPECT_NE(second.status().message().find(absl::StrCat("(pid ", getpid(), ",")), std::string::npos)
      << second.status();
  const absl::Status s = Train(SmallConfig(), dir, false);
  EXPECT_EQ(s.code(), absl::StatusCode::kFailedPrecondition) << s;
  EXPECT_NE(s.message().find("is in use by another process"), std::string::npos) << s;
  EXPECT_FALSE(std::filesystem::exists(dir + "/config.pbtxt"));  // nothing written
  held->reset();
  EXPECT_TRUE(Train(SmallConfig(), dir, false).ok());
  EXPECT_TRUE(RunDirLock::Acquire(dir).ok());  // released when the trainer returned
}

// The small run's config for a 2-head attention student of `expert_dir`'s latest checkpoint:
// 128 imitation steps, then `ppo_steps` of PPO.
proto::RunConfig AttentionStudent(const std::string& expert_dir, int ppo_steps) {
  proto::RunConfig c = SmallConfig();
  proto::ModelConfig* m = c.mutable_model();
  m->set_architecture(proto::ARCH_EGO_ATTENTION);
  m->set_attention_heads(2);
  m->set_feature_size(16);
  m->set_embedding_hidden_size(16);
  c.mutable_train()->set_expert_checkpoint(expert_dir + "/checkpoints/latest.pb");
  c.mutable_train()->set_imitation_env_steps(128);
  c.mutable_train()->set_total_env_steps(ppo_steps);
  return c;
}

TEST(TrainerTest, ImitationStageThenPpo) {
  // An expert: the small baseline of a first run.
  const std::string expert_dir = RunDir("expert");
  ASSERT_TRUE(Train(SmallConfig(), expert_dir, false).ok());
  for (bool dagger : {false, true}) {
    proto::RunConfig c = AttentionStudent(expert_dir, 128);
    c.mutable_train()->set_dagger(dagger);
    ASSERT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
    const std::string dir = RunDir(dagger ? "dagger" : "student");
    ASSERT_TRUE(Train(c, dir, false).ok());
    const proto::Checkpoint ckpt = Latest(dir);
    EXPECT_EQ(ckpt.counters().imitation_env_steps(), 128);
    EXPECT_EQ(ckpt.counters().imitation_updates(), 2);
    EXPECT_EQ(ckpt.counters().updates(), 2);
    EXPECT_EQ(ckpt.counters().policy_version(), 4);
    EXPECT_EQ(ckpt.counters().phase(), proto::PHASE_PPO);
    ASSERT_TRUE(ckpt.has_expert());
    EXPECT_EQ(ckpt.expert().spec().architecture(), proto::ARCH_MLP);
    absl::StatusOr<CsvTable> t = ReadNumericCsv(dir + "/metrics.csv", true);
    ASSERT_TRUE(t.ok());
    ASSERT_EQ(t->rows.size(), 4u);
    const int phase = t->Column("phase"), mse = t->Column("action_mse"), kl = t->Column("approx_kl");
    EXPECT_EQ(t->rows[0][phase], proto::PHASE_IMITATION);
    EXPECT_EQ(t->rows[3][phase], proto::PHASE_PPO);
    EXPECT_GE(t->rows[0][mse], 0.0);
    EXPECT_GE(t->rows[3][kl], 0.0);
  }
  // A missing expert is a clear error.
  proto::RunConfig c = SmallConfig();
  c.mutable_train()->set_expert_checkpoint(expert_dir + "/nope.pb");
  c.mutable_train()->set_imitation_env_steps(64);
  const absl::Status s = Train(c, RunDir("noexpert"), false);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.message().find("train.expert_checkpoint"), std::string::npos) << s;
}

// imitation.inherit_log_std: a fresh student starts with the expert's log-std (not
// model.log_std_init), keeps it through imitation (which fits means and values only), and a resumed
// run keeps its own.
TEST(TrainerTest, AStudentInheritsTheExpertsLogStd) {
  proto::RunConfig e = SmallConfig();
  e.mutable_model()->set_log_std_init(-1.25);
  const std::string expert_dir = RunDir("lsexpert");
  ASSERT_TRUE(Train(e, expert_dir, false).ok());
  const proto::Checkpoint expert = Latest(expert_dir);
  auto log_std = [](const proto::ModelSpec& spec, const std::vector<float>& p) {
    for (const proto::TensorInfo& t : spec.tensors()) {
      if (t.role() == proto::ROLE_LOG_STD) return std::vector<float>(p.begin() + t.offset(), p.begin() + t.offset() + t.shape(0));
    }
    return std::vector<float>();
  };
  const std::vector<float> want =
      log_std(expert.spec(), std::vector<float>(expert.parameters().begin(), expert.parameters().end()));
  ASSERT_EQ(want.size(), 2u);
  // The expert trained its log-std away from its initial -1.25 (else the test could not tell).
  ASSERT_NE(want[0], -1.25f);
  for (bool inherit : {false, true}) {
    proto::RunConfig c = AttentionStudent(expert_dir, 64);
    c.mutable_model()->set_log_std_init(-0.5);
    c.mutable_imitation()->set_inherit_log_std(inherit);
    ASSERT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
    absl::StatusOr<proto::ModelSpec> spec = nn::MakeModelSpec(c.model());
    ASSERT_TRUE(spec.ok());
    const std::string dir = RunDir(inherit ? "inherit" : "noinherit");
    {
      CheckpointStore store(dir + "/checkpoints", 1);
      absl::StatusOr<RunStart> start = StartRun(c, *spec, dir, store, false);
      ASSERT_TRUE(start.ok()) << start.status();
      const std::vector<float> initial = {-0.5f, -0.5f};
      EXPECT_EQ(log_std(*spec, start->state.params), inherit ? want : initial);
    }
    // Imitation leaves the log-std alone: metrics.csv's log_std_mean of every imitation update.
    ASSERT_TRUE(Train(c, dir, false).ok());
    absl::StatusOr<CsvTable> t = ReadNumericCsv(dir + "/metrics.csv", true);
    ASSERT_TRUE(t.ok()) << t.status();
    const int phase = t->Column("phase"), ls = t->Column("log_std_mean");
    int imitation_rows = 0;
    for (const auto& row : t->rows) {
      if (row[phase] != static_cast<double>(proto::PHASE_IMITATION)) continue;
      ++imitation_rows;
      EXPECT_NEAR(row[ls], inherit ? (want[0] + want[1]) / 2.0 : -0.5, 1e-6);
    }
    EXPECT_EQ(imitation_rows, 2);
  }
  // A bad pairing is an error naming the option: an expert whose log-std tensor has another shape.
  proto::ModelWeights bad;
  *bad.mutable_spec() = expert.spec();
  for (proto::TensorInfo& t : *bad.mutable_spec()->mutable_tensors()) {
    if (t.role() == proto::ROLE_LOG_STD) t.set_shape(0, 3);
  }
  std::vector<float> params(expert.spec().parameter_count(), 0.0f);
  EXPECT_EQ(InheritLogStd(bad, expert.spec(), &params).code(), absl::StatusCode::kInvalidArgument);
}

TEST(TrainerTest, StopFlagCheckpointsAndReturns) {
  const std::string dir = RunDir("stop");
  std::atomic<bool> stop{true};
  TrainerOptions o;
  o.run_dir = dir;
  o.stop = &stop;
  ASSERT_TRUE(RunTraining(SmallConfig(), o, QuietLog()).ok());
  EXPECT_EQ(Latest(dir).counters().policy_version(), 0);
  o.stop = nullptr;
  o.resume = true;
  o.stop_at_env_steps = 128;
  ASSERT_TRUE(RunTraining(SmallConfig(), o, QuietLog()).ok());
  EXPECT_EQ(Latest(dir).counters().env_steps(), 128);
}

TEST(TrainerTest, ProgressLineCountsToTheStopTarget) {
  // --stop-at-env-steps 128 of a 100,000-step run: the percentage and the ETA are to 128.
  proto::RunConfig c = SmallConfig();
  c.mutable_train()->set_total_env_steps(100000);
  c.mutable_train()->set_checkpoint_every_updates(0);
  std::ostringstream text;
  auto sink = std::make_shared<spdlog::sinks::ostream_sink_mt>(text);
  sink->set_pattern("%v");
  auto log = std::make_shared<spdlog::logger>("test", sink);
  TrainerOptions o;
  o.run_dir = RunDir("progress");
  o.stop_at_env_steps = 128;
  const auto t0 = std::chrono::steady_clock::now();
  ASSERT_TRUE(RunTraining(c, o, log).ok());
  const double run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::vector<std::string> lines;
  std::istringstream in(text.str());
  for (std::string line; std::getline(in, line);) {
    if (line.rfind("[ppo] update", 0) == 0) lines.push_back(line);
  }
  ASSERT_EQ(lines.size(), 2u) << text.str();  // 2 envs x 32 steps per update
  EXPECT_NE(lines[0].find("env steps 64/128 (50.0%) [stop target; run total 100000]"), std::string::npos)
      << lines[0];
  EXPECT_NE(lines[1].find("env steps 128/128 (100.0%) [stop target; run total 100000]"), std::string::npos)
      << lines[1];
  EXPECT_NE(lines[1].find("| ETA 0 s"), std::string::npos) << lines[1];
  // After the first update, half of the steps to the target are left: the ETA is this stage's
  // time so far, so at most the whole run (not the ~1,500 times more that 99,936 steps would take).
  std::smatch m;
  ASSERT_TRUE(std::regex_search(lines[0], m, std::regex("\\| ETA (\\d+) s$"))) << lines[0];
  EXPECT_LE(std::stod(m[1]), run_s + 1) << lines[0];

  // Without a stop target, the line counts to the run's total and carries no note.
  proto::RunConfig full = SmallConfig();
  std::ostringstream text2;
  auto sink2 = std::make_shared<spdlog::sinks::ostream_sink_mt>(text2);
  sink2->set_pattern("%v");
  TrainerOptions o2;
  o2.run_dir = RunDir("progress_full");
  ASSERT_TRUE(RunTraining(full, o2, std::make_shared<spdlog::logger>("test", sink2)).ok());
  EXPECT_NE(text2.str().find("env steps 64/256 (25.0%) | return100"), std::string::npos) << text2.str();
  EXPECT_NE(text2.str().find("env steps 256/256 (100.0%) | return100"), std::string::npos) << text2.str();
  EXPECT_EQ(text2.str().find("stop target"), std::string::npos) << text2.str();
}

}  // namespace
}  // namespace avdrl::rl
