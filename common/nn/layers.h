// Dense layers and MLPs over column batches, with explicit caches and hand-written backward passes.
//
// Layers own no parameters: they know where their tensors sit in the model's one flat parameter
// vector (offsets from the tensor table) and read them from the `params` pointer passed to every
// call; gradients go into a vector of the same layout. Activations are (features x batch)
// column-major matrices, one column per sample. Layers are immutable after construction and
// thread-compatible: concurrent calls are safe with separate caches and gradient vectors.
//
// T is float for the networks and double for the finite-difference gradient checks.
#ifndef AVDRL_COMMON_NN_LAYERS_H_
#define AVDRL_COMMON_NN_LAYERS_H_

#include <cstdint>
#include <vector>

#include "common/nn/eigen.h"
#include "common/nn/dense_kernel.h"

namespace avdrl::nn {

template <typename T>
using Matrix = Eigen::Matrix<T, Eigen::Dynamic, Eigen::Dynamic>;  // column-major

// y = act(W x + b). W is (out x in) column-major at params + weight_offset (the tensor table's
// [in, out] row-major); b (out) at params + bias_offset, or no bias when bias_offset < 0.
template <typename T>
class Dense {
 public:
  Dense(int in, int out, Activation act, int64_t weight_offset, int64_t bias_offset);

  int in() const { return in_; }
  int out() const { return out_; }
  Activation activation() const { return act_; }
  int64_t weight_offset() const { return weight_offset_; }
  int64_t bias_offset() const { return bias_offset_; }
  int64_t num_params() const { return int64_t{in_} * out_ + (bias_offset_ >= 0 ? out_ : 0); }

  // x: (in x B), y: (out x B). Each output element is DenseForward's fixed FMA chain.
  void Forward(const T* params, const Eigen::Ref<const Matrix<T>>& x, Eigen::Ref<Matrix<T>> y) const;

  // dy := dy * act'(y), turning dL/dy into dL/d(pre-activation) z. y is Forward's output.
  void ActivationBackward(const Eigen::Ref<const Matrix<T>>& y, Eigen::Ref<Matrix<T>> dy) const;
  // grad[W] += dz x^T, grad[b] += sum over the batch of dz.
  void AccumulateParamGrad(const Eigen::Ref<const Matrix<T>>& x,
                           const Eigen::Ref<const Matrix<T>>& dz, T* grad) const;
  // dx = W^T dz, or dx += W^T dz when `accumulate`.
  void InputGrad(const T* params, const Eigen::Ref<const Matrix<T>>& dz, Eigen::Ref<Matrix<T>> dx,
                 bool accumulate) const;

 private:
  int in_;
  int out_;
  Activation act_;
  int64_t weight_offset_;
  int64_t bias_offset_;
};

// What an Mlp's forward keeps for its backward.
template <typename T>
struct MlpCache {
  std::vector<Matrix<T>> outputs;  // outputs[l]: layer l's output (out_l x B)
  std::vector<Matrix<T>> grads;    // backward scratch: dL/d(output or pre-activation) of layer l
};

// A chain of Dense layers.
template <typename T>
class Mlp {
 public:
  explicit Mlp(std::vector<Dense<T>> layers);

  const std::vector<Dense<T>>& layers() const { return layers_; }
  int in() const { return layers_.front().in(); }
  int out() const { return layers_.back().out(); }

  // x: (in x B). The result is cache->outputs.back().
  void Forward(const T* params, const Eigen::Ref<const Matrix<T>>& x, MlpCache<T>* cache) const;

  // d_out: dL/d(final output) (out x B). Adds the parameter gradients into grad; writes dL/dx
  // (in x B) into *dx when dx is not null (resized). REQUIRES: cache filled by Forward on x.
  void Backward(const T* params, const Eigen::Ref<const Matrix<T>>& x,
                const Eigen::Ref<const Matrix<T>>& d_out, MlpCache<T>* cache, T* grad,
                Matrix<T>* dx) const;

 private:
  std::vector<Dense<T>> layers_;
};

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_LAYERS_H_
