#include "common/nn/ego_attention.h"

#include <cmath>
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

constexpr int kRows = 7;

template <typename T>
struct AttSetup {
  int d, heads, batch;
  EgoAttention<T> att;
  std::vector<T> params;
  Matrix<T> e0, eo;
  std::vector<uint8_t> present;
};

// Sample b has its first b other rows absent (b = 0..6), so one batch covers 0 to 6 absent
// vehicles; with `ego_absent` every row of the last sample is absent.
template <typename T>
AttSetup<T> MakeSetup(int d, int heads, int batch, uint64_t seed, bool ego_absent = false) {
  Rng rng(seed);
  const int64_t dd = int64_t{d} * d;
  AttSetup<T> s{d, heads, batch, EgoAttention<T>(d, heads, kRows, 0, dd, 2 * dd, 3 * dd), {}, {}, {}, {}};
  s.params = RandomVector<T>(4 * dd, &rng, 0.6);
  s.e0 = RandomMatrix<T>(d, batch, &rng);
  s.eo = RandomMatrix<T>(d, (kRows - 1) * batch, &rng);
  s.present.assign(kRows * batch, 1);
  for (int b = 0; b < batch; ++b) {
    for (int j = 1; j <= b % kRows; ++j) s.present[j + kRows * b] = 0;
  }
  if (ego_absent) {
    for (int j = 0; j < kRows; ++j) s.present[j + kRows * (batch - 1)] = 0;
  }
  return s;
}

// rl-agents' EgoAttention written directly (scores masked with -1e9, softmax over all rows), in
// double, for one sample: the features (D).
Eigen::VectorXd NaiveEgoAttention(const AttSetup<double>& s, int b) {
  const int d = s.d, h_count = s.heads, dh = d / h_count;
  Eigen::Map<const Eigen::MatrixXd> wq(s.params.data(), d, d), wk(s.params.data() + d * d, d, d),
      wv(s.params.data() + 2 * d * d, d, d), wc(s.params.data() + 3 * d * d, d, d);
  Eigen::MatrixXd e(d, kRows);
  e.col(0) = s.e0.col(b);
  for (int j = 1; j < kRows; ++j) e.col(j) = s.eo.col((j - 1) * s.batch + b);
  const Eigen::MatrixXd k = wk * e, v = wv * e;
  const Eigen::VectorXd q = wq * e.col(0);
  Eigen::VectorXd out(d);
  for (int h = 0; h < h_count; ++h) {
    Eigen::VectorXd scores(kRows);
    for (int j = 0; j < kRows; ++j) {
      scores(j) = q.segment(h * dh, dh).dot(k.col(j).segment(h * dh, dh)) / std::sqrt(double(dh));
      if (!s.present[j + kRows * b]) scores(j) = -1e9;
    }
    const Eigen::VectorXd ex = (scores.array() - scores.maxCoeff()).exp();
    const Eigen::VectorXd p = ex / ex.sum();
    out.segment(h * dh, dh) = v.middleRows(h * dh, dh) * p;
  }
  return (wc * out + e.col(0)) / 2;
}

TEST(EgoAttentionTest, MatchesRlAgentsFormula) {
  for (int heads : {1, 2, 4}) {
    AttSetup<double> s = MakeSetup<double>(8, heads, 8, 21 + heads, /*ego_absent=*/true);
    EgoAttentionCache<double> cache;
    s.att.Forward(s.params.data(), s.e0, s.eo, s.present.data(), &cache);
    for (int b = 0; b < s.batch; ++b) {
      const Eigen::VectorXd ref = NaiveEgoAttention(s, b);
      for (int i = 0; i < s.d; ++i) EXPECT_NEAR(cache.features(i, b), ref(i), 1e-12) << b << " " << i;
      for (int h = 0; h < heads; ++h) {
        double sum = 0;
        for (int j = 0; j < kRows; ++j) {
          const double p = cache.p(h * kRows + j, b);
          sum += p;
          const bool all_absent = b == s.batch - 1;
          if (!s.present[j + kRows * b] && !all_absent) {
            EXPECT_EQ(p, 0.0);
          }
          if (all_absent) {
            EXPECT_EQ(p, 1.0 / kRows);
          }
        }
        EXPECT_NEAR(sum, 1.0, 1e-15);
      }
    }
  }
}

class EgoAttentionGradTest : public ::testing::TestWithParam<int> {};

