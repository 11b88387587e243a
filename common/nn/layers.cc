#include "common/nn/layers.h"

#include <utility>

#include "common/nn/check.h"

namespace avdrl::nn {

template <typename T>
Dense<T>::Dense(int in, int out, Activation act, int64_t weight_offset, int64_t bias_offset)
    : in_(in), out_(out), act_(act), weight_offset_(weight_offset), bias_offset_(bias_offset) {
  AVDRL_CHECK(in > 0 && out > 0 && weight_offset >= 0);
}

template <typename T>
void Dense<T>::Forward(const T* params, const Eigen::Ref<const Matrix<T>>& x,
                       Eigen::Ref<Matrix<T>> y) const {
  AVDRL_CHECK(x.rows() == in_ && y.rows() == out_ && x.cols() == y.cols());
  if (x.cols() == 0) return;
  const T* bias = bias_offset_ >= 0 ? params + bias_offset_ : nullptr;
  DenseForward(params + weight_offset_, bias, out_, in_, x.data(), x.outerStride(),
               static_cast<int>(x.cols()), y.data(), y.outerStride(), act_);
}

template <typename T>
void Dense<T>::ActivationBackward(const Eigen::Ref<const Matrix<T>>& y,
                                  Eigen::Ref<Matrix<T>> dy) const {
  AVDRL_CHECK(y.rows() == dy.rows() && y.cols() == dy.cols());
  switch (act_) {
    case Activation::kNone:
      break;
    case Activation::kRelu:
      dy = (y.array() > T(0)).select(dy, T(0));
      break;
    case Activation::kTanh:
      dy.array() *= T(1) - y.array().square();
      break;
  }
}

template <typename T>
void Dense<T>::AccumulateParamGrad(const Eigen::Ref<const Matrix<T>>& x,
                                   const Eigen::Ref<const Matrix<T>>& dz, T* grad) const {
  AVDRL_CHECK(x.rows() == in_ && dz.rows() == out_ && x.cols() == dz.cols());
  if (dz.cols() == 0) return;
  // grad[W] (out x in) += dZ (out x B) X^T: X is read transposed, (b, i) at x[i + b * ldx].
  MatMul(dz.data(), dz.outerStride(), out_, static_cast<int>(dz.cols()), x.data(), 1,
         x.outerStride(), in_, Init::kAccumulate, nullptr, grad + weight_offset_, out_,
         Activation::kNone);
  if (bias_offset_ >= 0) {
    // Column by column, not dz.rowwise().sum(): Eigen's partial reduction sums a row in a
    // different order on its SIMD and scalar paths, and which rows take which path depends on
    // the address of `grad`, which would make the result depend on the allocation.
    Eigen::Map<Eigen::Matrix<T, Eigen::Dynamic, 1>> gb(grad + bias_offset_, out_);
    for (Eigen::Index c = 0; c < dz.cols(); ++c) gb += dz.col(c);
  }
}

template <typename T>
void Dense<T>::InputGrad(const T* params, const Eigen::Ref<const Matrix<T>>& dz,
                         Eigen::Ref<Matrix<T>> dx, bool accumulate) const {
  AVDRL_CHECK(dz.rows() == out_ && dx.rows() == in_ && dx.cols() == dz.cols());
  if (dz.cols() == 0) return;
  // dX (in x B) = W^T dZ with W^T (in x out) laid out column-major first, so that the kernel
  // reads it as contiguous columns.
  thread_local Matrix<T> wt;
  wt = Eigen::Map<const Matrix<T>>(params + weight_offset_, out_, in_).transpose();
  MatMul(wt.data(), in_, in_, out_, dz.data(), dz.outerStride(), 1, static_cast<int>(dz.cols()),
         accumulate ? Init::kAccumulate : Init::kZero, nullptr, dx.data(), dx.outerStride(),
         Activation::kNone);
}

template <typename T>
Mlp<T>::Mlp(std::vector<Dense<T>> layers) : layers_(std::move(layers)) {
  AVDRL_CHECK(!layers_.empty());
  for (size_t l = 1; l < layers_.size(); ++l) AVDRL_CHECK(layers_[l].in() == layers_[l - 1].out());
}

template <typename T>
void Mlp<T>::Forward(const T* params, const Eigen::Ref<const Matrix<T>>& x,
                     MlpCache<T>* cache) const {
  cache->outputs.resize(layers_.size());
  const Eigen::Index batch = x.cols();
  for (size_t l = 0; l < layers_.size(); ++l) {
    cache->outputs[l].resize(layers_[l].out(), batch);
    if (l == 0) {
      layers_[l].Forward(params, x, cache->outputs[l]);
    } else {
      layers_[l].Forward(params, cache->outputs[l - 1], cache->outputs[l]);
    }
  }
}

template <typename T>
void Mlp<T>::Backward(const T* params, const Eigen::Ref<const Matrix<T>>& x,
                      const Eigen::Ref<const Matrix<T>>& d_out, MlpCache<T>* cache, T* grad,
                      Matrix<T>* dx) const {
  const size_t n = layers_.size();
  AVDRL_CHECK(cache->outputs.size() == n);
  cache->grads.resize(n);
  cache->grads[n - 1] = d_out;
  for (size_t l = n; l-- > 0;) {
    const Dense<T>& layer = layers_[l];
    Matrix<T>& dz = cache->grads[l];
    layer.ActivationBackward(cache->outputs[l], dz);
    if (l == 0) {
      layer.AccumulateParamGrad(x, dz, grad);
      if (dx != nullptr) {
        dx->resize(layer.in(), dz.cols());
        layer.InputGrad(params, dz, *dx, /*accumulate=*/false);
      }
    } else {
      layer.AccumulateParamGrad(cache->outputs[l - 1], dz, grad);
      cache->grads[l - 1].resize(layer.in(), dz.cols());
      layer.InputGrad(params, dz, cache->grads[l - 1], /*accumulate=*/false);
    }
  }
}

template class Dense<float>;
template class Dense<double>;
template class Mlp<float>;
template class Mlp<double>;

}  // namespace avdrl::nn
