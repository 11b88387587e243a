// TS-ICD on simulated structural vector-autoregressive series against the d-separation oracle of
// the same process, plus the invariants of the time-series PAG.
#include "common/causal/ts_icd.h"

#include <random>
#include <string>
#include <vector>

#include "gtest/gtest.h"
#include "common/causal/causal_command.h"
#include "common/causal/correlation.h"
#include "common/causal/dsep_oracle.h"
#include "common/causal/pag_format.h"

namespace avdrl::causal {
namespace {

// The process (3 observed series X0, X1, X2 and a latent series L, all noises N(0, 1)):
//   X0(t) = 0.5 X0(t-1) + 0.8 L(t) + e
//   X1(t) = 0.8 X0(t) + e
//   X2(t) = 0.8 X1(t-1) + 0.8 L(t) + e
//   L(t)  = e
// Every dependence the oracle keeps is strong enough to be seen in 20000 steps; with weak long
// paths (say an extra X1 autoregression of 0.3) finite-sample TS-ICD drops edges the oracle keeps,
// in causality-lab exactly as here.
constexpr int kVars = 3;
constexpr int kWindow = 3;
constexpr int kHistorySlices = 12;  // slices older than the window, latent to the learner
constexpr std::uint64_t kSeed = 99;

struct Coefficients {
  double x0_ar = 0.5, l_to_x0 = 0.8, x0_to_x1 = 0.8, x1_to_x2 = 0.8, l_to_x2 = 0.8;
};

// The unrolled DAG: observed window nodes get the learner's ids lag * kVars + v; older slices and
// the latent series come after them.
Dag ProcessDag() {
  const int slices = kWindow + kHistorySlices;
  auto x = [](int lag, int v) {
    return lag < kWindow ? lag * kVars + v : kWindow * kVars + (lag - kWindow) * kVars + v;
  };
  const int latent_base = slices * kVars;
  auto l = [&](int lag) { return latent_base + lag; };
  std::vector<std::pair<int, int>> edges;
  for (int lag = 0; lag < slices; ++lag) {
    edges.push_back({l(lag), x(lag, 0)});
    edges.push_back({l(lag), x(lag, 2)});
    edges.push_back({x(lag, 0), x(lag, 1)});
    if (lag + 1 < slices) {
      edges.push_back({x(lag + 1, 0), x(lag, 0)});
      edges.push_back({x(lag + 1, 1), x(lag, 2)});
    }
  }
  return Dag(latent_base + slices, edges);
}

Eigen::MatrixXd SimulateSeries(int steps, std::uint64_t seed) {
  const Coefficients c;
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> normal(0.0, 1.0);
  constexpr int kBurnIn = 100;
  Eigen::MatrixXd x = Eigen::MatrixXd::Zero(steps + kBurnIn, kVars);
  for (int t = 1; t < steps + kBurnIn; ++t) {
    const double latent = normal(rng);
    x(t, 0) = c.x0_ar * x(t - 1, 0) + c.l_to_x0 * latent + normal(rng);
    x(t, 1) = c.x0_to_x1 * x(t, 0) + normal(rng);
    x(t, 2) = c.x1_to_x2 * x(t - 1, 1) + c.l_to_x2 * latent + normal(rng);
  }
  return x.bottomRows(steps);
}

const std::vector<std::string>& Names() {
  static const auto* names = new std::vector<std::string>(TemporalNodeNames({"X0", "X1", "X2"}, kWindow));
  return *names;
}

bool HasEdge(const std::vector<std::string>& lines, const std::string& edge) {
  return std::find(lines.begin(), lines.end(), edge) != lines.end();
}

TEST(CausalTsIcdTest, NodeNamesArePresentFirst) {
  EXPECT_EQ(Names(), (std::vector<std::string>{"X0_t", "X1_t", "X2_t", "X0_t-1", "X1_t-1",
                                               "X2_t-1", "X0_t-2", "X1_t-2", "X2_t-2"}));
}

TEST(CausalTsIcdTest, OraclePagShowsTheProcess) {
  DSeparationOracle oracle(ProcessDag());
  absl::StatusOr<IcdResult> result = RunTsIcd(kVars, kWindow, &oracle);
  ASSERT_TRUE(result.ok()) << result.status();
  const std::vector<std::string> edges = PagEdgeLines(result->pag, Names());
  EXPECT_TRUE(HasEdge(edges, "X0_t --> X1_t")) << PagToText(result->pag, Names());
  EXPECT_TRUE(HasEdge(edges, "X0_t <-> X2_t")) << PagToText(result->pag, Names());
  EXPECT_TRUE(HasEdge(edges, "X0_t <-- X0_t-1")) << PagToText(result->pag, Names());
  EXPECT_TRUE(HasEdge(edges, "X2_t <-- X1_t-1")) << PagToText(result->pag, Names());
  // X0(t-1) reaches X1(t) only through X0(t), and X2 affects nothing.
  EXPECT_FALSE(result->pag.Adjacent(1, 3));  // X1_t - X0_t-1
  EXPECT_FALSE(result->pag.Adjacent(0, 5));  // X0_t - X2_t-1
  EXPECT_FALSE(result->pag.Adjacent(1, 4));  // X1_t - X1_t-1
}

TEST(CausalTsIcdTest, DataPagEqualsTheOraclePag) {
  DSeparationOracle oracle(ProcessDag());
  absl::StatusOr<IcdResult> expected = RunTsIcd(kVars, kWindow, &oracle);
  ASSERT_TRUE(expected.ok());
  constexpr double kAlpha = 0.01;
  absl::StatusOr<CausalAnalysis> learned =
      AnalyzeTimeSeries(SimulateSeries(20000, kSeed), kWindow, kAlpha, {"X0", "X1", "X2"});
  ASSERT_TRUE(learned.ok()) << learned.status();
  EXPECT_EQ(learned->names, Names());
  EXPECT_EQ(learned->num_samples, 20000 - kWindow + 1);
  EXPECT_EQ(PagToText(learned->result.pag, Names()), PagToText(expected->pag, Names()));
}

// Invariants on the oracle's and the data's PAGs: every cross-time edge has its arrowhead at the
// later node (background knowledge); every removed present-anchored pair had its time-shifted
// copies removed with the shifted separating set while they fit in the window.
TEST(CausalTsIcdTest, BackgroundKnowledgeAndHomologousRemovals) {
  DSeparationOracle oracle(ProcessDag());
  absl::StatusOr<IcdResult> result = RunTsIcd(kVars, kWindow, &oracle);
  ASSERT_TRUE(result.ok());
  const Pag& pag = result->pag;
  const int n = kVars * kWindow;
  int removed_present_pairs = 0;
  for (int u = 0; u < n; ++u) {
    for (int v = 0; v < n; ++v) {
      if (u == v || !pag.Adjacent(u, v)) continue;
      if (u / kVars > v / kVars) {
        EXPECT_EQ(pag.MarkAt(u, v), Mark::kArrow) << u << " " << v;
      }
    }
  }
  for (int p = 0; p < kVars; ++p) {
    for (int q = p + 1; q < n; ++q) {
      if (pag.Adjacent(p, q)) continue;
      ++removed_present_pairs;
      const std::vector<int>& z = result->sepsets.Get(p, q);
      int oldest = q / kVars;
      for (int w : z) oldest = std::max(oldest, w / kVars);
      for (int shift = 1; oldest + shift < kWindow; ++shift) {
        const int ps = shift * kVars + p;
        const int qs = q + shift * kVars;
        EXPECT_FALSE(pag.Adjacent(ps, qs)) << p << "-" << q << " shifted by " << shift;
        std::vector<int> shifted;
        for (int w : z) shifted.push_back(w + shift * kVars);
        std::sort(shifted.begin(), shifted.end());
        EXPECT_EQ(result->sepsets.Get(ps, qs), shifted);
      }
    }
  }
  EXPECT_GT(removed_present_pairs, 5);
}

TEST(CausalTsIcdTest, WithoutHomologyPastPairsAreNeverTested) {
  DSeparationOracle with_homology(ProcessDag());
  DSeparationOracle without_homology(ProcessDag());
  TsIcdOptions options;
  options.homology = false;
  absl::StatusOr<IcdResult> a = RunTsIcd(kVars, kWindow, &with_homology);
  absl::StatusOr<IcdResult> b = RunTsIcd(kVars, kWindow, &without_homology, options);
  ASSERT_TRUE(a.ok() && b.ok());
  // Without homology the past-past pairs all stay adjacent (only present-anchored pairs are tested).
  for (int u = kVars; u < kVars * kWindow; ++u) {
    for (int v = u + 1; v < kVars * kWindow; ++v) {
      EXPECT_TRUE(b->pag.Adjacent(u, v)) << u << " " << v;
    }
  }
  EXPECT_LT(a->pag.NumEdges(), b->pag.NumEdges());
}

}  // namespace
}  // namespace avdrl::causal
