#include "common/nn/dense_kernel.h"

#include <cmath>
#include <cstring>
#include <vector>

#include "common/util/rng.h"
#include "gtest/gtest.h"

namespace avdrl::nn {
namespace {

std::vector<float> RandomVector(size_t n, Rng* rng) {
  std::vector<float> v(n);
  for (float& x : v) x = static_cast<float>(rng->Uniform(-1.5, 1.5));
  return v;
}

bool SameBits(float a, float b) { return std::memcmp(&a, &b, sizeof(float)) == 0; }

// Every element of the SIMD kernel equals the one-element reference chain bit for bit, for sizes
// that exercise full blocks, partial packets, scalar tail rows and every column remainder, with
// column strides larger than the rows.
TEST(DenseKernelTest, EveryElementIsTheReferenceChain) {
  Rng rng(7);
  const int outs[] = {1, 2, 5, 16, 17, 48, 64, 100, 256};
  const int ins[] = {1, 5, 35, 64};
  const int batches[] = {1, 2, 3, 4, 5, 7, 9, 64};
  const Activation acts[] = {Activation::kNone, Activation::kRelu, Activation::kTanh};
  for (int out : outs) {
    for (int in : ins) {
      const std::vector<float> w = RandomVector(static_cast<size_t>(out) * in, &rng);
      const std::vector<float> bias = RandomVector(out, &rng);
      for (int batch : batches) {
        const int64_t ldx = in + 3;
        const int64_t ldy = out + 1;
        const std::vector<float> x = RandomVector(static_cast<size_t>(ldx) * batch, &rng);
        for (Activation act : acts) {
          for (bool with_bias : {true, false}) {
            std::vector<float> y(static_cast<size_t>(ldy) * batch, -7.0f);
            const float* b = with_bias ? bias.data() : nullptr;
            DenseForward(w.data(), b, out, in, x.data(), ldx, batch, y.data(), ldy, act);
            for (int c = 0; c < batch; ++c) {
              for (int o = 0; o < out; ++o) {
                const float ref = DenseForwardElementReference(w.data(), b, out, in,
                                                               x.data() + c * ldx, o, act);
                ASSERT_TRUE(SameBits(y[c * ldy + o], ref))
                    << "out " << out << " in " << in << " batch " << batch << " col " << c
                    << " row " << o << ": " << y[c * ldy + o] << " vs " << ref;
              }
              // The padding between columns is untouched.
              EXPECT_EQ(y[c * ldy + out], -7.0f);
            }
          }
        }
      }
    }
  }
}

TEST(DenseKernelTest, MatchesDoubleReferenceClosely) {
  Rng rng(3);
  const int out = 64, in = 35, batch = 6;
  const std::vector<float> w = RandomVector(out * in, &rng);
  const std::vector<float> bias = RandomVector(out, &rng);
  const std::vector<float> x = RandomVector(in * batch, &rng);
  std::vector<double> wd(w.begin(), w.end()), bd(bias.begin(), bias.end()), xd(x.begin(), x.end());
  for (Activation act : {Activation::kNone, Activation::kRelu, Activation::kTanh}) {
    std::vector<float> y(out * batch);
    std::vector<double> yd(out * batch);
    DenseForward(w.data(), bias.data(), out, in, x.data(), in, batch, y.data(), out, act);
    DenseForward(wd.data(), bd.data(), out, in, xd.data(), in, batch, yd.data(), out, act);
    for (int k = 0; k < out * batch; ++k) EXPECT_NEAR(y[k], yd[k], 2e-5) << k;
  }
}

TEST(DenseKernelTest, ReluAndTanhValues) {
  float v[] = {-2.0f, -0.0f, 0.0f, 0.5f, 3.0f, -0.25f, 20.0f, -20.0f, 1e-5f};
  float r[9], t[9];
  std::memcpy(r, v, sizeof(v));
  std::memcpy(t, v, sizeof(v));
  ApplyActivation(Activation::kRelu, r, 9);
  ApplyActivation(Activation::kTanh, t, 9);
  for (int k = 0; k < 9; ++k) {
    EXPECT_EQ(r[k], v[k] > 0 ? v[k] : 0.0f) << k;
    EXPECT_NEAR(t[k], std::tanh(v[k]), 2e-6) << k;
    EXPECT_LE(std::abs(t[k]), 1.0f);
  }
}

}  // namespace
}  // namespace avdrl::nn
