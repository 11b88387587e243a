#include "common/rl/config.h"

#include <string>

#include "common/nn/model_spec.h"
#include "common/util/proto_io.h"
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

}  // namespace
}  // namespace avdrl::rl
