// The dense-layer forward kernel: Y = act(W X + b) for a batch of columns.
//
// Every output element is one fixed chain of fused multiply-adds over the inputs in index order,
// started from the bias: y = act(fma(w[in-1], x[in-1], ... fma(w[0], x[0], b))). The chain does
// not depend on the batch size, the column's position in the batch, or which code path (SIMD
// block or scalar tail) computed it, so a sample's outputs are bit-identical whether it is run
// alone or inside any batch. This is what makes the actors' inference forward equal the learner's
// training forward bit for bit (docs/model.md, "Exactness").
//
// Layouts: W is (out x in) column-major (element (o, i) at w[o + out * i]), which is the same
// memory as the tensor table's [in, out] row-major; X is (in x batch) column-major with column
// stride ldx; Y is (out x batch) column-major with column stride ldy. Thread-safe (pure function).
#ifndef AVDRL_COMMON_NN_DENSE_KERNEL_H_
#define AVDRL_COMMON_NN_DENSE_KERNEL_H_

#include <cstdint>

namespace avdrl::nn {

enum class Activation { kNone, kRelu, kTanh };

// What a MatMul output element starts its chain from.
enum class Init {
  kZero,        // 0
  kBias,        // bias[row]
  kAccumulate,  // the output's current value (Y += A X)
};

// The general kernel: Y = act(A X + Y0), every element the fixed chain
//   y = act(fma(a(row, inner-1), x(inner-1, col), ... fma(a(row, 0), x(0, col), y0)))
// A is (rows x inner) column-major with leading dimension lda (element (r, k) at a[r + k lda]);
// X's element (k, c) is x[c * x_col_stride + k * x_inner_stride], so X can be read transposed;
// Y is (rows x cols) column-major with leading dimension ldy. The backward passes use it for
// dW += dZ X^T (X read transposed) and dX = W^T dZ (with W transposed first).
// REQUIRES: Y does not overlap A or X.
void MatMul(const float* a, int64_t lda, int rows, int inner, const float* x, int64_t x_col_stride,
            int64_t x_inner_stride, int cols, Init init, const float* bias, float* y, int64_t ldy,
            Activation act);
void MatMul(const double* a, int64_t lda, int rows, int inner, const double* x,
            int64_t x_col_stride, int64_t x_inner_stride, int cols, Init init, const double* bias,
            double* y, int64_t ldy, Activation act);

// MatMul with A = W, X read column by column, Y0 = the bias (or 0 when bias is null).
// REQUIRES: w has out * in elements; bias is null or has out elements; x and y do not overlap;
// ldx >= in, ldy >= out.
//
// The float version is vectorised (Eigen packets, FMA where the target has it). The double
// version is a plain reference loop (std::tanh) used by the double-precision gradient checks.
void DenseForward(const float* w, const float* bias, int out, int in, const float* x, int64_t ldx,
                  int batch, float* y, int64_t ldy, Activation act);
void DenseForward(const double* w, const double* bias, int out, int in, const double* x,
                  int64_t ldx, int batch, double* y, int64_t ldy, Activation act);

// The float kernel's operations one element at a time (no SIMD blocking): the oracle of the
// kernel's bit-exactness test.
float DenseForwardElementReference(const float* w, const float* bias, int out, int in,
                                   const float* x, int o, Activation act);

// Elementwise activations with the same per-element results as the kernel's epilogue.
void ApplyActivation(Activation act, float* data, int64_t n);
void ApplyActivation(Activation act, double* data, int64_t n);

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_DENSE_KERNEL_H_
