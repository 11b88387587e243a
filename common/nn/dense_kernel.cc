#include "common/nn/dense_kernel.h"

#include <cmath>

#include "common/nn/eigen.h"

namespace avdrl::nn {
namespace {

using Packet = Eigen::internal::packet_traits<float>::type;
constexpr int kLanes = Eigen::internal::packet_traits<float>::size;
// Register blocking of the SIMD path: kBlockCols columns x up to kMaxPackets packets of rows
// (4 x 4 AVX-512 accumulators plus 4 weight registers of the 32).
constexpr int kBlockCols = 4;
constexpr int kMaxPackets = 4;

// A scalar multiply-add with the rounding of Eigen's pmadd on this target: fused where Eigen's
// packets use FMA instructions, a separate multiply and add (no contraction: -ffp-contract=off)
// where they do not.
inline float ScalarMadd(float a, float b, float c) {
#ifdef EIGEN_VECTORIZE_FMA
  return std::fma(a, b, c);
#else
  return a * b + c;
#endif
}

inline Packet ActivatePacket(Activation act, const Packet& v) {
  switch (act) {
    case Activation::kNone:
      return v;
    case Activation::kRelu:
      return Eigen::internal::pmax(v, Eigen::internal::pzero(v));
    case Activation::kTanh:
      return Eigen::internal::ptanh(v);
  }
  return v;
}

// Scalars go through the packet function too, so a tail element gets exactly the bits a SIMD lane
// would give it.
inline float ActivateScalar(Activation act, float v) {
  if (act == Activation::kNone) return v;
  return Eigen::internal::pfirst(ActivatePacket(act, Eigen::internal::pset1<Packet>(v)));
}

// Left alone, GCC folds the weight loads into the FMAs, loading each weight packet once per column
// (kCols times per k) instead of once: the loop then waits on the load ports, not the FMA units.
// An empty asm that "modifies" the packet pins it to a register. No effect on the results.
inline void KeepInRegister(Packet& v) {
#if defined(__AVX512F__)
  asm("" : "+v"(v));
#elif defined(__x86_64__) || defined(__i386__)
  asm("" : "+x"(v));
#else
  (void)v;
#endif
}

// The operands of one MatMul call.
struct Operands {
  const float* a;  // (rows x inner), column-major, leading dimension lda
  int64_t lda;
  int rows;
  int inner;
  const float* x;  // element (k, c) at x[c * x_col + k * x_inner]
  int64_t x_col;
  int64_t x_inner;
  Init init;
  const float* bias;
  float* y;        // (rows x cols), column-major, leading dimension ldy
  int64_t ldy;
  Activation act;
};

// kCols columns starting at col0 x kPackets packets of rows starting at row0.
template <int kCols, int kPackets>
void Block(const Operands& op, int col0, int row0) {
  using Eigen::internal::pmadd;
  using Eigen::internal::pset1;
  Packet acc[kCols][kPackets];
  for (int c = 0; c < kCols; ++c) {
    for (int p = 0; p < kPackets; ++p) {
      const int64_t r = row0 + p * kLanes;
      if (op.init == Init::kBias) {
        acc[c][p] = Eigen::internal::ploadu<Packet>(op.bias + r);
      } else if (op.init == Init::kAccumulate) {
        acc[c][p] = Eigen::internal::ploadu<Packet>(op.y + (col0 + c) * op.ldy + r);
      } else {
        acc[c][p] = pset1<Packet>(0.0f);
      }
    }
  }
  const float* x = op.x + col0 * op.x_col;
  for (int k = 0; k < op.inner; ++k) {
    const float* acol = op.a + k * op.lda + row0;
    Packet ap[kPackets];
    for (int p = 0; p < kPackets; ++p) {
      ap[p] = Eigen::internal::ploadu<Packet>(acol + p * kLanes);
      KeepInRegister(ap[p]);
    }
    const float* xk = x + k * op.x_inner;
    for (int c = 0; c < kCols; ++c) {
      const Packet xb = pset1<Packet>(xk[c * op.x_col]);
      for (int p = 0; p < kPackets; ++p) acc[c][p] = pmadd(ap[p], xb, acc[c][p]);
    }
  }
  for (int c = 0; c < kCols; ++c) {
    for (int p = 0; p < kPackets; ++p) {
      Eigen::internal::pstoreu(op.y + (col0 + c) * op.ldy + row0 + p * kLanes,
                               ActivatePacket(op.act, acc[c][p]));
    }
  }
}

template <int kCols>
void Columns(const Operands& op, int col0) {
  const int full_packets = op.rows / kLanes;
  int row = 0;
  int packets_left = full_packets;
  while (packets_left >= kMaxPackets) {
    Block<kCols, kMaxPackets>(op, col0, row);
    row += kMaxPackets * kLanes;
    packets_left -= kMaxPackets;
  }
  switch (packets_left) {
    case 3:
      Block<kCols, 3>(op, col0, row);
      break;
    case 2:
      Block<kCols, 2>(op, col0, row);
      break;
    case 1:
      Block<kCols, 1>(op, col0, row);
      break;
    default:
      break;
  }
  // Rows left over: scalar chains with the SIMD lanes' rounding, kCols independent chains at once.
  for (int o = full_packets * kLanes; o < op.rows; ++o) {
    float acc[kCols];
    for (int c = 0; c < kCols; ++c) {
      if (op.init == Init::kBias) {
        acc[c] = op.bias[o];
      } else if (op.init == Init::kAccumulate) {
        acc[c] = op.y[(col0 + c) * op.ldy + o];
      } else {
        acc[c] = 0.0f;
      }
    }
    const float* x = op.x + col0 * op.x_col;
    for (int k = 0; k < op.inner; ++k) {
      const float ak = op.a[k * op.lda + o];
      const float* xk = x + k * op.x_inner;
      for (int c = 0; c < kCols; ++c) acc[c] = ScalarMadd(ak, xk[c * op.x_col], acc[c]);
    }
    for (int c = 0; c < kCols; ++c) op.y[(col0 + c) * op.ldy + o] = ActivateScalar(op.act, acc[c]);
  }
}

}  // namespace

void MatMul(const float* a, int64_t lda, int rows, int inner, const float* x, int64_t x_col_stride,
            int64_t x_inner_stride, int cols, Init init, const float* bias, float* y, int64_t ldy,
            Activation act) {
  const Operands op{a, lda, rows, inner, x, x_col_stride, x_inner_stride, init, bias, y, ldy, act};
  int col = 0;
  for (; col + kBlockCols <= cols; col += kBlockCols) Columns<kBlockCols>(op, col);
  switch (cols - col) {
    case 3:
      Columns<3>(op, col);
      break;
    case 2:
      Columns<2>(op, col);
      break;
    case 1:
      Columns<1>(op, col);
      break;
    default:
      break;
  }
}

void MatMul(const double* a, int64_t lda, int rows, int inner, const double* x,
            int64_t x_col_stride, int64_t x_inner_stride, int cols, Init init, const double* bias,
            double* y, int64_t ldy, Activation act) {
  for (int c = 0; c < cols; ++c) {
    for (int o = 0; o < rows; ++o) {
      double acc = init == Init::kBias ? bias[o] : init == Init::kAccumulate ? y[c * ldy + o] : 0.0;
      for (int k = 0; k < inner; ++k) acc += a[k * lda + o] * x[c * x_col_stride + k * x_inner_stride];
      y[c * ldy + o] = acc;
    }
    ApplyActivation(act, y + c * ldy, rows);
  }
}

void DenseForward(const float* w, const float* bias, int out, int in, const float* x, int64_t ldx,
                  int batch, float* y, int64_t ldy, Activation act) {
  MatMul(w, out, out, in, x, ldx, 1, batch, bias != nullptr ? Init::kBias : Init::kZero, bias, y,
         ldy, act);
}

void DenseForward(const double* w, const double* bias, int out, int in, const double* x,
                  int64_t ldx, int batch, double* y, int64_t ldy, Activation act) {
  MatMul(w, out, out, in, x, ldx, 1, batch, bias != nullptr ? Init::kBias : Init::kZero, bias, y,
         ldy, act);
}

float DenseForwardElementReference(const float* w, const float* bias, int out, int in,
                                   const float* x, int o, Activation act) {
  float acc = bias != nullptr ? bias[o] : 0.0f;
  for (int i = 0; i < in; ++i) acc = ScalarMadd(w[static_cast<int64_t>(i) * out + o], x[i], acc);
  return ActivateScalar(act, acc);
}

void ApplyActivation(Activation act, float* data, int64_t n) {
  if (act == Activation::kNone) return;
  int64_t k = 0;
  for (; k + kLanes <= n; k += kLanes) {
    Eigen::internal::pstoreu(data + k,
                             ActivatePacket(act, Eigen::internal::ploadu<Packet>(data + k)));
  }
  for (; k < n; ++k) data[k] = ActivateScalar(act, data[k]);
}

void ApplyActivation(Activation act, double* data, int64_t n) {
  for (int64_t k = 0; k < n; ++k) {
    switch (act) {
      case Activation::kNone:
        break;
      case Activation::kRelu:
        data[k] = data[k] > 0 ? data[k] : 0.0;
        break;
      case Activation::kTanh:
        data[k] = std::tanh(data[k]);
        break;
    }
  }
}

}  // namespace avdrl::nn
