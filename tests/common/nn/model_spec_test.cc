#include "common/nn/model_spec.h"

#include <cmath>

#include "gtest/gtest.h"

namespace avdrl::nn {
namespace {

proto::ModelConfig Attention(int heads) {
  proto::ModelConfig c;
  c.set_architecture(proto::ARCH_EGO_ATTENTION);
  c.set_attention_heads(heads);
  return c;
}

proto::ModelConfig Baseline() {
  proto::ModelConfig c;
  c.set_architecture(proto::ARCH_MLP);
  return c;
}

TEST(ModelSpecTest, ParameterCountsAreThePapers) {
  // The paper's 2-head model: 42,309 parameters (section III-B).
  for (int heads : {1, 2, 4}) {
    absl::StatusOr<proto::ModelSpec> spec = MakeModelSpec(Attention(heads));
    ASSERT_TRUE(spec.ok()) << spec.status();
    EXPECT_EQ(spec->parameter_count(), 42309) << heads;
  }
  absl::StatusOr<proto::ModelSpec> base = MakeModelSpec(Baseline());
  ASSERT_TRUE(base.ok());
  EXPECT_EQ(base->parameter_count(), 42501);
  EXPECT_LT(std::abs(42501.0 - 42309.0) / 42309.0, 0.05);
  // The default ModelConfig is the 2-head model.
  EXPECT_EQ(MakeModelSpec(proto::ModelConfig())->parameter_count(), 42309);
}

TEST(ModelSpecTest, TensorTableIsContiguousAndNamed) {
  for (const proto::ModelConfig& config : {Attention(2), Baseline()}) {
    const proto::ModelSpec spec = *MakeModelSpec(config);
    int64_t offset = 0;
    for (const proto::TensorInfo& t : spec.tensors()) {
      EXPECT_EQ(t.offset(), offset) << t.name();
      int64_t size = 1;
      for (int64_t s : t.shape()) size *= s;
      offset += size;
    }
    EXPECT_EQ(offset, spec.parameter_count());
    EXPECT_EQ(spec.tensors(spec.tensors_size() - 1).name(), "log_std");
    EXPECT_TRUE(ValidateModelSpec(spec).ok());
  }
  const proto::ModelSpec att = *MakeModelSpec(Attention(2));
  const proto::TensorInfo* key = FindTensor(att, "attention.key.weight");
  ASSERT_NE(key, nullptr);
  EXPECT_EQ(key->shape(0), 64);
  EXPECT_EQ(key->shape(1), 64);
  EXPECT_EQ(FindTensor(att, "attention.key.bias"), nullptr);  // bias-free
  const proto::TensorInfo* ego0 = FindTensor(att, "ego_embedding.0.weight");
  ASSERT_NE(ego0, nullptr);
  EXPECT_EQ(ego0->shape(0), 5);  // [in, out]
  EXPECT_EQ(ego0->shape(1), 64);
  EXPECT_NEAR(ego0->init_gain(), std::sqrt(2.0), 1e-15);
  EXPECT_EQ(FindTensor(att, "policy.out.weight")->init_gain(), 0.01);
  EXPECT_EQ(FindTensor(att, "value.out.weight")->init_gain(), 1.0);
}

TEST(ModelSpecTest, BadConfigsNameTheField) {
  proto::ModelConfig c = Attention(3);
  absl::StatusOr<proto::ModelSpec> s = MakeModelSpec(c);
  EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(s.status().message().find("model.attention_heads"), std::string::npos) << s.status();
  c = Attention(0);
  EXPECT_NE(MakeModelSpec(c).status().message().find("model.attention_heads"), std::string::npos);
  c = Attention(2);
  c.set_feature_size(0);
  EXPECT_NE(MakeModelSpec(c).status().message().find("model.feature_size"), std::string::npos);
  c = Baseline();
  c.set_mlp_hidden_size(-1);
  EXPECT_NE(MakeModelSpec(c).status().message().find("model.mlp_hidden_size"), std::string::npos);
  c = Baseline();
  c.set_head_hidden_layers(9);
  EXPECT_NE(MakeModelSpec(c).status().message().find("model.head_hidden_layers"), std::string::npos);
  c = Baseline();
  c.set_log_std_init(NAN);
  EXPECT_NE(MakeModelSpec(c).status().message().find("model.log_std_init"), std::string::npos);
  c = Baseline();
  c.set_architecture(proto::ARCH_UNSPECIFIED);
  EXPECT_NE(MakeModelSpec(c).status().message().find("model.architecture"), std::string::npos);
}

TEST(ModelSpecTest, TamperedSpecsAreRejected) {
  const proto::ModelSpec good = *MakeModelSpec(Attention(2));
  proto::ModelSpec s = good;
  s.mutable_tensors(3)->set_offset(s.tensors(3).offset() + 1);
  EXPECT_EQ(ValidateModelSpec(s).code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(ValidateModelSpec(s).message().find("ego_embedding.1.bias"), std::string::npos)
      << ValidateModelSpec(s);
  s = good;
  s.set_parameter_count(7);
  EXPECT_NE(ValidateModelSpec(s).message().find("parameter_count"), std::string::npos);
  s = good;
  s.set_attention_heads(3);
  EXPECT_NE(ValidateModelSpec(s).message().find("spec.attention_heads"), std::string::npos);
  s = good;
  s.set_observation_rows(10);
  EXPECT_EQ(ValidateModelSpec(s).code(), absl::StatusCode::kInvalidArgument);
  s = good;
  s.set_format_version(2);
  EXPECT_NE(ValidateModelSpec(s).message().find("format_version"), std::string::npos);
  EXPECT_TRUE(ValidateModelSpec(good).ok());
  // Round trip through the config.
  EXPECT_EQ(MakeModelSpec(ModelConfigFromSpec(good))->SerializeAsString(), good.SerializeAsString());
}

TEST(ModelSpecTest, FlopCounts) {
  const proto::ModelSpec att = *MakeModelSpec(Attention(2));
  // 7 rows x (5*64 + 64*64) embeddings + 16 D^2 projections + 2*7*64 attention + heads.
  const int64_t head_macs = 64 * 64 * 2 + 64 * 2 + 64 * 64 * 2 + 64;
  const int64_t macs = 7 * (5 * 64 + 64 * 64) + 16 * 64 * 64 + 2 * 7 * 64 + head_macs;
  EXPECT_EQ(ForwardFlopsPerSample(att), 2 * macs);
  EXPECT_GT(TrainFlopsPerSample(att), 2 * ForwardFlopsPerSample(att));
  EXPECT_LT(TrainFlopsPerSample(att), 3 * ForwardFlopsPerSample(att) + 1);
  const proto::ModelSpec base = *MakeModelSpec(Baseline());
  EXPECT_EQ(ForwardFlopsPerSample(base), 2 * (35 * 256 + 256 * 64 + head_macs));
  EXPECT_EQ(DescribeArchitecture(att), "ego-attention (2 heads)");
  EXPECT_EQ(DescribeArchitecture(base), "MLP baseline");
}

}  // namespace
}  // namespace avdrl::nn
