#include "common/nn/onnx_export.h"

#include <cmath>
#include <map>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/nn/model_spec.h"

namespace avdrl::nn {
namespace {

// Builds the graph node by node; every value gets a fresh name.
class Graph {
 public:
  Graph(onnx::GraphProto* g, const proto::ModelSpec& spec, const float* params)
      : g_(g), spec_(spec), params_(params) {
    for (const proto::TensorInfo& t : spec.tensors()) tensors_[t.name()] = &t;
  }

  absl::Status status() const { return status_; }

  // A parameter tensor of the spec as an initializer (its shape as listed: [in, out] or [out]).
  std::string Param(const std::string& name) {
    auto it = tensors_.find(name);
    if (it == tensors_.end()) {
      if (status_.ok()) status_ = absl::InvalidArgumentError(absl::StrCat("the model spec has no tensor '", name, "'"));
      return name;
    }
    const proto::TensorInfo& t = *it->second;
    const std::string init_name = "param." + name;  // apart from the outputs' names ("log_std")
    onnx::TensorProto* init = g_->add_initializer();
    init->set_name(init_name);
    init->set_data_type(onnx::TensorProto::FLOAT);
    int64_t n = 1;
    for (int64_t d : t.shape()) {
      init->add_dims(d);
      n *= d;
    }
    init->mutable_float_data()->Add(params_ + t.offset(), params_ + t.offset() + n);
    return init_name;
  }
  std::string Floats(const std::vector<int64_t>& dims, const std::vector<float>& values) {
    const std::string name = Fresh("const");
    onnx::TensorProto* init = g_->add_initializer();
    init->set_name(name);
    init->set_data_type(onnx::TensorProto::FLOAT);
    for (int64_t d : dims) init->add_dims(d);
    init->mutable_float_data()->Add(values.begin(), values.end());
    return name;
  }
  std::string Ints(const std::vector<int64_t>& values) {
    const std::string name = Fresh("shape");
    onnx::TensorProto* init = g_->add_initializer();
    init->set_name(name);
    init->set_data_type(onnx::TensorProto::INT64);
    init->add_dims(static_cast<int64_t>(values.size()));
    init->mutable_int64_data()->Add(values.begin(), values.end());
    return name;
  }
  std::string ScalarInt(int64_t v) {
    const std::string name = Fresh("index");
    onnx::TensorProto* init = g_->add_initializer();
    init->set_name(name);
    init->set_data_type(onnx::TensorProto::INT64);
    init->add_int64_data(v);
    return name;
  }

  onnx::NodeProto* Node(const std::string& op, const std::vector<std::string>& inputs, std::string output = "") {
    onnx::NodeProto* n = g_->add_node();
    n->set_op_type(op);
    n->set_name(Fresh(op));
    for (const std::string& i : inputs) n->add_input(i);
    n->add_output(output.empty() ? Fresh(op + "_out") : output);
    return n;
  }
  std::string Op(const std::string& op, const std::vector<std::string>& inputs, std::string output = "") {
    return Node(op, inputs, std::move(output))->output(0);
  }
  static void IntAttr(onnx::NodeProto* n, const std::string& name, int64_t v) {
    onnx::AttributeProto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INT);
    a->set_i(v);
  }
  static void IntsAttr(onnx::NodeProto* n, const std::string& name, const std::vector<int64_t>& v) {
    onnx::AttributeProto* a = n->add_attribute();
    a->set_name(name);
    a->set_type(onnx::AttributeProto::INTS);
    for (int64_t x : v) a->add_ints(x);
  }

  // x W + b (b optional), with the spec's [in, out] weight.
  std::string Dense(const std::string& x, const std::string& layer, bool bias = true) {
    std::string y = Op("MatMul", {x, Param(layer + ".weight")});
    return bias ? Op("Add", {y, Param(layer + ".bias")}) : y;
  }
  // The spec's MLP head: hidden layers with tanh, then the output layer.
  std::string Head(const std::string& features, const std::string& name, const std::string& output) {
    std::string h = features;
    for (int l = 0; l < spec_.head_hidden_layers(); ++l) h = Op("Tanh", {Dense(h, absl::StrCat(name, ".", l))});
    std::string y = Op("MatMul", {h, Param(name + ".out.weight")});
    return Op("Add", {y, Param(name + ".out.bias")}, output);
  }

 private:
  std::string Fresh(const std::string& base) { return absl::StrCat(base, "_", next_++); }

  onnx::GraphProto* g_;
  const proto::ModelSpec& spec_;
  const float* params_;
  std::map<std::string, const proto::TensorInfo*> tensors_;
  int next_ = 0;
  absl::Status status_;
};

void AddTensorValue(onnx::ValueInfoProto* v, const std::string& name, const std::vector<std::string>& dims_symbolic,
                    const std::vector<int64_t>& dims) {
  v->set_name(name);
  onnx::TypeProto::Tensor* t = v->mutable_type()->mutable_tensor_type();
  t->set_elem_type(onnx::TensorProto::FLOAT);
  for (size_t i = 0; i < dims.size(); ++i) {
    onnx::TensorShapeProto::Dimension* d = t->mutable_shape()->add_dim();
    if (!dims_symbolic[i].empty()) {
      d->set_dim_param(dims_symbolic[i]);
    } else {
      d->set_dim_value(dims[i]);
    }
  }
}

}  // namespace

