#include "common/nn/layers.h"

#include <vector>

#include "common/util/rng.h"
#include "gtest/gtest.h"
#include "tests/common/nn/grad_check.h"
#include "tests/common/nn/test_util.h"

namespace avdrl::nn {
namespace {

using testing::AllIndices;
using testing::CheckGradient;
using testing::RandomMatrix;
using testing::RandomVector;
using Mat = Matrix<double>;

// L = sum(C .* f(x)) for a fixed random C: every output element gets a different weight.
double Weighted(const Mat& y, const Mat& c) { return (y.array() * c.array()).sum(); }

class DenseGradTest : public ::testing::TestWithParam<Activation> {};

TEST_P(DenseGradTest, ParametersAndInput) {
  const Activation act = GetParam();
  Rng rng(11);
  const int in = 5, out = 7, batch = 4;
  for (bool bias : {true, false}) {
    const int64_t offset = 3;  // the layer sits inside a larger vector
    const Dense<double> layer(in, out, act, offset, bias ? offset + in * out : -1);
    const int64_t n = offset + layer.num_params() + 2;
    std::vector<double> params = RandomVector<double>(n, &rng);
    const Mat x = RandomMatrix<double>(in, batch, &rng, 2.0);
    const Mat c = RandomMatrix<double>(out, batch, &rng);

    Mat y(out, batch);
    layer.Forward(params.data(), x, y);
    Mat dz = c;
    layer.ActivationBackward(y, dz);
    std::vector<double> grad(n, 0.0);
    layer.AccumulateParamGrad(x, dz, grad.data());
    Mat dx(in, batch);
    layer.InputGrad(params.data(), dz, dx, /*accumulate=*/false);

    auto loss_of_params = [&](const std::vector<double>& p) {
      Mat yy(out, batch);
      layer.Forward(p.data(), x, yy);
      return Weighted(yy, c);
    };
    std::vector<int64_t> idx;
    for (int64_t i = offset; i < offset + layer.num_params(); ++i) idx.push_back(i);
    CheckGradient("dense params", loss_of_params, params, grad, idx);
    // Untouched coordinates get no gradient.
    EXPECT_EQ(grad[0], 0.0);
    EXPECT_EQ(grad[n - 1], 0.0);

    std::vector<double> xv(x.data(), x.data() + x.size());
    std::vector<double> dxv(dx.data(), dx.data() + dx.size());
    auto loss_of_x = [&](const std::vector<double>& xs) {
      Mat yy(out, batch);
      layer.Forward(params.data(), Eigen::Map<const Mat>(xs.data(), in, batch), yy);
      return Weighted(yy, c);
    };
    CheckGradient("dense input", loss_of_x, xv, dxv, AllIndices(static_cast<int64_t>(xv.size())));

    // Accumulating input gradients adds.
    Mat dx2 = Mat::Ones(in, batch);
    layer.InputGrad(params.data(), dz, dx2, /*accumulate=*/true);
    EXPECT_TRUE(dx2.isApprox((dx.array() + 1.0).matrix()));
  }
}

INSTANTIATE_TEST_SUITE_P(Activations, DenseGradTest,
                         ::testing::Values(Activation::kNone, Activation::kRelu, Activation::kTanh));

TEST(MlpGradTest, ThreeLayers) {
  Rng rng(5);
  const int batch = 3;
  std::vector<Dense<double>> layers;
  layers.emplace_back(6, 8, Activation::kTanh, 0, 48);
  layers.emplace_back(8, 5, Activation::kRelu, 56, 96);
  layers.emplace_back(5, 2, Activation::kNone, 101, 111);
  const Mlp<double> mlp(layers);
  const int64_t n = 113;
  std::vector<double> params = RandomVector<double>(n, &rng);
  const Mat x = RandomMatrix<double>(6, batch, &rng, 2.0);
  const Mat c = RandomMatrix<double>(2, batch, &rng);
  MlpCache<double> cache;
  mlp.Forward(params.data(), x, &cache);
  std::vector<double> grad(n, 0.0);
  Mat dx;
  mlp.Backward(params.data(), x, c, &cache, grad.data(), &dx);
  auto loss = [&](const std::vector<double>& p) {
    MlpCache<double> cc;
    mlp.Forward(p.data(), x, &cc);
    return Weighted(cc.outputs.back(), c);
  };
  CheckGradient("mlp params", loss, params, grad, AllIndices(n));
  std::vector<double> xv(x.data(), x.data() + x.size());
  std::vector<double> dxv(dx.data(), dx.data() + dx.size());
  auto loss_x = [&](const std::vector<double>& xs) {
    MlpCache<double> cc;
    mlp.Forward(params.data(), Eigen::Map<const Mat>(xs.data(), 6, batch), &cc);
    return Weighted(cc.outputs.back(), c);
  };
  CheckGradient("mlp input", loss_x, xv, dxv, AllIndices(static_cast<int64_t>(xv.size())));
}

// Activation backward alone, elementwise: d relu = 1 above 0, d tanh = 1 - tanh^2.
TEST(ActivationGradTest, ReluAndTanh) {
  Rng rng(2);
  for (Activation act : {Activation::kRelu, Activation::kTanh}) {
    const Dense<double> layer(1, 1, act, 0, -1);
    std::vector<double> xs = RandomVector<double>(20, &rng, 3.0);
    std::vector<double> analytic(xs.size());
    for (size_t k = 0; k < xs.size(); ++k) {
      std::vector<double> w = {1.0};
      Mat x(1, 1), y(1, 1), d(1, 1);
      x(0, 0) = xs[k];
      layer.Forward(w.data(), x, y);
      d(0, 0) = 1.0;
      layer.ActivationBackward(y, d);
      analytic[k] = d(0, 0);
    }
    // f(xs) = sum act(xs): its gradient is act'(x_k).
    auto f = [&](const std::vector<double>& v) {
      std::vector<double> w = {1.0};
      double s = 0;
      for (double xv : v) {
        Mat x(1, 1), y(1, 1);
        x(0, 0) = xv;
        layer.Forward(w.data(), x, y);
        s += y(0, 0);
      }
      return s;
    };
    CheckGradient(act == Activation::kRelu ? "relu" : "tanh", f, xs, analytic,
                  AllIndices(static_cast<int64_t>(xs.size())));
  }
}

}  // namespace
}  // namespace avdrl::nn

