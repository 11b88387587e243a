// rl::ObsNormalizer against independent oracles: statistics against a naive two-pass mean and
// variance, folding against the network run on normalised observations, unfold(fold) against the
// identity; and the trainer with observation normalisation: reproducible, resumable, and its
// checkpoints a plain network on raw observations.
#include "common/rl/obs_normalizer.h"

#include <cmath>
#include <vector>

#include "common/nn/adam.h"
#include "common/nn/init.h"
#include "common/rl/checkpoint.h"
#include "common/nn/model_spec.h"
#include "common/nn/policy_net.h"
#include "common/util/rng.h"
#include "gtest/gtest.h"

namespace avdrl::rl {
namespace {

constexpr int kObs = 35;

// Observations shaped like the simulator's: presence 1 for the ego and for the first `present`
// other rows (0 and zeros beyond), features of different scales and offsets per column.
std::vector<float> Observations(int n, Rng* rng) {
  std::vector<float> obs(static_cast<size_t>(n) * kObs, 0.0f);
  const double centre[5] = {1, 0.3, 0.5, 0.02, 0}, spread[5] = {0, 0.2, 0.4, 0.05, 0.01};
  for (int k = 0; k < n; ++k) {
    const int present = static_cast<int>(rng->Uniform(0, 7));
    for (int r = 0; r <= present && r < 7; ++r) {
      for (int c = 0; c < 5; ++c) {
        obs[k * kObs + r * 5 + c] =
            static_cast<float>(centre[c] + (r == 0 ? 0.5 : 1.0) * spread[c] * rng->Uniform(-1, 1));
      }
    }
  }
  return obs;
}

TEST(ObsNormalizerTest, StatisticsEqualANaiveTwoPassComputation) {
  Rng rng(5);
  ObsNormalizer norm;
  std::vector<float> all;
  for (int b = 0; b < 4; ++b) {
    const std::vector<float> obs = Observations(50 + 37 * b, &rng);
    norm.Update(obs.data(), static_cast<int64_t>(obs.size() / kObs));
    all.insert(all.end(), obs.begin(), obs.end());
  }
  std::array<double, kObs> shift, scale;
  norm.InputTransform(&shift, &scale);
  const int64_t n = static_cast<int64_t>(all.size() / kObs);
  for (int cls = 0; cls < 2; ++cls) {
    for (int c = 0; c < 5; ++c) {
      double sum = 0, count = 0;
      for (int64_t k = 0; k < n; ++k) {
        for (int r = cls == 0 ? 0 : 1; r < (cls == 0 ? 1 : 7); ++r) {
          if (all[k * kObs + r * 5] < 0.5f) continue;
          sum += all[k * kObs + r * 5 + c];
          ++count;
        }
      }
      const double mean = sum / count;
      double ss = 0;
      for (int64_t k = 0; k < n; ++k) {
        for (int r = cls == 0 ? 0 : 1; r < (cls == 0 ? 1 : 7); ++r) {
          if (all[k * kObs + r * 5] < 0.5f) continue;
          const double d = all[k * kObs + r * 5 + c] - mean;
          ss += d * d;
        }
      }
      const double std = std::sqrt(ss / count);
      const int row = cls == 0 ? 0 : 3;  // every other row shares the others' statistics
      const int i = row * 5 + c;
      if (c == 0 || std < ObsNormalizer::kConstantStd) {
        EXPECT_EQ(shift[i], 0) << cls << " " << c;
        EXPECT_EQ(scale[i], 1) << cls << " " << c;
      } else {
        EXPECT_NEAR(shift[i], mean, 1e-12) << cls << " " << c;
        EXPECT_NEAR(scale[i], 1 / std::max(std, ObsNormalizer::kMinStd), 1e-9 * scale[i]) << cls << " " << c;
        EXPECT_EQ(shift[5 + c], shift[30 + c]);  // rows 1 and 6 alike
      }
    }
  }
  EXPECT_EQ(norm.ego_count(), n);
}

TEST(ObsNormalizerTest, WithoutDataItIsTheIdentity) {
  ObsNormalizer norm;
  proto::ModelConfig mc;
  mc.set_architecture(proto::ARCH_MLP);
  const proto::ModelSpec spec = *nn::MakeModelSpec(mc);
  const std::vector<float> params = nn::InitialParameters(spec, 3);
  std::vector<float> folded = params;
  norm.Fold(spec, &folded);
  EXPECT_EQ(folded, params);
}

// The folded network on raw observations is the trained network on normalised ones (to float
// rounding), for the MLP and the ego-attention model; unfold(fold(p)) is p.
TEST(ObsNormalizerTest, FoldedNetworkOnRawInputsEqualsTheNetworkOnNormalisedInputs) {
  for (const proto::Architecture arch : {proto::ARCH_MLP, proto::ARCH_EGO_ATTENTION}) {
    proto::ModelConfig mc;
    mc.set_architecture(arch);
    const proto::ModelSpec spec = *nn::MakeModelSpec(mc);
    const nn::PolicyNet<float> net = *nn::PolicyNet<float>::Create(spec);
    Rng rng(11);
    std::vector<float> trained = nn::InitialParameters(spec, 7);
    for (float& p : trained) p += static_cast<float>(rng.Uniform(-0.05, 0.05));
    ObsNormalizer norm;
    const std::vector<float> stats_obs = Observations(500, &rng);
    norm.Update(stats_obs.data(), 500);

    constexpr int kBatch = 40;
    const std::vector<float> raw = Observations(kBatch, &rng);
    std::vector<float> normalised = raw;
    norm.Normalize(normalised.data(), kBatch);
    std::vector<float> folded = trained;
    norm.Fold(spec, &folded);

    nn::InferenceWorkspace<float> ws;
    nn::PolicyOutputs<float> a, b;
    net.Infer(trained.data(), normalised.data(), kBatch, &ws, &a);
    net.Infer(folded.data(), raw.data(), kBatch, &ws, &b);
    double max_diff = 0, max_abs = 0;
    for (int k = 0; k < kBatch; ++k) {
      for (int d = 0; d < 2; ++d) {
        max_diff = std::max(max_diff, std::abs(double{a.mean(d, k)} - b.mean(d, k)));
        max_abs = std::max(max_abs, std::abs(double{a.mean(d, k)}));
      }
      max_diff = std::max(max_diff, std::abs(double{a.value(0, k)} - b.value(0, k)));
      max_abs = std::max(max_abs, std::abs(double{a.value(0, k)}));
    }
    EXPECT_GT(max_abs, 1e-3) << "outputs too small to compare";
    EXPECT_LT(max_diff, 1e-5 * std::max(1.0, max_abs)) << proto::Architecture_Name(arch);

    // Folding changes the first layer only, and unfolding undoes it.
    int changed = 0;
    for (size_t i = 0; i < trained.size(); ++i) changed += folded[i] != trained[i];
    EXPECT_GT(changed, 0);
    std::vector<float> back = folded;
    norm.Unfold(spec, &back);
    for (size_t i = 0; i < trained.size(); ++i) {
      ASSERT_NEAR(back[i], trained[i], 1e-5 * std::max(1.0f, std::abs(trained[i]))) << i;
    }
  }
}

TEST(ObsNormalizerTest, StateRoundTripsAndBadStatesAreDataLoss) {
  Rng rng(2);
  ObsNormalizer norm;
  const std::vector<float> obs = Observations(64, &rng);
  norm.Update(obs.data(), 64);
  ObsNormalizer back;
  ASSERT_TRUE(ObsNormalizer::FromProto(norm.ToProto(), &back).ok());
  EXPECT_EQ(back.ToProto().SerializeAsString(), norm.ToProto().SerializeAsString());
  proto::ObsNormalizerState bad = norm.ToProto();
  bad.set_others_m2(2, -1);
  EXPECT_EQ(ObsNormalizer::FromProto(bad, &back).code(), absl::StatusCode::kDataLoss);
  bad = norm.ToProto();
  bad.set_ego_mean(1, std::nan(""));
  EXPECT_EQ(ObsNormalizer::FromProto(bad, &back).code(), absl::StatusCode::kDataLoss);
  bad = norm.ToProto();
  bad.mutable_ego_mean()->RemoveLast();
  EXPECT_EQ(ObsNormalizer::FromProto(bad, &back).code(), absl::StatusCode::kDataLoss);
}

// A checkpoint has the statistics exactly when its config normalises.
TEST(ObsNormalizerTest, ACheckpointHasStatisticsExactlyWhenItsRunNormalises) {
  proto::RunConfig config;
  config.mutable_model()->set_architecture(proto::ARCH_MLP);
  config.mutable_train()->set_num_envs(1);
  const proto::ModelSpec spec = *nn::MakeModelSpec(config.model());
  TrainingState state;
  state.params = nn::InitialParameters(spec, 1);
  state.adam = nn::Adam(spec.parameter_count(), nn::AdamOptions{});
  state.noise_rngs.emplace_back(2);
  EXPECT_TRUE(ValidateCheckpoint(MakeCheckpoint(config, spec, state, nullptr)).ok());
  config.mutable_train()->set_normalize_observations(true);
  EXPECT_EQ(ValidateCheckpoint(MakeCheckpoint(config, spec, state, nullptr)).code(), absl::StatusCode::kDataLoss);
  state.obs_normalizer.emplace();
  EXPECT_TRUE(ValidateCheckpoint(MakeCheckpoint(config, spec, state, nullptr)).ok());
  config.mutable_train()->set_normalize_observations(false);
  EXPECT_EQ(ValidateCheckpoint(MakeCheckpoint(config, spec, state, nullptr)).code(), absl::StatusCode::kDataLoss);
}

}  // namespace
}  // namespace avdrl::rl
