// Everything that differs between model types (proto::Architecture), in one home:
// common/nn/architecture.cc defines each architecture's feature extractor -- its config fields,
// its tensors, its forward and backward, its cost, its description -- and the table that finds
// it. The rest of the network (the policy and value heads, log_std, the spec's checks) is shared:
// common/nn/model_spec.cc and common/nn/policy_net.cc call an architecture only through this
// header. A new model type is an enum value (proto/model.proto), a definition in architecture.cc
// and its ONNX graph (common/nn/onnx_export.cc); docs/architecture.md section 5 shows it.
#ifndef AVDRL_COMMON_NN_ARCHITECTURE_H_
#define AVDRL_COMMON_NN_ARCHITECTURE_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/nn/eigen.h"
#include "common/nn/layers.h"
#include "proto/model.pb.h"
#include "proto/train.pb.h"

namespace avdrl::nn {

// Orthogonal-init gain of the extractor's and the heads' hidden layers (SB3 ActorCriticPolicy
// with ortho_init: docs/training.md section 12.2).
extern const double kHiddenGain;

// The widest layer a config may ask for (generous; it only keeps typos from allocating
// gigabytes).
inline constexpr int kMaxLayerWidth = 4096;

// InvalidArgument "<prefix>.<field> must be in [lo, hi], got <value>" unless lo <= value <= hi.
absl::Status CheckFieldRange(const std::string& prefix, const char* field, int64_t value,
                             int64_t lo, int64_t hi);

// The offset of tensor `name` in a spec that ValidateModelSpec accepted (checked).
int64_t TensorOffset(const proto::ModelSpec& spec, const std::string& name);

// The dense layer "<name>.weight" (and "<name>.bias" when `bias`) of such a spec.
template <typename T>
Dense<T> MakeDense(const proto::ModelSpec& spec, const std::string& name, bool bias,
                   Activation act);

// Appends tensors to a spec's table at consecutive offsets (the flat parameter layout).
class TableBuilder {
 public:
  explicit TableBuilder(proto::ModelSpec* spec) : spec_(spec) {}

  // A dense layer's weight [in, out] and, if `bias`, its bias [out].
  void AddDense(const std::string& name, int in, int out, bool bias, double gain);
  // `hidden_layers` tanh layers of width `hidden` ("name.0", ...) and "name.out".
  void AddMlpHead(const std::string& name, int in, int hidden_layers, int hidden, int out,
                  double out_gain);
  void Add(const std::string& name, const std::vector<int64_t>& shape, proto::TensorRole role,
           double gain);
  int64_t offset() const { return offset_; }

 private:
  proto::ModelSpec* spec_;
  int64_t offset_ = 0;
};

// The state an extractor keeps between calls -- inference scratch, or what its training forward
// keeps for its backward. Each extractor derives its own.
struct ExtractorState {
  virtual ~ExtractorState() = default;
};

// Holds one extractor's state, created by the extractor on first use. A copy starts empty:
// scratch and caches are never shared between copies.
class ExtractorSlot {
 public:
  ExtractorSlot() = default;
  ExtractorSlot(const ExtractorSlot&) {}
  ExtractorSlot& operator=(const ExtractorSlot&) {
    state_.reset();
    return *this;
  }
  ExtractorSlot(ExtractorSlot&&) = default;
  ExtractorSlot& operator=(ExtractorSlot&&) = default;

  // The state as an S, made (default-constructed) when absent or of another type.
  template <typename S>
  S* Get() {
    if (dynamic_cast<S*>(state_.get()) == nullptr) state_ = std::make_unique<S>();
    return static_cast<S*>(state_.get());
  }

 private:
  std::unique_ptr<ExtractorState> state_;
};

// An architecture's feature extractor: observations (B x 35 row-major, the simulator's layout)
// to features (D x B), one column per sample, and (attention architectures) attention weights
// (H N x B, row h * N + j). Immutable after construction; thread-compatible.
template <typename T>
class Extractor {
 public:
  virtual ~Extractor() = default;

