// Multi-head ego-attention (rl-agents' EgoAttention, docs/model.md section 4.2).
//
// Given the ego row's embedding e0 and the other rows' embeddings e_1..e_{N-1} (D each):
//   q = Wq e0,  k_j = Wk e_j,  v_j = Wv e_j          (bias-free; j = 0..N-1, the ego included)
//   head h uses elements h*dh .. (h+1)*dh - 1 of q, k_j, v_j   (dh = D / H)
//   s_hj = (q_h . k_hj) / sqrt(dh);  p_h = softmax over the present rows j of s_h;  p_hj = 0 for
//   absent rows (presence < threshold) exactly, and absent rows never enter any sum
//   out_h = sum_j p_hj v_hj;  features = (Wc [out_0; ...; out_{H-1}] + e0) / 2.
// If no row is present (never for simulator observations, whose ego row is always present) every
// row gets weight 1/N, which is what rl-agents' -1e9 score fill gives.
//
// Batches: e0 is (D x B); the other rows are one (D x (N-1)B) matrix in slot-major order, column
// (j - 1) * B + b holding row j of sample b. `present` has N x B entries, present[j + N * b].
// Immutable after construction; thread-compatible.
#ifndef AVDRL_COMMON_NN_EGO_ATTENTION_H_
#define AVDRL_COMMON_NN_EGO_ATTENTION_H_

#include <cstdint>
#include <vector>

#include "common/nn/eigen.h"
#include "common/nn/layers.h"

namespace avdrl::nn {

inline constexpr int kMaxAttentionRows = 16;

// One sample's attention core, shared by the training and the inference forward (so both give the
// same bits). keys[j], values[j] point at row j's k_j and v_j (D each); present has N entries.
// Writes p (H x N, p[h * N + j]) and out (D, heads concatenated in head order).
template <typename T>
void AttendOneSample(int feature_size, int heads, int rows, const T* q, const T* const* keys,
                     const T* const* values, const uint8_t* present, T* p, T* out);

template <typename T>
struct EgoAttentionCache {
  Matrix<T> q;          // (D x B)
  Matrix<T> k0, v0;     // (D x B): the ego row's key and value
  Matrix<T> ko, vo;     // (D x (N-1)B): the other rows' keys and values, slot-major
  Matrix<T> p;          // (H N x B): attention weights, row h * N + j
  Matrix<T> heads;      // (D x B): concatenated head outputs
  Matrix<T> combined;   // (D x B): Wc heads
  Matrix<T> features;   // (D x B): (combined + e0) / 2
  // Backward scratch.
  Matrix<T> d_combined, d_heads, dq, dk0, dv0, dko, dvo;
};

template <typename T>
class EgoAttention {
 public:
  // Offsets of the four (D x D) bias-free weights in the flat parameter vector.
  EgoAttention(int feature_size, int heads, int rows, int64_t query_offset, int64_t key_offset,
               int64_t value_offset, int64_t combine_offset);

  int feature_size() const { return feature_size_; }
  int heads() const { return heads_; }
  int rows() const { return rows_; }
  const Dense<T>& query() const { return query_; }
  const Dense<T>& key() const { return key_; }
  const Dense<T>& value() const { return value_; }
  const Dense<T>& combine() const { return combine_; }

  // Fills the cache; the result is cache->features, the weights cache->p.
  void Forward(const T* params, const Eigen::Ref<const Matrix<T>>& e0,
               const Eigen::Ref<const Matrix<T>>& eo, const uint8_t* present,
               EgoAttentionCache<T>* cache) const;

  // d_features: dL/d(features) (D x B). Adds the weight gradients into grad and writes dL/de0
  // (D x B) and dL/deo (D x (N-1)B) (both resized). REQUIRES: cache filled by Forward.
  void Backward(const T* params, const Eigen::Ref<const Matrix<T>>& e0,
                const Eigen::Ref<const Matrix<T>>& eo, const uint8_t* present,
                const Eigen::Ref<const Matrix<T>>& d_features, EgoAttentionCache<T>* cache,
                T* grad, Matrix<T>* d_e0, Matrix<T>* d_eo) const;

 private:
  int feature_size_;
  int heads_;
  int rows_;
  Dense<T> query_;
  Dense<T> key_;
  Dense<T> value_;
  Dense<T> combine_;
};

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_EGO_ATTENTION_H_
