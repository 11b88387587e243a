#include "common/nn/architecture.h"

#include <string>

#include "common/nn/model_spec.h"
#include "gtest/gtest.h"

namespace avdrl::nn {
namespace {

// A default config of the architecture (the proto's defaults for its sizes).
proto::ModelConfig ConfigOf(proto::Architecture id) {
  proto::ModelConfig c;
  c.set_architecture(id);
  if (id == proto::ARCH_EGO_ATTENTION) c.set_attention_heads(2);
  return c;
}

TEST(ArchitectureTest, EveryEnumValueHasOneDefinitionNamedAsTheEnum) {
  const google::protobuf::EnumDescriptor* e = proto::Architecture_descriptor();
  int defined = 0;
  for (int i = 0; i < e->value_count(); ++i) {
    const auto id = static_cast<proto::Architecture>(e->value(i)->number());
    const Architecture* a = FindArchitecture(id);
    if (id == proto::ARCH_UNSPECIFIED) {
      EXPECT_EQ(a, nullptr);
      continue;
    }
    ASSERT_NE(a, nullptr) << e->value(i)->name() << " has no definition in architecture.cc";
    ++defined;
    EXPECT_EQ(a->id, id);
    EXPECT_EQ(std::string(a->name), e->value(i)->name());
    EXPECT_NE(ArchitectureNames().find(a->name), std::string::npos);
    // Its spec builds, validates and names its observation layers with the right inputs.
    absl::StatusOr<proto::ModelSpec> spec = MakeModelSpec(ConfigOf(id));
    ASSERT_TRUE(spec.ok()) << spec.status();
    EXPECT_TRUE(ValidateModelSpec(*spec).ok());
    EXPECT_FALSE(a->describe(*spec).empty());
    const std::vector<ObservationLayer> layers = a->observation_layers(*spec);
    ASSERT_FALSE(layers.empty());
    for (const ObservationLayer& l : layers) {
      const proto::TensorInfo* w = FindTensor(*spec, l.prefix + ".weight");
      ASSERT_NE(w, nullptr) << l.prefix;
      EXPECT_EQ(w->shape(0), l.all_rows ? kObservationSize : kObservationColumns) << l.prefix;
      EXPECT_NE(FindTensor(*spec, l.prefix + ".bias"), nullptr) << l.prefix;
    }
    // The extractor's tensors come first, the heads' after them.
    EXPECT_EQ(spec->tensors(0).offset(), 0);
    EXPECT_EQ(spec->tensors(spec->tensors_size() - 1).name(), "log_std");
  }
  EXPECT_EQ(defined, e->value_count() - 1);
}

TEST(ArchitectureTest, AConfigWithoutAnArchitectureIsAClearError) {
  // ARCH_UNSPECIFIED (a config that names none) is the only value without a definition: the enum
  // is closed, so a value outside it cannot be set or parsed.
  proto::ModelConfig c;
  c.set_architecture(proto::ARCH_UNSPECIFIED);
  absl::StatusOr<proto::ModelSpec> spec = MakeModelSpec(c);
  ASSERT_FALSE(spec.ok());
  EXPECT_EQ(spec.status().message(), "model.architecture must be ARCH_MLP or ARCH_EGO_ATTENTION");
}

TEST(ArchitectureTest, AnotherArchitecturesSizesInASpecAreRejected) {
  // The tensors of an MLP spec do not depend on attention_heads, so only the size check finds it.
  proto::ModelSpec s = *MakeModelSpec(ConfigOf(proto::ARCH_MLP));
  s.set_attention_heads(2);
  const absl::Status st = ValidateModelSpec(s);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(st.message().find("attention_heads 2"), std::string::npos) << st;
  proto::ModelSpec t = *MakeModelSpec(ConfigOf(proto::ARCH_EGO_ATTENTION));
  t.set_mlp_hidden_size(64);
  EXPECT_NE(ValidateModelSpec(t).message().find("mlp_hidden_size 64"), std::string::npos)
      << ValidateModelSpec(t);
}

struct StateA : ExtractorState {
  int value = 0;
};
struct StateB : ExtractorState {};

TEST(ArchitectureTest, ExtractorSlotKeepsItsStateAndCopiesStartEmpty) {
  ExtractorSlot slot;
  StateA* a = slot.Get<StateA>();
  a->value = 7;
  EXPECT_EQ(slot.Get<StateA>(), a);
  EXPECT_EQ(slot.Get<StateA>()->value, 7);
  ExtractorSlot copy(slot);
  EXPECT_EQ(copy.Get<StateA>()->value, 0);  // a fresh state, not the original's
  EXPECT_EQ(slot.Get<StateA>()->value, 7);
  ExtractorSlot assigned;
  assigned.Get<StateA>()->value = 3;
  assigned = slot;
  EXPECT_EQ(assigned.Get<StateA>()->value, 0);
  ExtractorSlot moved(std::move(slot));
  EXPECT_EQ(moved.Get<StateA>()->value, 7);
  // Another type replaces the state.
  EXPECT_NE(moved.Get<StateB>(), nullptr);
  EXPECT_EQ(moved.Get<StateA>()->value, 0);
}

}  // namespace
}  // namespace avdrl::nn