  // Inference of n samples: their features into *features (resized to D x n) and their
  // attention weights into `attention` (H N x n; not touched when the model has no heads).
  virtual void Infer(const T* params, const T* obs, int n, ExtractorSlot* scratch,
                     Matrix<T>* features, Eigen::Ref<Matrix<T>> attention) const = 0;

  // Training forward of a batch: keeps what Backward needs in *cache and returns the features
  // (D x B, inside the cache); the attention weights go into *attention (resized; 0 rows when the
  // model has none). The features and weights equal Infer's bit for bit.
  virtual const Matrix<T>& Forward(const T* params, const T* obs, int batch, ExtractorSlot* cache,
                                   Matrix<T>* attention) const = 0;

  // The features of the last Forward on `cache`, again.
  virtual const Matrix<T>& Features(ExtractorSlot* cache) const = 0;

  // Adds dL/dparams into grad for the loss's gradient d_features (D x B) with respect to the
  // features of the last Forward on `cache`.
  virtual void Backward(const T* params, const Matrix<T>& d_features, ExtractorSlot* cache,
                        T* grad) const = 0;
};

// A layer reading the observation directly (observation normalisation folds into it,
// common/rl/obs_normalizer.h): tensors "<prefix>.weight" [in, out] and "<prefix>.bias" [out].
struct ObservationLayer {
  std::string prefix;
  // all_rows: input i is observation number i (35 inputs, row i / 5); otherwise the layer reads
  // one row's 5 numbers, of row class `first_row` (0: the ego row, 1: the other rows).
  int first_row = 0;
  bool all_rows = false;
};

// One model type.
struct Architecture {
  proto::Architecture id;
  const char* name;  // the enum's name, "ARCH_MLP"

  // Checks the architecture's own ModelConfig fields (errors are InvalidArgument naming
  // "<prefix>.<field>") and sets them in *spec (feature_size is already checked and set; the
  // fields of other architectures stay 0).
  absl::Status (*configure)(const proto::ModelConfig& config, const std::string& prefix,
                            proto::ModelSpec* spec);
  // The inverse: the architecture's fields of a spec back into a config.
  void (*to_config)(const proto::ModelSpec& spec, proto::ModelConfig* config);
  // The extractor's tensors, the first in the table (the heads and log_std follow).
  void (*add_tensors)(const proto::ModelSpec& spec, TableBuilder* table);
  // The extractor's multiply-adds per sample in the forward pass, and the FLOPs its backward adds
  // in training (no gradient with respect to the observation): model_spec.h's counting rules.
  int64_t (*forward_macs)(const proto::ModelSpec& spec);
  int64_t (*backward_flops)(const proto::ModelSpec& spec);
  // "MLP baseline", "ego-attention (2 heads)"; and its sizes for a model summary
  // ("MLP hidden 64").
  std::string (*describe)(const proto::ModelSpec& spec);
  std::string (*describe_sizes)(const proto::ModelSpec& spec);
  // The layers that read the observation.
  std::vector<ObservationLayer> (*observation_layers)(const proto::ModelSpec& spec);
  // The extractor of a validated spec.
  std::unique_ptr<Extractor<float>> (*make_float)(const proto::ModelSpec& spec);
  std::unique_ptr<Extractor<double>> (*make_double)(const proto::ModelSpec& spec);
};

// The architecture with this id, or null.
const Architecture* FindArchitecture(proto::Architecture id);

// The names of every architecture, "ARCH_MLP or ARCH_EGO_ATTENTION", for error messages.
std::string ArchitectureNames();

// The extractor of a spec that ValidateModelSpec accepted.
template <typename T>
std::unique_ptr<Extractor<T>> MakeExtractor(const proto::ModelSpec& spec);

}  // namespace avdrl::nn

#endif  // AVDRL_COMMON_NN_ARCHITECTURE_H_
