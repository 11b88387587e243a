// PolicyNet: the actor-critic network of docs/model.md, the MLP baseline or the ego-attention
// model, over one flat parameter vector described by a ModelSpec.
//
//   features = extractor(observation)                   (D)
//   mean     = policy head(features)                    (action_dim), tanh hidden layers
//   value    = value head(features)                     (1), tanh hidden layers
//   log_std  = the log_std tensor (state-independent)   (action_dim)
//   attention weights (H x 7) for the ego-attention extractor.
//
// Two forwards with bit-identical results on the same parameters and observations:
//  * Infer (actors, the evaluator): no caches, a reusable scratch workspace, processed in chunks;
//  * Forward (the learner): keeps every activation for Backward.
// Both run the same per-element operations (DenseForward's fixed FMA chains, AttendOneSample), so a
// sample's outputs do not depend on the batch it is in, on the path, or on absent rows' contents.
//
// Thread safety: a PolicyNet is immutable after Create; concurrent calls are safe when each thread
// uses its own workspace/cache and gradient vector.
#ifndef AVDRL_COMMON_NN_POLICY_NET_H_
#define AVDRL_COMMON_NN_POLICY_NET_H_

#include <cstdint>
#include <memory>
#include <vector>

#include "common/nn/eigen.h"
#include "absl/status/statusor.h"
#include "common/nn/architecture.h"
#include "common/nn/layers.h"
#include "proto/model.pb.h"

namespace avdrl::nn {

// A batch's outputs. Column b belongs to sample b, so each matrix's memory is the row-major
// (B x ...) array a caller expects.
template <typename T>
struct PolicyOutputs {
  Matrix<T> mean;                          // (action_dim x B): B x action_dim row-major
  Matrix<T> value;                         // (1 x B)
  Eigen::Matrix<T, Eigen::Dynamic, 1> log_std;  // (action_dim)
  Matrix<T> attention;                     // (H N x B): B x H x N row-major; 0 rows for the MLP

  int batch() const { return static_cast<int>(mean.cols()); }
};

// Scratch of Infer; reuse it across calls to avoid allocations.
template <typename T>
struct InferenceWorkspace {
  Matrix<T> features, ping, pong;
  ExtractorSlot extractor;  // the architecture's own scratch
};

// What the training Forward keeps for Backward (and the backward's scratch).
template <typename T>
struct PolicyNetCache {
  ExtractorSlot extractor;  // the architecture's cache (common/nn/architecture.h)
  MlpCache<T> policy, value;
  PolicyOutputs<T> outputs;
  Matrix<T> d_features, d_features_value;
};

template <typename T>
class PolicyNet {
 public:
  // InvalidArgument if the spec is not one MakeModelSpec builds (ValidateModelSpec).
  static absl::StatusOr<PolicyNet> Create(const proto::ModelSpec& spec);

  const proto::ModelSpec& spec() const { return spec_; }
  int64_t num_params() const { return spec_.parameter_count(); }
  int attention_heads() const { return spec_.attention_heads(); }
  int action_dim() const { return spec_.action_dim(); }
  int64_t log_std_offset() const { return log_std_offset_; }

  // Inference forward. obs: batch x 35 row-major (the simulator's layout). Resizes *out.
  // REQUIRES: params has num_params() elements; batch >= 0.
  void Infer(const T* params, const T* obs, int batch, InferenceWorkspace<T>* ws,
             PolicyOutputs<T>* out) const;

  // Training forward: cache->outputs gets exactly Infer's results.
  void Forward(const T* params, const T* obs, int batch, PolicyNetCache<T>* cache) const;

  // Backward of the last Forward on `cache`: d_mean (action_dim x B) and d_value (1 x B) are the
  // loss's gradients with respect to the outputs. Adds dL/dparams into grad (num_params()
  // elements, the parameter layout), except for log_std, whose gradient the loss adds itself.
  void Backward(const T* params, const Eigen::Ref<const Matrix<T>>& d_mean,
                const Eigen::Ref<const Matrix<T>>& d_value, PolicyNetCache<T>* cache,
                T* grad) const;

 private:
  PolicyNet(proto::ModelSpec spec, std::shared_ptr<const Extractor<T>> extractor, Mlp<T> policy,
            Mlp<T> value, int64_t log_std_offset);

  void InferChunk(const T* params, const T* obs, int offset, int n, InferenceWorkspace<T>* ws,
                  PolicyOutputs<T>* out) const;
  void InferHead(const T* params, const Mlp<T>& head, const Matrix<T>& features,
                 InferenceWorkspace<T>* ws, Eigen::Ref<Matrix<T>> out) const;

  proto::ModelSpec spec_;
  std::shared_ptr<const Extractor<T>> extractor_;  // immutable, so copies share it
  Mlp<T> policy_;
  Mlp<T> value_;
  int64_t log_std_offset_;
};

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_POLICY_NET_H_
