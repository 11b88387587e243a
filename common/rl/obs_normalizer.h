// ObsNormalizer: observation normalisation (as rl-zoo's VecNormalize does for observations) that
// leaves the deployed network an ordinary one.
//
// It keeps running means and variances of the observation features, for the ego row (5 columns)
// and for the other vehicles' rows (5 columns, over present rows only), and trains the network on
// normalised inputs x_n = (x - mean) / max(std, kMinStd) (the presence column and features that do
// not vary are left as they are). The normalisation is folded into the first layer (the MLP's
// extractor.0, the ego-attention's ego_embedding.0 and others_embedding.0): with y = x_n W + b,
//
//   W' = diag(1 / s) W,   b' = b - (m / s) W          (m = mean, s = max(std, kMinStd))
//
// is the same function of the raw observation x. The run's parameters (published to actors, kept
// in checkpoints, evaluated) are always the folded W', b'; an update unfolds them with the current
// statistics, trains on normalised observations, and folds the result. The statistics are updated
// from each batch before it is trained on and the parameters are unfolded with the new statistics,
// so a change of statistics never changes the policy: only gradient steps do. Nothing outside
// training needs to know: the checkpoint's network has the architecture's usual parameters.
#ifndef AVDRL_COMMON_RL_OBS_NORMALIZER_H_
#define AVDRL_COMMON_RL_OBS_NORMALIZER_H_

#include <array>
#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "common/rl/rollout.h"
#include "proto/checkpoint.pb.h"
#include "proto/model.pb.h"

namespace avdrl::rl {

class ObsNormalizer {
 public:
  static constexpr int kRows = 7, kColumns = 5;
  // Features whose standard deviation is below this are left raw: constants such as presence, and
  // nearly constant ones such as the ego's own x (an absolute position, clipped to 1 almost always:
  // its standard deviation is 1.6e-4, and dividing by kMinStd would turn its rare unclipped values
  // into inputs of -50). The others are divided by at least kMinStd (1 m of x over the 200 m range
  // is 0.005).
  static constexpr double kConstantStd = 1e-3;
  static constexpr double kMinStd = 1e-2;
  // Folding and unfolding round the first layer to float: the behaviour policy (folded, raw
  // observations) and the trained one (unfolded, normalised) agree to about 1e-6 in probability
  // ratio, not bit for bit. Deviations of the first minibatch's ratio below this are expected.
  static constexpr double kRatioTolerance = 1e-4;

  ObsNormalizer() = default;

  // Adds n observations (n x 35, row-major) to the statistics.
  void Update(const float* obs, int64_t n);

  // Per input (35): x_n = (x - shift[i]) * scale[i].
  void InputTransform(std::array<double, kRows * kColumns>* shift,
                      std::array<double, kRows * kColumns>* scale) const;
  // Normalises n observations in place.
  void Normalize(float* obs, int64_t n) const;

  // The first layer between training (normalised inputs) and deployed (raw inputs) parameters,
  // in place on a flat parameter vector of `spec`'s layout.
  void Fold(const proto::ModelSpec& spec, std::vector<float>* params) const;
  void Unfold(const proto::ModelSpec& spec, std::vector<float>* params) const;

  proto::ObsNormalizerState ToProto() const;
  // DataLoss when the state's arrays do not have 5 finite numbers each (variances >= 0).
  static absl::Status FromProto(const proto::ObsNormalizerState& state, ObsNormalizer* out);

  int64_t ego_count() const { return ego_.count; }
  int64_t others_count() const { return others_.count; }

 private:
  struct Moments {
    int64_t count = 0;
    std::array<double, kColumns> mean{};
    std::array<double, kColumns> m2{};  // sum of squared deviations
    void Merge(int64_t n, const std::array<double, kColumns>& mean_b,
               const std::array<double, kColumns>& m2_b);
  };
  // Which moments feed input (row, column): the ego's for row 0, the others' below.
  const Moments& For(int row) const { return row == 0 ? ego_ : others_; }
  void Transform(bool fold, const proto::ModelSpec& spec, std::vector<float>* params) const;

  Moments ego_, others_;
};

// Runs `update()` (a PPO or imitation update of *params on *batch) in normalised coordinates when
// `normalizer` is not null: the statistics take in the batch, *params (folded) are unfolded with
// them, the batch's observations are normalised, update() runs, *params are folded back and the
// observations restored. Without a normalizer it just runs update(). The one place both training
// loops (avdrl-train's and the learner's) go through.
template <typename Update>
auto UpdateWithObsNormalizer(ObsNormalizer* normalizer, const proto::ModelSpec& spec,
                             RolloutBatch* batch, std::vector<float>* params, Update&& update) {
  if (normalizer == nullptr) return update();
  normalizer->Update(batch->observations.data(), batch->size());
  normalizer->Unfold(spec, params);
  std::vector<float> raw = batch->observations;
  normalizer->Normalize(batch->observations.data(), batch->size());
  auto result = update();
  normalizer->Fold(spec, params);
  batch->observations.swap(raw);
  return result;
}

}  // namespace avdrl::rl

#endif  // AVDRL_COMMON_RL_OBS_NORMALIZER_H_
