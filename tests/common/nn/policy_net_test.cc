#include "common/nn/policy_net.h"

#include <cmath>
#include <string>
#include <vector>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "common/util/rng.h"
#include "gtest/gtest.h"
#include "tests/common/nn/grad_check.h"
#include "tests/common/nn/test_util.h"

namespace avdrl::nn {
namespace {

using testing::AllIndices;
using testing::Cast;
using testing::CheckGradient;
using testing::RandomMatrix;
using testing::RandomObservations;
using testing::SameBits;

proto::ModelConfig Config(proto::Architecture arch, int heads) {
  proto::ModelConfig c;
  c.set_architecture(arch);
  c.set_attention_heads(heads);
  return c;
}

// The four models of the paper at full size.
std::vector<proto::ModelConfig> PaperConfigs() {
  return {Config(proto::ARCH_MLP, 0), Config(proto::ARCH_EGO_ATTENTION, 1),
          Config(proto::ARCH_EGO_ATTENTION, 2), Config(proto::ARCH_EGO_ATTENTION, 4)};
}

// Small models whose every parameter can be finite-difference checked.
std::vector<proto::ModelConfig> SmallConfigs() {
  proto::ModelConfig mlp = Config(proto::ARCH_MLP, 0);
  mlp.set_mlp_hidden_size(10);
  mlp.set_feature_size(6);
  mlp.set_head_hidden_size(5);
  proto::ModelConfig att = Config(proto::ARCH_EGO_ATTENTION, 2);
  att.set_feature_size(8);
  att.set_embedding_hidden_size(6);
  att.set_head_hidden_size(5);
  proto::ModelConfig att4 = att;
  att4.set_attention_heads(4);
  att4.set_head_hidden_layers(1);
  return {mlp, att, att4};
}

std::string Name(const proto::ModelSpec& spec) { return DescribeArchitecture(spec); }

// L = sum(Cm .* mean) + sum(Cv .* value).
struct OutputLoss {
  Matrix<double> cm, cv;
  double operator()(const PolicyOutputs<double>& out) const {
    return (out.mean.array() * cm.array()).sum() + (out.value.array() * cv.array()).sum();
  }
};

void CheckWholeModel(const proto::ModelSpec& spec, int batch, uint64_t seed, bool all_coordinates) {
  const PolicyNet<double> net = *PolicyNet<double>::Create(spec);
  Rng rng(seed);
  std::vector<double> params = InitialParametersDouble(spec, seed);
  // Random biases and a larger policy output so that no gradient is tiny by construction.
  for (const proto::TensorInfo& t : spec.tensors()) {
    if (t.role() == proto::ROLE_BIAS) {
      for (int64_t k = 0; k < t.shape(0); ++k) params[t.offset() + k] = rng.Uniform(-0.2, 0.2);
    }
  }
  for (int64_t k = 0; k < FindTensor(spec, "policy.out.weight")->shape(0) * 2; ++k) {
    params[FindTensor(spec, "policy.out.weight")->offset() + k] *= 50;
  }
  const std::vector<double> obs = Cast<double>(RandomObservations(batch, &rng));
  const OutputLoss loss{RandomMatrix<double>(kActionDim, batch, &rng),
                        RandomMatrix<double>(1, batch, &rng)};
  PolicyNetCache<double> cache;
  net.Forward(params.data(), obs.data(), batch, &cache);
  std::vector<double> grad(params.size(), 0.0);
  net.Backward(params.data(), loss.cm, loss.cv, &cache, grad.data());
  auto f = [&](const std::vector<double>& p) {
    PolicyNetCache<double> c;
    net.Forward(p.data(), obs.data(), batch, &c);
    return loss(c.outputs);
  };
  std::vector<int64_t> idx;
  if (all_coordinates) {
    idx = AllIndices(net.log_std_offset());  // log_std's gradient comes from the loss, not Backward
  } else {
    // Up to 6 coordinates of every tensor, spread over it.
    for (const proto::TensorInfo& t : spec.tensors()) {
      if (t.role() == proto::ROLE_LOG_STD) continue;
      int64_t size = 1;
      for (int64_t s : t.shape()) size *= s;
      for (int k = 0; k < 6; ++k) idx.push_back(t.offset() + (size * k) / 6 + (k * 7919) % std::max<int64_t>(1, size / 6));
    }
  }
  SCOPED_TRACE(Name(spec));
  CheckGradient("whole model " + Name(spec), f, params, grad, idx);
  for (int64_t k = net.log_std_offset(); k < net.num_params(); ++k) EXPECT_EQ(grad[k], 0.0);

  // Every tensor gets some gradient.
  for (const proto::TensorInfo& t : spec.tensors()) {
    if (t.role() == proto::ROLE_LOG_STD) continue;
    int64_t size = 1;
    for (int64_t s : t.shape()) size *= s;
    double norm = 0;
    for (int64_t k = 0; k < size; ++k) norm += std::abs(grad[t.offset() + k]);
    EXPECT_GT(norm, 0.0) << t.name();
  }
}

TEST(PolicyNetGradTest, SmallModelsEveryParameter) {
  for (const proto::ModelConfig& config : SmallConfigs()) {
    CheckWholeModel(*MakeModelSpec(config), 7, 1234, /*all_coordinates=*/true);
  }
}

TEST(PolicyNetGradTest, PaperModelsEveryTensor) {
  for (const proto::ModelConfig& config : PaperConfigs()) {
    CheckWholeModel(*MakeModelSpec(config), 3, 99, /*all_coordinates=*/false);
  }
}

// The float backward agrees with the double one (same formulas, float rounding).
TEST(PolicyNetGradTest, FloatGradientMatchesDouble) {
  for (const proto::ModelConfig& config : PaperConfigs()) {
    const proto::ModelSpec spec = *MakeModelSpec(config);
    const PolicyNet<float> netf = *PolicyNet<float>::Create(spec);
    const PolicyNet<double> netd = *PolicyNet<double>::Create(spec);
    Rng rng(4);
    const std::vector<float> pf = InitialParameters(spec, 8);
    const std::vector<double> pd = Cast<double>(pf);
    const int batch = 16;
    const std::vector<float> obs = RandomObservations(batch, &rng);
    const std::vector<double> obsd = Cast<double>(obs);
    const Matrix<double> cm = RandomMatrix<double>(kActionDim, batch, &rng) * 100.0;
    const Matrix<double> cv = RandomMatrix<double>(1, batch, &rng);
    PolicyNetCache<float> cf;
    PolicyNetCache<double> cd;
    netf.Forward(pf.data(), obs.data(), batch, &cf);
    netd.Forward(pd.data(), obsd.data(), batch, &cd);
    EXPECT_LT((cf.outputs.mean.cast<double>() - cd.outputs.mean).cwiseAbs().maxCoeff(), 1e-5);
    EXPECT_LT((cf.outputs.value.cast<double>() - cd.outputs.value).cwiseAbs().maxCoeff(), 1e-4);
    std::vector<float> gf(pf.size(), 0.0f);
    std::vector<double> gd(pd.size(), 0.0);
    netf.Backward(pf.data(), cm.cast<float>(), cv.cast<float>(), &cf, gf.data());
    netd.Backward(pd.data(), cm, cv, &cd, gd.data());
    double diff = 0, norm = 0;
    for (size_t k = 0; k < gd.size(); ++k) {
      diff += (gf[k] - gd[k]) * (gf[k] - gd[k]);
      norm += gd[k] * gd[k];
    }
    EXPECT_LT(std::sqrt(diff / norm), 1e-4) << Name(spec);
  }
}

struct ForwardResult {
  std::vector<float> mean, value, attention, log_std;
};

ForwardResult Collect(const PolicyOutputs<float>& out) {
  return {std::vector<float>(out.mean.data(), out.mean.data() + out.mean.size()),
          std::vector<float>(out.value.data(), out.value.data() + out.value.size()),
          std::vector<float>(out.attention.data(), out.attention.data() + out.attention.size()),
          std::vector<float>(out.log_std.data(), out.log_std.data() + out.log_std.size())};
}

void ExpectSameBits(const ForwardResult& a, const ForwardResult& b, const std::string& what) {
  ASSERT_EQ(a.mean.size(), b.mean.size()) << what;
  ASSERT_EQ(a.attention.size(), b.attention.size()) << what;
  EXPECT_TRUE(SameBits(a.mean.data(), b.mean.data(), a.mean.size())) << what << " mean";
  EXPECT_TRUE(SameBits(a.value.data(), b.value.data(), a.value.size())) << what << " value";
  EXPECT_TRUE(SameBits(a.attention.data(), b.attention.data(), a.attention.size()))
      << what << " attention";
  EXPECT_TRUE(SameBits(a.log_std.data(), b.log_std.data(), a.log_std.size())) << what << " log_std";
}

// Inference forward == training forward, and batched == one sample at a time, bit for bit, for
// batch sizes across the inference chunk boundary.
TEST(PolicyNetTest, InferenceEqualsTrainingAndBatchedEqualsPerSample) {
  for (const proto::ModelConfig& config : PaperConfigs()) {
    const proto::ModelSpec spec = *MakeModelSpec(config);
    const PolicyNet<float> net = *PolicyNet<float>::Create(spec);
    std::vector<float> params = InitialParameters(spec, 17);
    Rng rng(3);
    for (float& p : params) p += static_cast<float>(rng.Uniform(-0.05, 0.05));  // non-zero biases
    for (int batch : {1, 5, 64, 130}) {
      const std::vector<float> obs = RandomObservations(batch, &rng);
      InferenceWorkspace<float> ws;
      PolicyOutputs<float> inferred;
      net.Infer(params.data(), obs.data(), batch, &ws, &inferred);
      PolicyNetCache<float> cache;
      net.Forward(params.data(), obs.data(), batch, &cache);
      const std::string what = Name(spec) + " batch " + std::to_string(batch);
      ExpectSameBits(Collect(inferred), Collect(cache.outputs), what + " infer vs forward");
      ASSERT_EQ(inferred.attention.rows(), net.attention_heads() * kObservationRows);
      for (int b = 0; b < batch; ++b) {
        PolicyOutputs<float> one;
        net.Infer(params.data(), obs.data() + b * kObservationSize, 1, &ws, &one);
        PolicyNetCache<float> one_cache;
        net.Forward(params.data(), obs.data() + b * kObservationSize, 1, &one_cache);
        ForwardResult batched = Collect(inferred);
        ForwardResult single = Collect(one);
        const int a = net.attention_heads() * kObservationRows;
        ForwardResult slice{
            {batched.mean.begin() + 2 * b, batched.mean.begin() + 2 * b + 2},
            {batched.value.begin() + b, batched.value.begin() + b + 1},
            {batched.attention.begin() + a * b, batched.attention.begin() + a * (b + 1)},
            batched.log_std};
        ExpectSameBits(slice, single, what + " sample " + std::to_string(b));
        ExpectSameBits(single, Collect(one_cache.outputs), what + " single forward");
      }
    }
  }
}

// Changing anything in an absent row (presence < 0.5) changes no output bit, and the row's
// attention weight is exactly 0, in every head.
TEST(PolicyNetTest, AbsentRowsAreMaskedExactly) {
  for (int heads : {1, 2, 4}) {
    const proto::ModelSpec spec = *MakeModelSpec(Config(proto::ARCH_EGO_ATTENTION, heads));
    const PolicyNet<float> net = *PolicyNet<float>::Create(spec);
    const std::vector<float> params = InitialParameters(spec, 5);
    Rng rng(heads);
    const int batch = 40;
    std::vector<float> obs = RandomObservations(batch, &rng);
    std::vector<float> garbage = obs;
    int absent_rows = 0;
    for (int b = 0; b < batch; ++b) {
      for (int j = 1; j < kObservationRows; ++j) {
        float* row = garbage.data() + b * kObservationSize + j * kObservationColumns;
        if (row[0] >= kPresenceThreshold) continue;
        ++absent_rows;
        row[0] = static_cast<float>(rng.Uniform(-3.0, 0.4999));
        for (int k = 1; k < kObservationColumns; ++k) row[k] = static_cast<float>(rng.Uniform(-50, 50));
      }
    }
    ASSERT_GT(absent_rows, 50);
    InferenceWorkspace<float> ws;
    PolicyOutputs<float> a, b;
    net.Infer(params.data(), obs.data(), batch, &ws, &a);
    net.Infer(params.data(), garbage.data(), batch, &ws, &b);
    ExpectSameBits(Collect(a), Collect(b), "garbage in absent rows");
    PolicyNetCache<float> cache;
    net.Forward(params.data(), garbage.data(), batch, &cache);
    ExpectSameBits(Collect(a), Collect(cache.outputs), "training forward with garbage");
    for (int s = 0; s < batch; ++s) {
      for (int j = 0; j < kObservationRows; ++j) {
        const bool present = obs[s * kObservationSize + j * kObservationColumns] >= kPresenceThreshold;
        for (int h = 0; h < heads; ++h) {
          const float w = a.attention(h * kObservationRows + j, s);
          if (!present) {
            EXPECT_EQ(w, 0.0f);
          } else {
            EXPECT_GT(w, 0.0f);
          }
        }
      }
    }
  }
}

TEST(PolicyNetTest, InitIsOrthogonalWithTheTableGains) {
  for (const proto::ModelConfig& config : PaperConfigs()) {
    const proto::ModelSpec spec = *MakeModelSpec(config);
    const std::vector<double> p = InitialParametersDouble(spec, 42);
    for (const proto::TensorInfo& t : spec.tensors()) {
      if (t.role() == proto::ROLE_WEIGHT) {
        const int in = static_cast<int>(t.shape(0)), out = static_cast<int>(t.shape(1));
        Eigen::Map<const Eigen::MatrixXd> w(p.data() + t.offset(), out, in);  // (out x in)
        const double g2 = t.init_gain() * t.init_gain();
        const Eigen::MatrixXd gram = out >= in ? Eigen::MatrixXd(w.transpose() * w)
                                               : Eigen::MatrixXd(w * w.transpose());
        EXPECT_LT((gram / g2 - Eigen::MatrixXd::Identity(gram.rows(), gram.cols())).cwiseAbs().maxCoeff(),
                  1e-12)
            << t.name();
      } else {
        const double expected = t.role() == proto::ROLE_LOG_STD ? spec.log_std_init() : 0.0;
        for (int64_t k = 0; k < t.shape(0); ++k) EXPECT_EQ(p[t.offset() + k], expected) << t.name();
      }
    }
    // Deterministic from the seed; float is the rounded double.
    EXPECT_EQ(InitialParameters(spec, 42), InitialParameters(spec, 42));
    EXPECT_NE(InitialParameters(spec, 42), InitialParameters(spec, 43));
    const std::vector<float> pf = InitialParameters(spec, 42);
    for (size_t k = 0; k < p.size(); ++k) ASSERT_EQ(pf[k], static_cast<float>(p[k]));
  }
}

TEST(PolicyNetTest, InitialPolicyIsNearZeroMean) {
  const proto::ModelSpec spec = *MakeModelSpec(Config(proto::ARCH_EGO_ATTENTION, 2));
  const PolicyNet<float> net = *PolicyNet<float>::Create(spec);
  const std::vector<float> params = InitialParameters(spec, 0);
  Rng rng(1);
  const std::vector<float> obs = RandomObservations(32, &rng);
  InferenceWorkspace<float> ws;
  PolicyOutputs<float> out;
  net.Infer(params.data(), obs.data(), 32, &ws, &out);
  EXPECT_LT(out.mean.cwiseAbs().maxCoeff(), 0.2f);  // policy output gain 0.01
  EXPECT_EQ(out.log_std(0), 0.0f);
  EXPECT_EQ(out.log_std(1), 0.0f);
  EXPECT_GT(out.value.cwiseAbs().maxCoeff(), 0.0f);
}

TEST(PolicyNetTest, CreateRejectsBadSpecs) {
  proto::ModelSpec spec = *MakeModelSpec(Config(proto::ARCH_EGO_ATTENTION, 2));
  spec.mutable_tensors(0)->set_name("nonsense");
  absl::StatusOr<PolicyNet<float>> net = PolicyNet<float>::Create(spec);
  EXPECT_EQ(net.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(net.status().message().find("nonsense"), std::string::npos) << net.status();
}

}  // namespace
}  // namespace avdrl::nn