namespace avdrl::nn {
namespace {

// The two embedding MLPs of the ego-attention model at their real sizes (5 -> 64 -> 64, ReLU after
// both layers): the ego one on B rows, the shared one on the 6 B other rows.
TEST(MlpGradTest, EmbeddingMlps) {
  for (int rows_per_sample : {1, 6}) {
    Rng rng(40 + rows_per_sample);
    const int batch = 3 * rows_per_sample;
    std::vector<Dense<double>> layers;
    layers.emplace_back(5, 64, Activation::kRelu, 0, 320);
    layers.emplace_back(64, 64, Activation::kRelu, 384, 4480);
    const Mlp<double> mlp(layers);
    const int64_t n = 4544;
    std::vector<double> params = RandomVector<double>(n, &rng, 0.4);
    const Mat x = RandomMatrix<double>(5, batch, &rng);
    const Mat c = RandomMatrix<double>(64, batch, &rng);
    MlpCache<double> cache;
    mlp.Forward(params.data(), x, &cache);
    std::vector<double> grad(n, 0.0);
    Mat dx;
    mlp.Backward(params.data(), x, c, &cache, grad.data(), &dx);
    auto loss = [&](const std::vector<double>& p) {
      MlpCache<double> cc;
      mlp.Forward(p.data(), x, &cc);
      return Weighted(cc.outputs.back(), c);
    };
    CheckGradient(rows_per_sample == 1 ? "ego embedding" : "others embedding", loss, params, grad,
                  AllIndices(n));
    std::vector<double> xv(x.data(), x.data() + x.size());
    std::vector<double> dxv(dx.data(), dx.data() + dx.size());
    auto loss_x = [&](const std::vector<double>& xs) {
      MlpCache<double> cc;
      mlp.Forward(params.data(), Eigen::Map<const Mat>(xs.data(), 5, batch), &cc);
      return Weighted(cc.outputs.back(), c);
    };
    CheckGradient("embedding input", loss_x, xv, dxv, AllIndices(static_cast<int64_t>(xv.size())));
  }
}

}  // namespace
}  // namespace avdrl::nn
