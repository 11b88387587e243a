// The ONNX export (common/nn/onnx_export.h): the graph's interface, the parameters it carries, the
// C++ ONNX checker, and errors. The runtime comparison is onnx_export_test.sh.
#include "common/nn/onnx_export.h"

#include <map>
#include <numeric>

#include "common/nn/init.h"
#include "common/nn/model_spec.h"
#include "gtest/gtest.h"
#include "onnx/checker.h"

namespace avdrl::nn {
namespace {

proto::ModelSpec Spec(int heads) {
  proto::ModelConfig m;
  m.set_architecture(heads > 0 ? proto::ARCH_EGO_ATTENTION : proto::ARCH_MLP);
  if (heads > 0) m.set_attention_heads(heads);
  absl::StatusOr<proto::ModelSpec> spec = MakeModelSpec(m);
  EXPECT_TRUE(spec.ok()) << spec.status();
  return *spec;
}

std::vector<int64_t> Dims(const onnx::ValueInfoProto& v) {
  std::vector<int64_t> d;
  for (const auto& dim : v.type().tensor_type().shape().dim()) d.push_back(dim.has_dim_param() ? -1 : dim.dim_value());
  return d;
}

TEST(OnnxExport, EveryModelHasTheDocumentedInterfaceAndPassesTheChecker) {
  for (int heads : {0, 1, 2, 4}) {
    SCOPED_TRACE(heads);
    const proto::ModelSpec spec = Spec(heads);
    const std::vector<float> params = InitialParameters(spec, 5);
    absl::StatusOr<onnx::ModelProto> model = ExportOnnx(spec, params.data(), "test");
    ASSERT_TRUE(model.ok()) << model.status();
    EXPECT_NO_THROW(onnx::checker::check_model(*model));
    ASSERT_EQ(model->opset_import_size(), 1);
    EXPECT_EQ(model->opset_import(0).version(), kOnnxOpset);
    const onnx::GraphProto& g = model->graph();
    ASSERT_EQ(g.input_size(), 1);
    EXPECT_EQ(g.input(0).name(), "obs");
    EXPECT_EQ(Dims(g.input(0)), (std::vector<int64_t>{-1, 7, 5}));
    std::map<std::string, std::vector<int64_t>> outputs;
    for (const auto& o : g.output()) outputs[o.name()] = Dims(o);
    EXPECT_EQ(outputs["mean"], (std::vector<int64_t>{-1, 2}));
    EXPECT_EQ(outputs["log_std"], (std::vector<int64_t>{-1, 2}));
    EXPECT_EQ(outputs["value"], (std::vector<int64_t>{-1, 1}));
    if (heads > 0) {
      EXPECT_EQ(outputs["attention"], (std::vector<int64_t>{-1, heads, 7}));
    } else {
      EXPECT_EQ(outputs.count("attention"), 0u);
    }
    // Every parameter is in the graph once, as its spec tensor, with its values.
    int64_t carried = 0;
    for (const onnx::TensorProto& t : g.initializer()) {
      if (t.name().rfind("param.", 0) != 0) continue;
      const std::string name = t.name().substr(6);
      const proto::TensorInfo* info = nullptr;
      for (const proto::TensorInfo& i : spec.tensors()) {
        if (i.name() == name) info = &i;
      }
      ASSERT_NE(info, nullptr) << name;
      ASSERT_EQ(t.float_data_size(), std::accumulate(info->shape().begin(), info->shape().end(), int64_t{1},
                                                     std::multiplies<int64_t>()));
      for (int k = 0; k < t.float_data_size(); ++k) ASSERT_EQ(t.float_data(k), params[info->offset() + k]) << name;
      carried += t.float_data_size();
    }
    EXPECT_EQ(carried, spec.parameter_count());
  }
}

TEST(OnnxExport, ABrokenSpecIsAnError) {
  proto::ModelSpec spec = Spec(2);
  const std::vector<float> params = InitialParameters(spec, 5);
  spec.mutable_tensors(3)->set_name("renamed");
  absl::StatusOr<onnx::ModelProto> model = ExportOnnx(spec, params.data());
  EXPECT_EQ(model.status().code(), absl::StatusCode::kInvalidArgument) << model.status();
}

}  // namespace
}  // namespace avdrl::nn
