#include "common/rl/checkpoint.h"
#include "common/rl/run_start.h"

#include <cmath>
#include <filesystem>
#include <limits>
#include <string>
#include <system_error>
#include <vector>

#include <unistd.h>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"

namespace avdrl::rl {
namespace {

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

std::string TempDir(const std::string& name) {
  // The process id keeps concurrent test runs (ctest -j, several build folders) apart.
  const std::string dir = ::testing::TempDir() + "/avdrl_ckpt_" + std::to_string(getpid()) + "_" + name;
  std::filesystem::remove_all(dir);
  Created().dirs.push_back(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

struct Fixture {
  proto::RunConfig config;
  proto::ModelSpec spec = *nn::MakeModelSpec(proto::ModelConfig());
  TrainingState state;
  Fixture() {
    config.mutable_train()->set_seed(5);
    state.params = nn::InitialParameters(spec, 1);
    state.adam = nn::Adam(spec.parameter_count(), nn::AdamOptions{});
    std::vector<float> g(state.params.size(), 0.01f);
    std::vector<float> p = state.params;
    state.adam.Step(g.data(), 1e-3, p.data());
    state.params = p;
    state.counters.set_env_steps(2048);
    state.counters.set_updates(1);
    state.counters.set_policy_version(1);
    state.counters.set_phase(proto::PHASE_PPO);
    state.learner_rng = Rng(3);
    state.learner_rng.Next();
    state.noise_rngs = {Rng(1), Rng(2)};
  }
};

TEST(CheckpointTest, RoundTripRestoresEverything) {
  const Fixture f;
  proto::ModelWeights expert;
  *expert.mutable_spec() = f.spec;
  expert.mutable_parameters()->Add(f.state.params.begin(), f.state.params.end());
  const proto::Checkpoint ckpt = MakeCheckpoint(f.config, f.spec, f.state, &expert);
  ASSERT_TRUE(ValidateCheckpoint(ckpt).ok()) << ValidateCheckpoint(ckpt);
  const std::string path = TempDir("roundtrip") + "/c.pb";
  ASSERT_TRUE(WriteBinaryProtoFile(path, ckpt).ok());
  absl::StatusOr<proto::Checkpoint> read = ReadCheckpoint(path);
  ASSERT_TRUE(read.ok()) << read.status();
  TrainingState s = RestoreTrainingState(*read, nn::AdamOptions{});
  EXPECT_EQ(s.params, f.state.params);
  EXPECT_EQ(s.adam.m(), f.state.adam.m());
  EXPECT_EQ(s.adam.v(), f.state.adam.v());
  EXPECT_EQ(s.adam.step(), 1);
  EXPECT_EQ(s.counters.SerializeAsString(), f.state.counters.SerializeAsString());
  Rng learner = f.state.learner_rng;
  EXPECT_EQ(s.learner_rng.Next(), learner.Next());
  ASSERT_EQ(s.noise_rngs.size(), 2u);
  EXPECT_TRUE(s.noise_rngs[1] == f.state.noise_rngs[1]);
  EXPECT_EQ(read->config().train().seed(), 5u);
  absl::StatusOr<proto::ModelWeights> e = ReadExpertModel(path);
  ASSERT_TRUE(e.ok());
  EXPECT_EQ(e->parameters_size(), f.spec.parameter_count());
}

TEST(CheckpointTest, BadCheckpointsAreDataLossNamingTheProblem) {
  const Fixture f;
  const proto::Checkpoint good = MakeCheckpoint(f.config, f.spec, f.state, nullptr);
  proto::Checkpoint c = good;
  c.mutable_parameters()->RemoveLast();
  EXPECT_EQ(ValidateCheckpoint(c).code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(ValidateCheckpoint(c).message().find("model parameters"), std::string::npos);
  c = good;
  c.set_parameters(10, NAN);
  EXPECT_NE(ValidateCheckpoint(c).message().find("parameters[10]"), std::string::npos);
  c = good;
  c.mutable_adam()->mutable_v()->Clear();
  EXPECT_NE(ValidateCheckpoint(c).message().find("adam.v"), std::string::npos);
  c = good;
  c.mutable_rng()->set_action_noise(1, "not a state");
  EXPECT_NE(ValidateCheckpoint(c).message().find("action_noise[1]"), std::string::npos);
  c = good;
  c.mutable_spec()->set_attention_heads(3);
  EXPECT_NE(ValidateCheckpoint(c).message().find("spec"), std::string::npos);
  c = good;
  c.set_format_version(9);
  EXPECT_NE(ValidateCheckpoint(c).message().find("format_version"), std::string::npos);

  const std::string dir = TempDir("bad");
  ASSERT_TRUE(WriteFileAtomic(dir + "/garbage.pb", "\xff\xff\xff not a proto").ok());
  EXPECT_EQ(ReadCheckpoint(dir + "/garbage.pb").status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(ReadCheckpoint(dir + "/missing.pb").status().code(), absl::StatusCode::kNotFound);
  c = good;
  c.mutable_parameters()->RemoveLast();
  ASSERT_TRUE(WriteBinaryProtoFile(dir + "/short.pb", c).ok());
  const absl::Status s = ReadCheckpoint(dir + "/short.pb").status();
  EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss);
  EXPECT_NE(s.message().find("short.pb"), std::string::npos) << s;
}

TEST(CheckpointStoreTest, KeepsTheNewestAndLatest) {
  const Fixture f;
  const std::string dir = TempDir("store") + "/checkpoints";  // created by Save
  CheckpointStore store(dir, 3);
  for (int64_t v = 1; v <= 6; ++v) {
    TrainingState s = f.state;
    s.counters.set_policy_version(v);
    ASSERT_TRUE(store.Save(MakeCheckpoint(f.config, f.spec, s, nullptr), v).ok());
  }
  EXPECT_EQ(store.List(), (std::vector<int64_t>{4, 5, 6}));
  absl::StatusOr<proto::Checkpoint> latest = ReadCheckpoint(store.LatestPath());
  ASSERT_TRUE(latest.ok());
  EXPECT_EQ(latest->counters().policy_version(), 6);
  EXPECT_TRUE(std::filesystem::exists(dir + "/ckpt-0000000006.pb"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/ckpt-0000000003.pb"));
}


// Writes `n` bytes of garbage into the middle of a file (as a disk or a stray writer might).
void Scribble(const std::string& path, size_t n, uint64_t seed) {
  absl::StatusOr<std::string> bytes = ReadFile(path);
  ASSERT_TRUE(bytes.ok());
  Rng rng(seed);
  std::string b = *bytes;
  ASSERT_GT(b.size(), n + 100);
  const size_t at = b.size() / 3;
  for (size_t i = 0; i < n; ++i) b[at + i] = static_cast<char>(rng.Next() & 0xff);
  ASSERT_TRUE(WriteFileAtomic(path, b).ok());
}

TEST(CheckpointStoreTest, ChecksumRejectsChangedBytesAndOldFilesStillRead) {
  const Fixture f;
  const std::string dir = TempDir("crc");
  CheckpointStore store(dir, 3);
  ASSERT_TRUE(store.Save(MakeCheckpoint(f.config, f.spec, f.state, nullptr), 1).ok());
  absl::StatusOr<proto::Checkpoint> good = ReadCheckpoint(store.LatestPath());
  ASSERT_TRUE(good.ok()) << good.status();
  ASSERT_TRUE(good->has_crc32());
  EXPECT_EQ(good->crc32(), CheckpointCrc(*good));
  // Flipping one parameter's bits in the message changes the checksum.
  proto::Checkpoint changed = *good;
  changed.set_parameters(7, changed.parameters(7) + 1e-3f);
  EXPECT_FALSE(CheckpointCrcMatches(changed));
  // 1,000 random bytes written into the file: rejected, whether or not the bytes still parse.
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    ASSERT_TRUE(store.Save(MakeCheckpoint(f.config, f.spec, f.state, nullptr), 1).ok());
    Scribble(store.LatestPath(), 1000, seed);
    const absl::Status s = ReadCheckpoint(store.LatestPath()).status();
    EXPECT_EQ(s.code(), absl::StatusCode::kDataLoss) << "seed " << seed << ": " << s;
  }
  // A checkpoint written before the checksum existed (no crc32) is read as before.
  proto::Checkpoint old = *good;
  old.clear_crc32();
  ASSERT_TRUE(WriteBinaryProtoFile(dir + "/old.pb", old).ok());
  EXPECT_TRUE(ReadCheckpoint(dir + "/old.pb").ok());
}

TEST(CheckpointStoreTest, NonFiniteStateIsNeverWritten) {
  const Fixture f;
  const std::string dir = TempDir("nonfinite");
  CheckpointStore store(dir, 3);
  ASSERT_TRUE(store.Save(MakeCheckpoint(f.config, f.spec, f.state, nullptr), 1).ok());
  proto::Checkpoint bad = MakeCheckpoint(f.config, f.spec, f.state, nullptr);
  bad.set_parameters(3, std::nanf(""));
  EXPECT_EQ(store.Save(bad, 2).code(), absl::StatusCode::kInternal);
  bad = MakeCheckpoint(f.config, f.spec, f.state, nullptr);
  bad.mutable_adam()->set_v(0, std::numeric_limits<float>::infinity());
  EXPECT_EQ(store.Save(bad, 2).code(), absl::StatusCode::kInternal);
  EXPECT_EQ(store.List(), (std::vector<int64_t>{1}));  // the last good one is still the newest
  EXPECT_TRUE(ReadCheckpoint(store.LatestPath()).ok());
}

TEST(CheckpointStoreTest, NewestValidFallsBackPastCorruptAndTruncatedFiles) {
  const Fixture f;
  const std::string dir = TempDir("fallback");
  CheckpointStore store(dir, 5);
  for (int64_t v = 1; v <= 3; ++v) {
    TrainingState s = f.state;
    s.counters.set_policy_version(v);
    ASSERT_TRUE(store.Save(MakeCheckpoint(f.config, f.spec, s, nullptr), v).ok());
  }
  std::vector<std::string> skipped;
  absl::StatusOr<proto::Checkpoint> c = store.ReadNewestValid(&skipped);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ(c->counters().policy_version(), 3);
  EXPECT_TRUE(skipped.empty());
  // latest.pb truncated, ckpt-3 corrupted: ckpt-2 is the newest valid one.
  absl::StatusOr<std::string> bytes = ReadFile(store.LatestPath());
  ASSERT_TRUE(WriteFileAtomic(store.LatestPath(), bytes->substr(0, bytes->size() / 2)).ok());
  Scribble(store.NumberedPath(3), 1000, 9);
  c = store.ReadNewestValid(&skipped);
  ASSERT_TRUE(c.ok()) << c.status();
  EXPECT_EQ(c->counters().policy_version(), 2);
  ASSERT_EQ(skipped.size(), 2u);
  EXPECT_NE(skipped[0].find("latest.pb"), std::string::npos) << skipped[0];
  EXPECT_NE(skipped[1].find("ckpt-0000000003.pb"), std::string::npos) << skipped[1];
  // None valid: DataLoss naming each; no checkpoint at all: NotFound.
  Scribble(store.NumberedPath(2), 1000, 10);
  Scribble(store.NumberedPath(1), 1000, 11);
  EXPECT_EQ(store.ReadNewestValid(nullptr).status().code(), absl::StatusCode::kDataLoss);
  EXPECT_EQ(CheckpointStore(TempDir("empty"), 5).ReadNewestValid(nullptr).status().code(),
            absl::StatusCode::kNotFound);
}

TEST(CheckpointStoreTest, OddNamesAreNotCheckpointsAndTemporariesAreRemoved) {
  const Fixture f;
  const std::string dir = TempDir("names");
  CheckpointStore store(dir, 5);
  ASSERT_TRUE(store.Save(MakeCheckpoint(f.config, f.spec, f.state, nullptr), 4).ok());
  for (const char* name : {"ckpt-99999999999999999999.pb", "ckpt-.pb", "ckpt-12a.pb", "ckpt-5.pb.bak"}) {
    ASSERT_TRUE(WriteFileAtomic(dir + "/" + name, "x").ok());
  }
  EXPECT_EQ(store.List(), (std::vector<int64_t>{4}));  // no out_of_range, no odd name
  for (const char* name : {".ckpt-0000000005.pb.tmpAbC123", ".latest.pb.tmpzzzzzz"}) {
    ASSERT_TRUE(WriteFileAtomic(dir + "/" + name, "partial").ok());
  }
  ASSERT_TRUE(WriteFileAtomic(dir + "/.keep", "not a temporary").ok());
  EXPECT_EQ(store.RemoveTemporaries(), 2);
  EXPECT_FALSE(std::filesystem::exists(dir + "/.latest.pb.tmpzzzzzz"));
  EXPECT_TRUE(std::filesystem::exists(dir + "/.keep"));
  EXPECT_TRUE(std::filesystem::exists(store.LatestPath()));
}

TEST(TruncateMetricsCsvTest, DropsRowsAfterTheVersionAndTornRows) {
  const std::string dir = TempDir("metrics");
  const std::string path = dir + "/metrics.csv";
  EXPECT_EQ(*TruncateMetricsCsv(path, 3), 0);  // no file
  ASSERT_TRUE(WriteFileAtomic(path, "policy_version,phase,env_steps\n1,2,2048\n2,2,4096\n3,2,6144\n4,2,8192\n5,2,1").ok());
  absl::StatusOr<int> dropped = TruncateMetricsCsv(path, 3);
  ASSERT_TRUE(dropped.ok()) << dropped.status();
  EXPECT_EQ(*dropped, 2);
  EXPECT_EQ(*ReadFile(path), "policy_version,phase,env_steps\n1,2,2048\n2,2,4096\n3,2,6144\n");
  EXPECT_EQ(*TruncateMetricsCsv(path, 3), 0);
  ASSERT_TRUE(WriteFileAtomic(path, "phase,env_steps\n2,2048\n").ok());
  EXPECT_EQ(TruncateMetricsCsv(path, 3).status().code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace avdrl::rl
