#include "common/nn/init.h"

#include <algorithm>

#include "common/nn/eigen.h"
#include "common/nn/check.h"
#include "common/nn/random.h"

namespace avdrl::nn {
namespace {

// torch.nn.init.orthogonal_ for a (rows x cols) = (out x in) weight: a (max x min) matrix of
// standard normals (filled column by column), its thin QR, Q's columns multiplied by the signs of
// R's diagonal, transposed back when rows < cols, times the gain.
Eigen::MatrixXd Orthogonal(int rows, int cols, double gain, Rng* rng) {
  const int m = std::max(rows, cols);
  const int k = std::min(rows, cols);
  Eigen::MatrixXd a(m, k);
  for (int c = 0; c < k; ++c) {
    for (int r = 0; r < m; ++r) a(r, c) = StandardNormal(rng);
  }
  Eigen::HouseholderQR<Eigen::MatrixXd> qr(a);
  Eigen::MatrixXd q = qr.householderQ() * Eigen::MatrixXd::Identity(m, k);  // (m x k)
  for (int c = 0; c < k; ++c) {
    if (qr.matrixQR()(c, c) < 0) q.col(c) *= -1.0;
  }
  if (rows < cols) q.transposeInPlace();  // (rows x cols)
  return gain * q;
}

template <typename T>
std::vector<T> Initial(const proto::ModelSpec& spec, uint64_t seed) {
  std::vector<T> params(static_cast<size_t>(spec.parameter_count()), T(0));
  Rng rng(seed);
  for (const proto::TensorInfo& t : spec.tensors()) {
    T* dst = params.data() + t.offset();
    switch (t.role()) {
      case proto::ROLE_WEIGHT: {
        AVDRL_CHECK(t.shape_size() == 2);
        const int in = static_cast<int>(t.shape(0));
        const int out = static_cast<int>(t.shape(1));
        const Eigen::MatrixXd w = Orthogonal(out, in, t.init_gain(), &rng);  // (out x in)
        // Stored (out x in) column-major = [in, out] row-major.
        for (int i = 0; i < in; ++i) {
          for (int o = 0; o < out; ++o) dst[o + static_cast<int64_t>(out) * i] = static_cast<T>(w(o, i));
        }
        break;
      }
      case proto::ROLE_LOG_STD:
        std::fill(dst, dst + t.shape(0), static_cast<T>(spec.log_std_init()));
        break;
      default:
        break;  // biases stay 0
    }
  }
  return params;
}

}  // namespace

std::vector<float> InitialParameters(const proto::ModelSpec& spec, uint64_t seed) {
  return Initial<float>(spec, seed);
}

std::vector<double> InitialParametersDouble(const proto::ModelSpec& spec, uint64_t seed) {
  return Initial<double>(spec, seed);
}

}  // namespace avdrl::nn
