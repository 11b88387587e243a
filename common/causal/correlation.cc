#include "common/causal/correlation.h"

#include <algorithm>
#include <cmath>

#include "absl/strings/str_cat.h"

namespace avdrl::causal {

absl::Status ValidateCorrelationMatrix(const Eigen::MatrixXd& r) {
  if (r.rows() != r.cols()) {
    return absl::InvalidArgumentError(
        absl::StrCat("correlation matrix is ", r.rows(), " x ", r.cols(), ", not square"));
  }
  if (r.rows() < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("correlation matrix has ", r.rows(), " variables; need at least 2"));
  }
  const Eigen::Index p = r.rows();
  for (Eigen::Index i = 0; i < p; ++i) {
    for (Eigen::Index j = 0; j < p; ++j) {
      if (!std::isfinite(r(i, j))) {
        return absl::InvalidArgumentError(absl::StrCat("correlation matrix entry (", i, ", ", j,
                                                       ") = ", r(i, j), " is not finite"));
      }
    }
  }
  for (Eigen::Index i = 0; i < p; ++i) {
    if (std::fabs(r(i, i) - 1.0) > kCorrelationUnitTolerance) {
      return absl::InvalidArgumentError(absl::StrCat("correlation matrix diagonal (", i, ", ", i,
                                                     ") = ", r(i, i), ", expected 1"));
    }
    for (Eigen::Index j = 0; j < p; ++j) {
      if (std::fabs(r(i, j) - r(j, i)) > kCorrelationSymmetryTolerance) {
        return absl::InvalidArgumentError(absl::StrCat(
            "correlation matrix is not symmetric: entry (", i, ", ", j, ") = ", r(i, j),
            " but (", j, ", ", i, ") = ", r(j, i)));
      }
      if (std::fabs(r(i, j)) > 1.0 + kCorrelationUnitTolerance) {
        return absl::InvalidArgumentError(absl::StrCat("correlation matrix entry (", i, ", ", j,
                                                       ") = ", r(i, j), " is outside [-1, 1]"));
      }
    }
  }
  return absl::OkStatus();
}

absl::StatusOr<Eigen::MatrixXd> PearsonCorrelation(const Eigen::MatrixXd& samples) {
  const Eigen::Index n = samples.rows();
  const Eigen::Index p = samples.cols();
  if (n < 2) {
    return absl::InvalidArgumentError(
        absl::StrCat("need at least 2 samples for a correlation, got ", n));
  }
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j < p; ++j) {
      if (std::isnan(samples(i, j))) {
        return absl::InvalidArgumentError(
            absl::StrCat("NaN in the data at sample row ", i + 1, ", column ", j + 1));
      }
      if (!std::isfinite(samples(i, j))) {
        return absl::InvalidArgumentError(absl::StrCat("infinite value in the data at sample row ",
                                                       i + 1, ", column ", j + 1));
      }
    }
  }
  // Sums in long double keep the result within an ulp or so of numpy's pairwise sums.
  Eigen::MatrixXd centred(n, p);
  for (Eigen::Index j = 0; j < p; ++j) {
    long double sum = 0.0L;
    for (Eigen::Index i = 0; i < n; ++i) sum += samples(i, j);
    const double mean = static_cast<double>(sum / static_cast<long double>(n));
    for (Eigen::Index i = 0; i < n; ++i) centred(i, j) = samples(i, j) - mean;
  }
  const double factor = 1.0 / static_cast<double>(n - 1);
  Eigen::MatrixXd c(p, p);
  for (Eigen::Index a = 0; a < p; ++a) {
    for (Eigen::Index b = a; b < p; ++b) {
      long double dot = 0.0L;
      for (Eigen::Index i = 0; i < n; ++i) {
        dot += static_cast<long double>(centred(i, a)) * centred(i, b);
      }
      c(a, b) = c(b, a) = static_cast<double>(dot) * factor;
    }
  }
  Eigen::VectorXd stddev(p);
  for (Eigen::Index j = 0; j < p; ++j) {
    if (!(c(j, j) > 0.0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("column ", j + 1, " of the data is constant; its correlation is undefined"));
    }
    stddev(j) = std::sqrt(c(j, j));
  }
  for (Eigen::Index a = 0; a < p; ++a) {
    for (Eigen::Index b = 0; b < p; ++b) {
      c(a, b) = std::clamp(c(a, b) / stddev(a) / stddev(b), -1.0, 1.0);
    }
  }
  return c;
}

absl::StatusOr<Eigen::MatrixXd> AttentionCorrelation(const Eigen::MatrixXd& attention) {
  for (Eigen::Index i = 0; i < attention.rows(); ++i) {
    for (Eigen::Index j = 0; j < attention.cols(); ++j) {
      if (!std::isfinite(attention(i, j))) {
        return absl::InvalidArgumentError(absl::StrCat("attention entry (", i, ", ", j, ") = ",
                                                       attention(i, j), " is not finite"));
      }
    }
  }
  const Eigen::Index p = attention.rows();
  const Eigen::Index features = attention.cols();
  Eigen::MatrixXd k(p, p);  // A A^T (nodes x nodes)
  for (Eigen::Index i = 0; i < p; ++i) {
    for (Eigen::Index j = i; j < p; ++j) {
      double dot = 0.0;
      for (Eigen::Index f = 0; f < features; ++f) dot += attention(i, f) * attention(j, f);
      k(i, j) = k(j, i) = dot;
    }
  }
  Eigen::VectorXd inv_std(p);
  for (Eigen::Index i = 0; i < p; ++i) {
    const double s = std::sqrt(k(i, i));
    if (!(s > kMinAttentionStd)) {
      return absl::InvalidArgumentError(absl::StrCat("attention row ", i, " has sqrt(K_ii) = ", s,
                                                     ", at most ", kMinAttentionStd));
    }
    inv_std(i) = 1.0 / s;
  }
  Eigen::MatrixXd r(p, p);
  for (Eigen::Index i = 0; i < p; ++i) {
    for (Eigen::Index j = 0; j < p; ++j) r(i, j) = k(i, j) * inv_std(j) * inv_std(i);
  }
  return r;
}

absl::StatusOr<Eigen::MatrixXd> UnrollTimeSeries(const Eigen::MatrixXd& series, int window) {
  if (window < 2) {
    return absl::InvalidArgumentError(absl::StrCat("window must be at least 2, got ", window));
  }
  const Eigen::Index steps = series.rows();
  const Eigen::Index d = series.cols();
  if (steps < window) {
    return absl::InvalidArgumentError(absl::StrCat("series has ", steps,
                                                   " time steps, fewer than the window ", window));
  }
  const Eigen::Index samples = steps - window + 1;
  Eigen::MatrixXd out(samples, window * d);
  for (Eigen::Index k = 0; k < samples; ++k) {
    for (int lag = 0; lag < window; ++lag) {
      for (Eigen::Index v = 0; v < d; ++v) out(k, lag * d + v) = series(k + window - 1 - lag, v);
    }
  }
  return out;
}

}  // namespace avdrl::causal
