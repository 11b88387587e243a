#include "common/rl/obs_normalizer.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/nn/architecture.h"

namespace avdrl::rl {

namespace {

constexpr int kPresenceColumn = 0;
constexpr float kPresenceThreshold = 0.5f;

// The layers of an architecture that read the observation (common/nn/architecture.h).
std::vector<nn::ObservationLayer> ObservationLayers(const proto::ModelSpec& spec) {
  const nn::Architecture* arch = nn::FindArchitecture(spec.architecture());
  return arch == nullptr ? std::vector<nn::ObservationLayer>{} : arch->observation_layers(spec);
}

const proto::TensorInfo* FindTensor(const proto::ModelSpec& spec, const std::string& name) {
  for (const proto::TensorInfo& t : spec.tensors()) {
    if (t.name() == name) return &t;
  }
  return nullptr;
}

}  // namespace

void ObsNormalizer::Moments::Merge(int64_t n, const std::array<double, kColumns>& mean_b,
                                   const std::array<double, kColumns>& m2_b) {
  if (n == 0) return;
  const double na = static_cast<double>(count), nb = static_cast<double>(n), nt = na + nb;
  for (int c = 0; c < kColumns; ++c) {
    const double delta = mean_b[c] - mean[c];
    mean[c] += delta * nb / nt;
    m2[c] += m2_b[c] + delta * delta * na * nb / nt;
  }
  count += n;
}

void ObsNormalizer::Update(const float* obs, int64_t n) {
  // Two passes per batch (mean, then squared deviations), merged into the running moments with
  // Chan et al.'s parallel formula: exact enough in double for any run length.
  for (int cls = 0; cls < 2; ++cls) {
    int64_t count = 0;
    std::array<double, kColumns> mean{}, m2{};
    auto rows = [&](auto&& visit) {
      for (int64_t k = 0; k < n; ++k) {
        const float* o = obs + k * kRows * kColumns;
        for (int r = cls == 0 ? 0 : 1; r < (cls == 0 ? 1 : kRows); ++r) {
          const float* row = o + r * kColumns;
          if (cls == 1 && !(row[kPresenceColumn] >= kPresenceThreshold)) continue;
          visit(row);
        }
      }
    };
    rows([&](const float* row) {
      ++count;
      for (int c = 0; c < kColumns; ++c) mean[c] += row[c];
    });
    if (count == 0) continue;
    for (int c = 0; c < kColumns; ++c) mean[c] /= static_cast<double>(count);
    rows([&](const float* row) {
      for (int c = 0; c < kColumns; ++c) {
        const double d = row[c] - mean[c];
        m2[c] += d * d;
      }
    });
    (cls == 0 ? ego_ : others_).Merge(count, mean, m2);
  }
}

void ObsNormalizer::InputTransform(std::array<double, kRows * kColumns>* shift,
                                   std::array<double, kRows * kColumns>* scale) const {
  for (int r = 0; r < kRows; ++r) {
    const Moments& m = For(r);
    for (int c = 0; c < kColumns; ++c) {
      const int i = r * kColumns + c;
      (*shift)[i] = 0;
      (*scale)[i] = 1;
      if (c == kPresenceColumn || m.count < 2) continue;
      const double std = std::sqrt(m.m2[c] / static_cast<double>(m.count));
      if (!(std >= kConstantStd)) continue;
      (*shift)[i] = m.mean[c];
      (*scale)[i] = 1.0 / std::max(std, kMinStd);
    }
  }
}

void ObsNormalizer::Normalize(float* obs, int64_t n) const {
  std::array<double, kRows * kColumns> shift, scale;
  InputTransform(&shift, &scale);
  for (int64_t k = 0; k < n; ++k) {
    float* o = obs + k * kRows * kColumns;
    for (int i = 0; i < kRows * kColumns; ++i) {
      o[i] = static_cast<float>((static_cast<double>(o[i]) - shift[i]) * scale[i]);
    }
  }
}

void ObsNormalizer::Transform(bool fold, const proto::ModelSpec& spec, std::vector<float>* params) const {
  std::array<double, kRows * kColumns> shift, scale;
  InputTransform(&shift, &scale);
  for (const nn::ObservationLayer& layer : ObservationLayers(spec)) {
    const proto::TensorInfo* w = FindTensor(spec, layer.prefix + ".weight");
    const proto::TensorInfo* b = FindTensor(spec, layer.prefix + ".bias");
    if (w == nullptr || b == nullptr || w->shape_size() != 2) continue;  // not a spec MakeModelSpec built
    const int64_t in = w->shape(0), out = w->shape(1);
    float* wp = params->data() + w->offset();
    float* bp = params->data() + b->offset();
    auto input = [&](int64_t i) {
      return layer.all_rows ? static_cast<int>(i) : layer.first_row * kColumns + static_cast<int>(i);
    };
    for (int64_t j = 0; j < out; ++j) {
      // b' = b - sum_i shift_i W'_ij (fold), b = b' + sum_i shift_i W'_ij (unfold): W' is the
      // folded weight either way.
      double sum = 0;
      for (int64_t i = 0; i < in; ++i) {
        const int k = input(i);
        const double folded = fold ? static_cast<double>(wp[i * out + j]) * scale[k]
                                   : static_cast<double>(wp[i * out + j]);
        sum += shift[k] * folded;
      }
      bp[j] = static_cast<float>(static_cast<double>(bp[j]) + (fold ? -sum : sum));
    }
    for (int64_t i = 0; i < in; ++i) {
      const double s = scale[input(i)];
      for (int64_t j = 0; j < out; ++j) {
        const double v = static_cast<double>(wp[i * out + j]);
        wp[i * out + j] = static_cast<float>(fold ? v * s : v / s);
      }
    }
  }
}

void ObsNormalizer::Fold(const proto::ModelSpec& spec, std::vector<float>* params) const {
  Transform(true, spec, params);
}

void ObsNormalizer::Unfold(const proto::ModelSpec& spec, std::vector<float>* params) const {
  Transform(false, spec, params);
}

proto::ObsNormalizerState ObsNormalizer::ToProto() const {
  proto::ObsNormalizerState s;
  s.set_ego_count(ego_.count);
  s.set_others_count(others_.count);
  for (int c = 0; c < kColumns; ++c) {
    s.add_ego_mean(ego_.mean[c]);
    s.add_ego_m2(ego_.m2[c]);
    s.add_others_mean(others_.mean[c]);
    s.add_others_m2(others_.m2[c]);
  }
  return s;
}

absl::Status ObsNormalizer::FromProto(const proto::ObsNormalizerState& s, ObsNormalizer* out) {
  ObsNormalizer n;
  auto load = [&](const char* name, int64_t count, const auto& mean, const auto& m2,
                  Moments* m) -> absl::Status {
    if (count < 0 || mean.size() != kColumns || m2.size() != kColumns) {
      return absl::DataLossError(absl::StrCat("obs_normalizer: ", name, " needs a count >= 0 and ",
                                              kColumns, " means and m2s"));
    }
    m->count = count;
    for (int c = 0; c < kColumns; ++c) {
      if (!std::isfinite(mean[c]) || !std::isfinite(m2[c]) || m2[c] < 0) {
        return absl::DataLossError(absl::StrCat("obs_normalizer: ", name, " column ", c,
                                                " is not finite (or its m2 is negative)"));
      }
      m->mean[c] = mean[c];
      m->m2[c] = m2[c];
    }
    return absl::OkStatus();
  };
  if (absl::Status st = load("ego", s.ego_count(), s.ego_mean(), s.ego_m2(), &n.ego_); !st.ok()) return st;
  if (absl::Status st = load("others", s.others_count(), s.others_mean(), s.others_m2(), &n.others_);
      !st.ok()) {
    return st;
  }
  *out = n;
  return absl::OkStatus();
}

}  // namespace avdrl::rl
