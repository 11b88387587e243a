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

// kCols columns x kPackets packets of rows starting at row0.
template <int kCols, int kPackets>
void Block(const float* w, const float* bias, int out, int in, const float* x, int64_t ldx,
           float* y, int64_t ldy, int row0, Activation act) {
  using Eigen::internal::pmadd;
  using Eigen::internal::pset1;
  Packet acc[kCols][kPackets];
  for (int p = 0; p < kPackets; ++p) {
    const Packet init = bias != nullptr ? Eigen::internal::ploadu<Packet>(bias + row0 + p * kLanes)
                                        : pset1<Packet>(0.0f);
    for (int c = 0; c < kCols; ++c) acc[c][p] = init;
  }
  for (int i = 0; i < in; ++i) {
    const float* wcol = w + static_cast<int64_t>(i) * out + row0;
    Packet wp[kPackets];
    for (int p = 0; p < kPackets; ++p) wp[p] = Eigen::internal::ploadu<Packet>(wcol + p * kLanes);
    for (int c = 0; c < kCols; ++c) {
      const Packet xb = pset1<Packet>(x[c * ldx + i]);
      for (int p = 0; p < kPackets; ++p) acc[c][p] = pmadd(wp[p], xb, acc[c][p]);
    }
  }
  for (int c = 0; c < kCols; ++c) {
    for (int p = 0; p < kPackets; ++p) {
      Eigen::internal::pstoreu(y + c * ldy + row0 + p * kLanes, ActivatePacket(act, acc[c][p]));
    }
  }
}

template <int kCols>
void Columns(const float* w, const float* bias, int out, int in, const float* x, int64_t ldx,
             float* y, int64_t ldy, Activation act) {
  const int full_packets = out / kLanes;
  int row = 0;
  int packets_left = full_packets;
  while (packets_left >= kMaxPackets) {
    Block<kCols, kMaxPackets>(w, bias, out, in, x, ldx, y, ldy, row, act);
    row += kMaxPackets * kLanes;
    packets_left -= kMaxPackets;
  }
  switch (packets_left) {
    case 3:
      Block<kCols, 3>(w, bias, out, in, x, ldx, y, ldy, row, act);
      break;
    case 2:
      Block<kCols, 2>(w, bias, out, in, x, ldx, y, ldy, row, act);
      break;
    case 1:
      Block<kCols, 1>(w, bias, out, in, x, ldx, y, ldy, row, act);
      break;
    default:
      break;
  }
  row = full_packets * kLanes;
  // Rows left over: scalar chains with the SIMD lanes' rounding, kCols independent chains at once.
  for (int o = row; o < out; ++o) {
    float acc[kCols];
    for (int c = 0; c < kCols; ++c) acc[c] = bias != nullptr ? bias[o] : 0.0f;
    for (int i = 0; i < in; ++i) {
      const float wi = w[static_cast<int64_t>(i) * out + o];
      for (int c = 0; c < kCols; ++c) acc[c] = ScalarMadd(wi, x[c * ldx + i], acc[c]);
    }
    for (int c = 0; c < kCols; ++c) y[c * ldy + o] = ActivateScalar(act, acc[c]);
  }
}

}  // namespace

void DenseForward(const float* w, const float* bias, int out, int in, const float* x, int64_t ldx,
                  int batch, float* y, int64_t ldy, Activation act) {
  int col = 0;
  for (; col + kBlockCols <= batch; col += kBlockCols) {
    Columns<kBlockCols>(w, bias, out, in, x + col * ldx, ldx, y + col * ldy, ldy, act);
  }
  switch (batch - col) {
    case 3:
      Columns<3>(w, bias, out, in, x + col * ldx, ldx, y + col * ldy, ldy, act);
      break;
    case 2:
      Columns<2>(w, bias, out, in, x + col * ldx, ldx, y + col * ldy, ldy, act);
      break;
    case 1:
      Columns<1>(w, bias, out, in, x + col * ldx, ldx, y + col * ldy, ldy, act);
      break;
    default:
      break;
  }
}

void DenseForward(const double* w, const double* bias, int out, int in, const double* x,
                  int64_t ldx, int batch, double* y, int64_t ldy, Activation act) {
  for (int c = 0; c < batch; ++c) {
    for (int o = 0; o < out; ++o) {
      double acc = bias != nullptr ? bias[o] : 0.0;
      for (int i = 0; i < in; ++i) acc += w[static_cast<int64_t>(i) * out + o] * x[c * ldx + i];
      y[c * ldy + o] = acc;
    }
    ApplyActivation(act, y + c * ldy, out);
  }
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
