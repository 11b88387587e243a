#include "common/nn/ego_attention.h"

#include <cmath>
#include <limits>

#include "common/nn/check.h"

namespace avdrl::nn {
namespace {

// Whether any row is present; when none is, every row takes part with weight 1/N.
bool AnyPresent(const uint8_t* present, int rows) {
  for (int j = 0; j < rows; ++j) {
    if (present[j]) return true;
  }
  return false;
}

// Backward of one sample's core: given dL/d(out) (D), writes dL/dq (D) and dL/dk_j, dL/dv_j.
template <typename T>
void AttendOneSampleBackward(int feature_size, int heads, int rows, const T* q,
                             const T* const* keys, const T* const* values, const uint8_t* present,
                             const T* p, const T* d_out, T* dq, T* const* dkeys,
                             T* const* dvalues) {
  const int dh = feature_size / heads;
  const T sqrt_dh = std::sqrt(static_cast<T>(dh));
  const bool any = AnyPresent(present, rows);
  for (int h = 0; h < heads; ++h) {
    const int base = h * dh;
    const T* ph = p + h * rows;
    // dL/dp_j: the rows' dot products advance together (independent chains, fixed order in c).
    T dp[kMaxAttentionRows];
    for (int j = 0; j < rows; ++j) dp[j] = 0;
    for (int c = 0; c < dh; ++c) {
      const T g = d_out[base + c];
      for (int j = 0; j < rows; ++j) dp[j] += g * values[j][base + c];
    }
    T dot = 0;
    for (int j = 0; j < rows; ++j) {
      const bool used = !any || present[j];
      if (!used) dp[j] = 0;  // an absent row's value may hold anything; it never counts
      const T pj = used ? ph[j] : T(0);
      for (int c = 0; c < dh; ++c) dvalues[j][base + c] = pj * d_out[base + c];
      dot += pj * dp[j];
    }
    // Softmax backward; with no row present the scores are constants and get no gradient.
    T ds[kMaxAttentionRows];
    for (int j = 0; j < rows; ++j) {
      ds[j] = (any && present[j]) ? ph[j] * (dp[j] - dot) / sqrt_dh : T(0);
    }
    for (int c = 0; c < dh; ++c) {
      T acc = 0;
      for (int j = 0; j < rows; ++j) acc += ds[j] * keys[j][base + c];
      dq[base + c] = acc;
    }
    for (int j = 0; j < rows; ++j) {
      for (int c = 0; c < dh; ++c) dkeys[j][base + c] = ds[j] * q[base + c];
    }
  }
}

}  // namespace

template <typename T>
void AttendOneSample(int feature_size, int heads, int rows, const T* q, const T* const* keys,
                     const T* const* values, const uint8_t* present, T* p, T* out) {
  const int dh = feature_size / heads;
  const T sqrt_dh = std::sqrt(static_cast<T>(dh));
  const bool any = AnyPresent(present, rows);
  for (int h = 0; h < heads; ++h) {
    const int base = h * dh;
    T* ph = p + h * rows;
    if (any) {
      // Scores: all rows' dot products advance together (independent chains, fixed order in c).
      T s[kMaxAttentionRows];
      for (int j = 0; j < rows; ++j) s[j] = 0;
      for (int c = 0; c < dh; ++c) {
        const T qc = q[base + c];
        for (int j = 0; j < rows; ++j) s[j] += qc * keys[j][base + c];
      }
      T max_score = -std::numeric_limits<T>::infinity();
      for (int j = 0; j < rows; ++j) {
        s[j] /= sqrt_dh;
        if (present[j] && s[j] > max_score) max_score = s[j];
      }
      T sum = 0;
      for (int j = 0; j < rows; ++j) {
        ph[j] = present[j] ? std::exp(s[j] - max_score) : T(0);
        sum += ph[j];
      }
      for (int j = 0; j < rows; ++j) ph[j] = present[j] ? ph[j] / sum : T(0);
    } else {
      for (int j = 0; j < rows; ++j) ph[j] = T(1) / static_cast<T>(rows);
    }
    T* oh = out + base;
    for (int c = 0; c < dh; ++c) oh[c] = 0;
    for (int j = 0; j < rows; ++j) {
      if (any && !present[j]) continue;  // absent rows never enter the sum
      const T pj = ph[j];
      const T* vj = values[j] + base;
      for (int c = 0; c < dh; ++c) oh[c] += pj * vj[c];
    }
  }
}

template <typename T>
EgoAttention<T>::EgoAttention(int feature_size, int heads, int rows, int64_t query_offset,
                              int64_t key_offset, int64_t value_offset, int64_t combine_offset)
    : feature_size_(feature_size),
      heads_(heads),
      rows_(rows),
      query_(feature_size, feature_size, Activation::kNone, query_offset, -1),
      key_(feature_size, feature_size, Activation::kNone, key_offset, -1),
      value_(feature_size, feature_size, Activation::kNone, value_offset, -1),
      combine_(feature_size, feature_size, Activation::kNone, combine_offset, -1) {
  AVDRL_CHECK(heads > 0 && feature_size % heads == 0);
  AVDRL_CHECK(rows >= 1 && rows <= kMaxAttentionRows);
}

template <typename T>
void EgoAttention<T>::Forward(const T* params, const Eigen::Ref<const Matrix<T>>& e0,
                              const Eigen::Ref<const Matrix<T>>& eo, const uint8_t* present,
                              EgoAttentionCache<T>* cache) const {
  const int d = feature_size_;
  const Eigen::Index batch = e0.cols();
  AVDRL_CHECK(e0.rows() == d && eo.rows() == d && eo.cols() == (rows_ - 1) * batch);
  EgoAttentionCache<T>& c = *cache;
  c.q.resize(d, batch);
  c.k0.resize(d, batch);
  c.v0.resize(d, batch);
  c.ko.resize(d, eo.cols());
  c.vo.resize(d, eo.cols());
  query_.Forward(params, e0, c.q);
  key_.Forward(params, e0, c.k0);
  value_.Forward(params, e0, c.v0);
  key_.Forward(params, eo, c.ko);
  value_.Forward(params, eo, c.vo);
  c.p.resize(heads_ * rows_, batch);
  c.heads.resize(d, batch);
  const T* keys[kMaxAttentionRows];
  const T* values[kMaxAttentionRows];
  for (Eigen::Index b = 0; b < batch; ++b) {
    keys[0] = c.k0.col(b).data();
    values[0] = c.v0.col(b).data();
    for (int j = 1; j < rows_; ++j) {
      keys[j] = c.ko.col((j - 1) * batch + b).data();
      values[j] = c.vo.col((j - 1) * batch + b).data();
    }
    AttendOneSample(d, heads_, rows_, c.q.col(b).data(), keys, values, present + rows_ * b,
                    c.p.col(b).data(), c.heads.col(b).data());
  }
  c.combined.resize(d, batch);
  combine_.Forward(params, c.heads, c.combined);
  c.features.resize(d, batch);
  c.features = (c.combined + e0) * T(0.5);
}

template <typename T>
void EgoAttention<T>::Backward(const T* params, const Eigen::Ref<const Matrix<T>>& e0,
                               const Eigen::Ref<const Matrix<T>>& eo, const uint8_t* present,
                               const Eigen::Ref<const Matrix<T>>& d_features,
                               EgoAttentionCache<T>* cache, T* grad, Matrix<T>* d_e0,
                               Matrix<T>* d_eo) const {
  const int d = feature_size_;
  const Eigen::Index batch = e0.cols();
  AVDRL_CHECK(d_features.rows() == d && d_features.cols() == batch);
  EgoAttentionCache<T>& c = *cache;
  c.d_combined = d_features * T(0.5);
  *d_e0 = c.d_combined;  // the residual half
  combine_.AccumulateParamGrad(c.heads, c.d_combined, grad);
  c.d_heads.resize(d, batch);
  combine_.InputGrad(params, c.d_combined, c.d_heads, /*accumulate=*/false);

  c.dq.resize(d, batch);
  c.dk0.resize(d, batch);
  c.dv0.resize(d, batch);
  c.dko.resize(d, eo.cols());
  c.dvo.resize(d, eo.cols());
  const T* keys[kMaxAttentionRows];
  const T* values[kMaxAttentionRows];
  T* dkeys[kMaxAttentionRows];
  T* dvalues[kMaxAttentionRows];
  for (Eigen::Index b = 0; b < batch; ++b) {
    keys[0] = c.k0.col(b).data();
    values[0] = c.v0.col(b).data();
    dkeys[0] = c.dk0.col(b).data();
    dvalues[0] = c.dv0.col(b).data();
    for (int j = 1; j < rows_; ++j) {
      const Eigen::Index col = (j - 1) * batch + b;
      keys[j] = c.ko.col(col).data();
      values[j] = c.vo.col(col).data();
      dkeys[j] = c.dko.col(col).data();
      dvalues[j] = c.dvo.col(col).data();
    }
    AttendOneSampleBackward(d, heads_, rows_, c.q.col(b).data(), keys, values,
                            present + rows_ * b, c.p.col(b).data(), c.d_heads.col(b).data(),
                            c.dq.col(b).data(), dkeys, dvalues);
  }
  query_.AccumulateParamGrad(e0, c.dq, grad);
  key_.AccumulateParamGrad(e0, c.dk0, grad);
  key_.AccumulateParamGrad(eo, c.dko, grad);
  value_.AccumulateParamGrad(e0, c.dv0, grad);
  value_.AccumulateParamGrad(eo, c.dvo, grad);
  query_.InputGrad(params, c.dq, *d_e0, /*accumulate=*/true);
  key_.InputGrad(params, c.dk0, *d_e0, /*accumulate=*/true);
  value_.InputGrad(params, c.dv0, *d_e0, /*accumulate=*/true);
  d_eo->resize(d, eo.cols());
  key_.InputGrad(params, c.dko, *d_eo, /*accumulate=*/false);
  value_.InputGrad(params, c.dvo, *d_eo, /*accumulate=*/true);
}

template void AttendOneSample<float>(int, int, int, const float*, const float* const*,
                                     const float* const*, const uint8_t*, float*, float*);
template void AttendOneSample<double>(int, int, int, const double*, const double* const*,
                                      const double* const*, const uint8_t*, double*, double*);
template class EgoAttention<float>;
template class EgoAttention<double>;

}  // namespace avdrl::nn