absl::StatusOr<onnx::ModelProto> ExportOnnx(const proto::ModelSpec& spec, const float* params, const std::string& doc) {
  if (absl::Status s = ValidateModelSpec(spec); !s.ok()) {
    return absl::InvalidArgumentError(absl::StrCat("model spec does not validate: ", s.message()));
  }
  const int rows = spec.observation_rows(), cols = spec.observation_columns();
  const bool attention = spec.architecture() == proto::ARCH_EGO_ATTENTION;
  const int heads = attention ? spec.attention_heads() : 0;
  const int d = spec.feature_size();

  onnx::ModelProto model;
  model.set_ir_version(8);  // ONNX 1.10-1.12's IR
  model.set_producer_name("avdrl");
  model.set_producer_version("1");
  model.set_doc_string(doc);
  onnx::OperatorSetIdProto* opset = model.add_opset_import();
  opset->set_domain("");
  opset->set_version(kOnnxOpset);
  onnx::GraphProto* g = model.mutable_graph();
  g->set_name(attention ? absl::StrCat("avdrl_ego_attention_", heads, "h") : "avdrl_mlp");
  AddTensorValue(g->add_input(), "obs", {"N", "", ""}, {0, rows, cols});
  Graph b(g, spec, params);

  std::string features;
  if (!attention) {
    // 4.1: the 35 numbers through two ReLU layers.
    const std::string x = b.Op("Reshape", {"obs", b.Ints({-1, rows * cols})});
    features = b.Op("Relu", {b.Dense(b.Op("Relu", {b.Dense(x, "extractor.0")}), "extractor.1")});
  } else {
    // 4.2: embeddings, the ego's query over every row, masked softmax, heads combined.
    const int dh = d / heads;
    auto embed = [&](const std::string& x, const std::string& name) {
      return b.Op("Relu", {b.Dense(b.Op("Relu", {b.Dense(x, name + ".0")}), name + ".1")});
    };
    onnx::NodeProto* ego_row = b.Node("Gather", {"obs", b.ScalarInt(0)});
    Graph::IntAttr(ego_row, "axis", 1);
    const std::string e0 = embed(ego_row->output(0), "ego_embedding");               // [N, D]
    const std::string others_rows =
        b.Op("Slice", {"obs", b.Ints({1}), b.Ints({rows}), b.Ints({1})});           // [N, 6, 5]
    const std::string eo = embed(others_rows, "others_embedding");                    // [N, 6, D]
    const std::string e0_row = b.Op("Unsqueeze", {e0, b.Ints({1})});                  // [N, 1, D]
    onnx::NodeProto* cat = b.Node("Concat", {e0_row, eo});
    Graph::IntAttr(cat, "axis", 1);
    const std::string e = cat->output(0);                                             // [N, 7, D]
    const std::string q = b.Op("Reshape", {b.Dense(e0, "attention.query", false), b.Ints({-1, heads, 1, dh})});
    const std::string k = b.Op("Reshape", {b.Dense(e, "attention.key", false), b.Ints({-1, rows, heads, dh})});
    const std::string v = b.Op("Reshape", {b.Dense(e, "attention.value", false), b.Ints({-1, rows, heads, dh})});
    onnx::NodeProto* kt = b.Node("Transpose", {k});
    Graph::IntsAttr(kt, "perm", {0, 2, 3, 1});                                        // [N, H, dh, 7]
    onnx::NodeProto* vt = b.Node("Transpose", {v});
    Graph::IntsAttr(vt, "perm", {0, 2, 1, 3});                                        // [N, H, 7, dh]
    const std::string scores = b.Op(
        "Div", {b.Op("MatMul", {q, kt->output(0)}), b.Floats({}, {std::sqrt(static_cast<float>(dh))})});  // [N, H, 1, 7]
    onnx::NodeProto* presence = b.Node("Gather", {"obs", b.ScalarInt(spec.presence_column())});
    Graph::IntAttr(presence, "axis", 2);                                              // [N, 7]
    const std::string absent = b.Op("Less", {presence->output(0), b.Floats({}, {spec.presence_threshold()})});
    const std::string mask = b.Op("Unsqueeze", {absent, b.Ints({1, 2})});             // [N, 1, 1, 7]
    const std::string masked = b.Op("Where", {mask, b.Floats({}, {-1e9f}), scores});
    onnx::NodeProto* soft = b.Node("Softmax", {masked});
    Graph::IntAttr(soft, "axis", -1);
    const std::string p = soft->output(0);                                            // [N, H, 1, 7]
    const std::string out = b.Op("Reshape", {b.Op("MatMul", {p, vt->output(0)}), b.Ints({-1, d})});  // [N, D]
    const std::string combined = b.Dense(out, "attention.combine", false);
    features = b.Op("Div", {b.Op("Add", {combined, e0}), b.Floats({}, {2.0f})});
    b.Op("Reshape", {p, b.Ints({-1, heads, rows})}, "attention");
  }
  // 4.3: the heads.
  b.Head(features, "policy", "mean");
  b.Head(features, "value", "value");
  // log_std, repeated for every sample: Expand([1, 2]) to [N, 2].
  const std::string n = b.Op("Slice", {b.Op("Shape", {"obs"}), b.Ints({0}), b.Ints({1}), b.Ints({0})});
  onnx::NodeProto* shape = b.Node("Concat", {n, b.Ints({spec.action_dim()})});
  Graph::IntAttr(shape, "axis", 0);
  const std::string log_std = b.Op("Reshape", {b.Param("log_std"), b.Ints({1, spec.action_dim()})});
  b.Op("Expand", {log_std, shape->output(0)}, "log_std");
  if (!b.status().ok()) return b.status();

  AddTensorValue(g->add_output(), "mean", {"N", ""}, {0, spec.action_dim()});
  AddTensorValue(g->add_output(), "log_std", {"N", ""}, {0, spec.action_dim()});
  AddTensorValue(g->add_output(), "value", {"N", ""}, {0, 1});
  if (attention) AddTensorValue(g->add_output(), "attention", {"N", "", ""}, {0, heads, rows});
  return model;
}

}  // namespace avdrl::nn
