// Correlation matrices for the partial-correlation CI test: from samples (Pearson, as numpy's
// corrcoef), from an attention matrix (uncentred, as causality-lab's CLEANN), and the unrolling of a
// time series into a window of time slices for TS-ICD.
#ifndef AVDRL_COMMON_CAUSAL_CORRELATION_H_
#define AVDRL_COMMON_CAUSAL_CORRELATION_H_

#include "Eigen/Core"
#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace avdrl::causal {

// Tolerances for a correlation matrix read from outside. A matrix computed in double precision and
// printed with 17 digits is symmetric to about 1e-16 and has a unit diagonal to about 1e-16.
inline constexpr double kCorrelationSymmetryTolerance = 1e-9;
inline constexpr double kCorrelationUnitTolerance = 1e-9;
// CLEANN's smallest allowed standard deviation sqrt(K_ii) (stat_utils.cov_to_corr).
inline constexpr double kMinAttentionStd = 1e-8;

// OK when `r` is square, finite, symmetric within kCorrelationSymmetryTolerance, has a diagonal
// within kCorrelationUnitTolerance of 1 and no entry beyond 1 + kCorrelationUnitTolerance in
// magnitude; InvalidArgument naming the first offending entry otherwise.
absl::Status ValidateCorrelationMatrix(const Eigen::MatrixXd& r);

// Pearson correlation of the columns of `samples` (n samples x p variables), computed as
// numpy.corrcoef(samples, rowvar=False): centred, covariance times 1/(n-1), divided by the standard
// deviations of the row and then of the column, clipped to [-1, 1]. InvalidArgument for fewer than
// two samples, a NaN or infinite value (naming its row and column), or a constant column.
absl::StatusOr<Eigen::MatrixXd> PearsonCorrelation(const Eigen::MatrixXd& samples);

// CLEANN's correlation from an attention matrix whose ROWS are the nodes (e.g. 7 vehicles x samples,
// or a square self-attention with rows = queries): K = A A^T (uncentred, no 1/n), then
// rho_ij = K_ij / sqrt(K_ii K_jj), computed as K_ij * (1/sqrt(K_jj)) * (1/sqrt(K_ii)) like the
// reference, without clipping. InvalidArgument for a non-finite entry or a row with
// sqrt(K_ii) <= kMinAttentionStd.
absl::StatusOr<Eigen::MatrixXd> AttentionCorrelation(const Eigen::MatrixXd& attention);

// TS-ICD's unrolling (causality-lab's unroll_temporal_data with reverse_temporal_order=True): sample
// k joins series rows k, ..., k + window - 1, and column lag * d + v holds variable v at row
// k + window - 1 - lag, so columns 0..d-1 are time t. Returns ((T - window + 1) x (window * d)).
// InvalidArgument when window < 2 or the series has fewer than window rows.
absl::StatusOr<Eigen::MatrixXd> UnrollTimeSeries(const Eigen::MatrixXd& series, int window);

}  // namespace avdrl::causal

#endif  // AVDRL_COMMON_CAUSAL_CORRELATION_H_