// Gradients of L = sum(C .* features) with respect to all four weight matrices (keys, values,
// query, head combination) and both embedding inputs, for 0 to 6 absent vehicles in one batch
// (plus a sample with every row absent).
TEST_P(EgoAttentionGradTest, WeightsAndEmbeddings) {
  const int heads = GetParam();
  AttSetup<double> s = MakeSetup<double>(8, heads, 8, 100 + heads, /*ego_absent=*/true);
  Rng rng(9);
  const Matrix<double> c = RandomMatrix<double>(s.d, s.batch, &rng);
  EgoAttentionCache<double> cache;
  s.att.Forward(s.params.data(), s.e0, s.eo, s.present.data(), &cache);
  std::vector<double> grad(s.params.size(), 0.0);
  Matrix<double> de0, deo;
  s.att.Backward(s.params.data(), s.e0, s.eo, s.present.data(), c, &cache, grad.data(), &de0, &deo);

  auto loss = [&](const std::vector<double>& p, const Matrix<double>& e0, const Matrix<double>& eo) {
    EgoAttentionCache<double> cc;
    s.att.Forward(p.data(), e0, eo, s.present.data(), &cc);
    return (cc.features.array() * c.array()).sum();
  };
  CheckGradient("attention weights",
                [&](const std::vector<double>& p) { return loss(p, s.e0, s.eo); }, s.params, grad,
                AllIndices(static_cast<int64_t>(s.params.size())));
  std::vector<double> e0v(s.e0.data(), s.e0.data() + s.e0.size());
  std::vector<double> de0v(de0.data(), de0.data() + de0.size());
  CheckGradient("attention ego embedding",
                [&](const std::vector<double>& v) {
                  return loss(s.params, Eigen::Map<const Matrix<double>>(v.data(), s.d, s.batch), s.eo);
                },
                e0v, de0v, AllIndices(static_cast<int64_t>(e0v.size())));
  std::vector<double> eov(s.eo.data(), s.eo.data() + s.eo.size());
  std::vector<double> deov(deo.data(), deo.data() + deo.size());
  CheckGradient("attention other embeddings",
                [&](const std::vector<double>& v) {
                  return loss(s.params, s.e0,
                              Eigen::Map<const Matrix<double>>(v.data(), s.d, (kRows - 1) * s.batch));
                },
                eov, deov, AllIndices(static_cast<int64_t>(eov.size())));
  // Absent rows get exactly zero gradient (except in the all-absent sample).
  for (int b = 0; b + 1 < s.batch; ++b) {
    for (int j = 1; j < kRows; ++j) {
      if (s.present[j + kRows * b]) continue;
      EXPECT_TRUE((deo.col((j - 1) * s.batch + b).array() == 0.0).all()) << b << " " << j;
    }
  }
}

INSTANTIATE_TEST_SUITE_P(Heads, EgoAttentionGradTest, ::testing::Values(1, 2, 4));

// The softmax alone: with V = identity-like values and no combination, features depend on p only.
// Checked through the score inputs for each number of absent rows separately.
TEST(EgoAttentionGradTest, SoftmaxPerAbsentCount) {
  for (int absent = 0; absent <= 6; ++absent) {
    AttSetup<double> s = MakeSetup<double>(4, 2, 1, 300 + absent);
    for (int j = 1; j < kRows; ++j) s.present[j] = j > absent;
    Rng rng(absent);
    const Matrix<double> c = RandomMatrix<double>(s.d, 1, &rng);
    EgoAttentionCache<double> cache;
    s.att.Forward(s.params.data(), s.e0, s.eo, s.present.data(), &cache);
    std::vector<double> grad(s.params.size(), 0.0);
    Matrix<double> de0, deo;
    s.att.Backward(s.params.data(), s.e0, s.eo, s.present.data(), c, &cache, grad.data(), &de0, &deo);
    // The key weights act only through the scores, i.e. through the softmax.
    const int64_t dd = int64_t{s.d} * s.d;
    std::vector<int64_t> key_idx;
    for (int64_t i = dd; i < 2 * dd; ++i) key_idx.push_back(i);
    auto loss = [&](const std::vector<double>& p) {
      EgoAttentionCache<double> cc;
      s.att.Forward(p.data(), s.e0, s.eo, s.present.data(), &cc);
      return (cc.features.array() * c.array()).sum();
    };
    if (absent < 6) {
      CheckGradient("softmax via keys, absent " + std::to_string(absent), loss, s.params, grad, key_idx);
    } else {
      // Only the ego is present: its weight is exactly 1 whatever the scores.
      for (int64_t i : key_idx) EXPECT_EQ(grad[i], 0.0);
      EXPECT_EQ(cache.p(0, 0), 1.0);
    }
  }
}

// Changing what an absent row contains changes no output bit, in float.
TEST(EgoAttentionTest, AbsentRowsDoNotChangeAnyBit) {
  AttSetup<float> s = MakeSetup<float>(64, 2, 7, 5);
  EgoAttentionCache<float> a, b;
  s.att.Forward(s.params.data(), s.e0, s.eo, s.present.data(), &a);
  Matrix<float> eo2 = s.eo;
  Rng rng(77);
  for (int sample = 0; sample < s.batch; ++sample) {
    for (int j = 1; j < kRows; ++j) {
      if (s.present[j + kRows * sample]) continue;
      for (int i = 0; i < s.d; ++i) {
        eo2(i, (j - 1) * s.batch + sample) = static_cast<float>(rng.Uniform(-100, 100));
      }
    }
  }
  s.att.Forward(s.params.data(), s.e0, eo2, s.present.data(), &b);
  EXPECT_TRUE(testing::SameBits(a.features.data(), b.features.data(), a.features.size()));
  EXPECT_TRUE(testing::SameBits(a.p.data(), b.p.data(), a.p.size()));
  for (int sample = 0; sample < s.batch; ++sample) {
    for (int h = 0; h < 2; ++h) {
      for (int j = 0; j < kRows; ++j) {
        if (!s.present[j + kRows * sample]) {
          EXPECT_EQ(a.p(h * kRows + j, sample), 0.0f);
        }
      }
    }
  }
}

}  // namespace
}  // namespace avdrl::nn
