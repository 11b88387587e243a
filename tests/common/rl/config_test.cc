#include "common/rl/config.h"

#include <string>

#include "common/nn/model_spec.h"
#include "common/rl/presets.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"

namespace avdrl::rl {
namespace {

std::string Preset(const char* name) { return std::string(AVDRL_SOURCE_DIR) + "/deploy/configs/" + name; }

TEST(ConfigTest, PresetsLoad) {
  absl::StatusOr<proto::RunConfig> paper = LoadRunConfig(Preset("paper.pbtxt"));
  ASSERT_TRUE(paper.ok()) << paper.status();
  EXPECT_EQ(nn::MakeModelSpec(paper->model())->parameter_count(), 42309);
  EXPECT_EQ(paper->sim().lanes_count(), 3);
  EXPECT_EQ(paper->sim().policy_frequency_hz(), 5);
  absl::StatusOr<proto::RunConfig> base = LoadRunConfig(Preset("paper_baseline.pbtxt"));
  ASSERT_TRUE(base.ok()) << base.status();
  EXPECT_EQ(nn::MakeModelSpec(base->model())->parameter_count(), 42501);
  // The presets' sim sections are deploy/configs/paper_sim.pbtxt.
  proto::SimConfig sim;
  ASSERT_TRUE(ReadTextProtoFile(Preset("paper_sim.pbtxt"), &sim).ok());
  EXPECT_EQ(sim.SerializeAsString(), paper->sim().SerializeAsString());
  EXPECT_EQ(sim.SerializeAsString(), base->sim().SerializeAsString());
}

TEST(ConfigTest, BuiltInPresetsAreTheFilesOfDeployConfigs) {
  const std::vector<std::string> names = PresetNames();
  EXPECT_EQ(names, (std::vector<std::string>{"paper", "paper_baseline", "paper_sb3", "paper_sb3_baseline"}));
  for (const std::string& name : names) {
    absl::StatusOr<proto::RunConfig> built_in = LoadPreset(name);
    ASSERT_TRUE(built_in.ok()) << name << ": " << built_in.status();
    absl::StatusOr<proto::RunConfig> file = LoadRunConfig(Preset((name + ".pbtxt").c_str()));
    ASSERT_TRUE(file.ok()) << name << ": " << file.status();
    EXPECT_EQ(built_in->SerializeAsString(), file->SerializeAsString()) << name;
  }
  EXPECT_EQ(LoadPreset("nope").status().message(),
            "no preset 'nope' (built in: paper, paper_baseline, paper_sb3, paper_sb3_baseline)");
}

// The first reproduction's presets keep Stable-Baselines3's PPO defaults.
TEST(ConfigTest, Sb3PresetsKeepStableBaselines3Defaults) {
  for (const char* name : {"paper_sb3", "paper_sb3_baseline"}) {
    absl::StatusOr<proto::RunConfig> c = LoadPreset(name);
    ASSERT_TRUE(c.ok()) << c.status();
    const proto::RunConfig defaults;
    // Equivalent: a field set to its default equals an unset one.
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equivalent(c->ppo(), defaults.ppo())) << name;
    EXPECT_EQ(c->model().log_std_init(), 0) << name;
    EXPECT_TRUE(google::protobuf::util::MessageDifferencer::Equivalent(c->sim().paper_reward(),
                                                                       defaults.sim().paper_reward()))
        << name;
  }
}

TEST(ConfigTest, AnEmptyFileIsAnError) {
  const std::string path = ::testing::TempDir() + "/avdrl_empty_config.pbtxt";
  ASSERT_TRUE(WriteFileAtomic(path, "# nothing but a comment\n\n").ok());
  absl::StatusOr<proto::RunConfig> c = LoadRunConfig(path);
  ASSERT_FALSE(c.ok());
  EXPECT_NE(c.status().message().find("sets no field"), std::string::npos) << c.status();
  EXPECT_NE(c.status().message().find(path), std::string::npos) << c.status();
}

TEST(ConfigTest, DefaultsAreStableBaselines3s) {
  const proto::RunConfig c;
  EXPECT_TRUE(ValidateRunConfig(c).ok()) << ValidateRunConfig(c);
  EXPECT_EQ(c.ppo().learning_rate(), 3e-4);
  EXPECT_EQ(c.ppo().minibatch_size(), 64);
  EXPECT_EQ(c.ppo().num_epochs(), 10);
  EXPECT_EQ(c.ppo().gamma(), 0.99);
  EXPECT_EQ(c.ppo().gae_lambda(), 0.95);
  EXPECT_EQ(c.ppo().clip_range(), 0.2);
  EXPECT_EQ(c.ppo().clip_range_vf(), 0);
  EXPECT_TRUE(c.ppo().normalize_advantage());
  EXPECT_EQ(c.ppo().ent_coef(), 0);
  EXPECT_EQ(c.ppo().vf_coef(), 0.5);
  EXPECT_EQ(c.ppo().max_grad_norm(), 0.5);
  EXPECT_EQ(c.ppo().target_kl(), 0);
  EXPECT_EQ(c.ppo().adam_eps(), 1e-5);
  EXPECT_EQ(c.model().log_std_init(), 0);
}

void ExpectError(const std::string& text, const std::string& field) {
  proto::RunConfig c;
  ASSERT_TRUE(ParseTextProto(text, "<test>", &c).ok()) << text;
  const absl::Status s = ValidateRunConfig(c);
  EXPECT_EQ(s.code(), absl::StatusCode::kInvalidArgument) << text;
  EXPECT_NE(s.message().find(field), std::string::npos) << text << " -> " << s;
}

TEST(ConfigTest, OutOfRangeValuesNameTheField) {
  ExpectError("ppo { clip_range: 20 }", "ppo.clip_range");
  ExpectError("ppo { clip_range: 0 }", "ppo.clip_range");
  ExpectError("ppo { gamma: 1.5 }", "ppo.gamma");
  ExpectError("ppo { learning_rate: -1 }", "ppo.learning_rate");
  ExpectError("ppo { learning_rate: nan }", "ppo.learning_rate");
  ExpectError("ppo { minibatch_size: 0 }", "ppo.minibatch_size");
  ExpectError("ppo { num_epochs: 0 }", "ppo.num_epochs");
  ExpectError("ppo { adam_beta2: 1 }", "ppo.adam_beta2");
  ExpectError("ppo { num_threads: 0 }", "ppo.num_threads");
  ExpectError("ppo { minibatch_size: 100000 }", "ppo.minibatch_size");
  ExpectError("imitation { action_weight: 0 value_weight: 0 }", "imitation.action_weight");
  ExpectError("imitation { num_epochs: -2 }", "imitation.num_epochs");
  ExpectError("train { num_envs: 0 }", "train.num_envs");
  ExpectError("train { keep_checkpoints: 0 }", "train.keep_checkpoints");
  ExpectError("train { imitation_env_steps: 100 }", "train.expert_checkpoint");
  ExpectError("train { expert_checkpoint: \"x.pb\" }", "train.imitation_env_steps");
  ExpectError("train { dagger: true }", "train.dagger");
  ExpectError("model { attention_heads: 3 }", "model.attention_heads");
  ExpectError("sim { lanes_count: 0 }", "lanes_count");
}

TEST(ConfigTest, UnknownFieldsAndMissingFilesAreErrors) {
  proto::RunConfig c;
  const absl::Status s = ParseTextProto("ppo { clip_rnage: 0.1 }", "<test>", &c);
  EXPECT_FALSE(s.ok());
  EXPECT_NE(s.message().find("clip_rnage"), std::string::npos) << s;
  EXPECT_EQ(LoadRunConfig("/nonexistent/run.pbtxt").status().code(), absl::StatusCode::kNotFound);
}


// ---- --set FIELD=VALUE and --seed N ------------------------------------------------------------

TEST(ConfigOverridesTest, SetsScalarsEnumsBoolsAndStringsByPath) {
  proto::RunConfig c;
  ASSERT_TRUE(SetTextProtoField("ppo.learning_rate=1e-4", &c).ok());
  EXPECT_EQ(c.ppo().learning_rate(), 1e-4);
  ASSERT_TRUE(SetTextProtoField("sim.paper_reward.weight_lateral=0.3", &c).ok());
  EXPECT_EQ(c.sim().paper_reward().weight_lateral(), 0.3);
  ASSERT_TRUE(SetTextProtoField("model.log_std_init=-1", &c).ok());
  EXPECT_EQ(c.model().log_std_init(), -1.0f);
  ASSERT_TRUE(SetTextProtoField("ppo.learning_rate_schedule=LR_LINEAR", &c).ok());
  EXPECT_EQ(c.ppo().learning_rate_schedule(), proto::LR_LINEAR);
  ASSERT_TRUE(SetTextProtoField("model.architecture=1", &c).ok());  // enum by number
  EXPECT_EQ(static_cast<int>(c.model().architecture()), 1);
  ASSERT_TRUE(SetTextProtoField("ppo.normalize_advantage=false", &c).ok());
  EXPECT_FALSE(c.ppo().normalize_advantage());
  ASSERT_TRUE(SetTextProtoField("train.expert_checkpoint=runs/b/checkpoints/latest.pb", &c).ok());
  EXPECT_EQ(c.train().expert_checkpoint(), "runs/b/checkpoints/latest.pb");
  ASSERT_TRUE(SetTextProtoField("train.expert_checkpoint=\"a b.pb\"", &c).ok());  // quoted
  EXPECT_EQ(c.train().expert_checkpoint(), "a b.pb");
  ASSERT_TRUE(SetTextProtoField(" train.num_envs = 16 ", &c).ok());  // spaces around
  EXPECT_EQ(c.train().num_envs(), 16);
  ASSERT_TRUE(SetTextProtoField("train.seed=18446744073709551615", &c).ok());  // uint64 max
  EXPECT_EQ(c.train().seed(), 18446744073709551615ULL);
}

// The error message of SetTextProtoField for `assignment`, "" when it succeeds.
std::string SetError(const std::string& assignment) {
  proto::RunConfig c;
  const proto::RunConfig before = c;
  absl::Status s = SetTextProtoField(assignment, &c);
  EXPECT_EQ(c.SerializeAsString(), before.SerializeAsString()) << "a failed --set changed the config";
  return std::string(s.message());
}

TEST(ConfigOverridesTest, BadPathsAndValuesAreClearErrors) {
  EXPECT_NE(SetError("ppo.learning_rate").find("expected FIELD=VALUE"), std::string::npos);
  EXPECT_NE(SetError("=3").find("expected FIELD=VALUE"), std::string::npos);
  std::string e = SetError("ppo.learning_rat=1");
  EXPECT_NE(e.find("ppo has no field 'learning_rat'"), std::string::npos) << e;
  EXPECT_NE(e.find("learning_rate"), std::string::npos) << e;  // lists the fields
  e = SetError("pp.learning_rate=1");
  EXPECT_NE(e.find("RunConfig has no field 'pp'"), std::string::npos) << e;
  e = SetError("ppo..learning_rate=1");
  EXPECT_NE(e.find("has no field ''"), std::string::npos) << e;
  e = SetError("ppo=1");
  EXPECT_NE(e.find("ppo is a section"), std::string::npos) << e;
  e = SetError("ppo.learning_rate.x=1");
  EXPECT_NE(e.find("ppo.learning_rate is a double field, not a section"), std::string::npos) << e;
  e = SetError("ppo.learning_rate=fast");
  EXPECT_NE(e.find("'fast' is not a valid value for ppo.learning_rate (expected double)"), std::string::npos) << e;
  e = SetError("ppo.learning_rate=1e-4x");  // trailing garbage
  EXPECT_NE(e.find("not a valid value"), std::string::npos) << e;
  e = SetError("ppo.learning_rate=");
  EXPECT_NE(e.find("no value for ppo.learning_rate"), std::string::npos) << e;
  e = SetError("train.num_envs=2.5");
  EXPECT_NE(e.find("expected int32"), std::string::npos) << e;
  e = SetError("train.num_envs=99999999999");  // int32 overflow
  EXPECT_NE(e.find("not a valid value for train.num_envs"), std::string::npos) << e;
  e = SetError("train.seed=-1");  // uint64
  EXPECT_NE(e.find("not a valid value for train.seed"), std::string::npos) << e;
  e = SetError("ppo.learning_rate_schedule=LR_COSINE");
  EXPECT_NE(e.find("expected one of LR_CONSTANT, LR_LINEAR"), std::string::npos) << e;
  e = SetError("ppo.normalize_advantage=maybe");
  EXPECT_NE(e.find("expected true or false"), std::string::npos) << e;
}

TEST(ConfigOverridesTest, ValidatedLikeTheFileAndBlamed) {
  absl::StatusOr<proto::RunConfig> base = LoadRunConfig(Preset("paper_baseline.pbtxt"));
  ASSERT_TRUE(base.ok()) << base.status();
  ConfigOverrides o;
  o.sets = {"ppo.learning_rate=1e-4", "ppo.clip_range=20"};
  absl::StatusOr<proto::RunConfig> bad = LoadRunConfig(Preset("paper_baseline.pbtxt"), o);
  ASSERT_FALSE(bad.ok());
  EXPECT_EQ(bad.status().message(), "--set ppo.clip_range=20: ppo.clip_range must be in (0, 10], got 20");
  // Infinity parses, and is then out of range.
  o.sets = {"ppo.learning_rate=inf"};
  bad = LoadRunConfig(Preset("paper_baseline.pbtxt"), o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("--set ppo.learning_rate=inf: ppo.learning_rate must be finite, got inf"),
            std::string::npos)
      << bad.status();
  o.sets = {"sim.vehicles_density=-1"};
  bad = LoadRunConfig(Preset("paper_baseline.pbtxt"), o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("--set sim.vehicles_density=-1: sim: SimConfig.vehicles_density"),
            std::string::npos)
      << bad.status();
  // A bad path names the override.
  o.sets = {"ppo.nope=1"};
  bad = LoadRunConfig(Preset("paper_baseline.pbtxt"), o);
  ASSERT_FALSE(bad.ok());
  EXPECT_NE(bad.status().message().find("--set 'ppo.nope=1': ppo has no field 'nope'"), std::string::npos)
      << bad.status();
  // Overrides apply in order, the seed last; the rest of the file is kept.
  o.sets = {"ppo.learning_rate=1e-4", "ppo.learning_rate=2e-4", "train.seed=5", "model.log_std_init=-1.6"};
  o.seed = 7;
  absl::StatusOr<proto::RunConfig> good = LoadRunConfig(Preset("paper_baseline.pbtxt"), o);
  ASSERT_TRUE(good.ok()) << good.status();
  EXPECT_EQ(good->ppo().learning_rate(), 2e-4);
  EXPECT_EQ(good->train().seed(), 7u);
  EXPECT_EQ(good->model().log_std_init(), -1.6f);
  proto::RunConfig expected = *base;
  expected.mutable_ppo()->set_learning_rate(2e-4);
  expected.mutable_train()->set_seed(7);
  expected.mutable_model()->set_log_std_init(-1.6f);
  EXPECT_EQ(good->SerializeAsString(), expected.SerializeAsString());
  EXPECT_EQ(o.ToString(),
            "--set ppo.learning_rate=1e-4 --set ppo.learning_rate=2e-4 --set train.seed=5 --set "
            "model.log_std_init=-1.6 --seed 7");
  // A constraint between fields names the override after which it broke.
  proto::RunConfig small = *base;
  ConfigOverrides both;
  both.sets = {"train.num_envs=1", "train.steps_per_env=8"};
  absl::Status s = ApplyConfigOverrides(both, "preset paper_baseline", &small);
  EXPECT_EQ(s.message(),
            "--set train.steps_per_env=8: ppo.minibatch_size (256) must be <= train.num_envs * "
            "train.steps_per_env (8)");
  // A source that is invalid by itself, and stays so, is named.
  proto::RunConfig broken = *base;
  broken.mutable_ppo()->set_gamma(2);
  ConfigOverrides lr;
  lr.sets = {"ppo.learning_rate=1e-4"};
  s = ApplyConfigOverrides(lr, "x.pbtxt", &broken);
  EXPECT_EQ(s.message(), "x.pbtxt with --set ppo.learning_rate=1e-4: ppo.gamma must be in [0, 1], got 2");
}

}  // namespace
}  // namespace avdrl::rl
