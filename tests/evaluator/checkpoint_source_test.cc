#include "evaluator/checkpoint_source.h"

#include <chrono>

#include "common/service/control_client.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

using std::chrono::milliseconds;

TEST(CheckpointSource, ParsesPathsAndLearnerSelectors) {
  absl::StatusOr<CheckpointSource> file = ParseCheckpointSource("runs/a/checkpoint.pb");
  ASSERT_TRUE(file.ok());
  EXPECT_FALSE(file->from_learner);
  EXPECT_EQ(file->path, "runs/a/checkpoint.pb");

  absl::StatusOr<CheckpointSource> plain = ParseCheckpointSource("tcp://10.0.0.2:5557");
  ASSERT_TRUE(plain.ok());
  EXPECT_TRUE(plain->from_learner);
  EXPECT_EQ(plain->endpoint, "tcp://10.0.0.2:5557");
  EXPECT_FALSE(plain->version.has_value());

  absl::StatusOr<CheckpointSource> latest = ParseCheckpointSource("tcp://host:5557@latest");
  ASSERT_TRUE(latest.ok());
  EXPECT_FALSE(latest->version.has_value());

  absl::StatusOr<CheckpointSource> v = ParseCheckpointSource("tcp://host:5557@120");
  ASSERT_TRUE(v.ok());
  EXPECT_EQ(v->version, 120);
  EXPECT_EQ(v->Describe(), "learner tcp://host:5557 (version 120)");
}

TEST(CheckpointSource, BadSourcesAreNamed) {
  for (const char* bad : {"tcp://host:5557@newest", "tcp://host:5557@-3", "tcp://host", "tcp://host:99999", ""}) {
    absl::StatusOr<CheckpointSource> s = ParseCheckpointSource(bad);
    EXPECT_EQ(s.status().code(), absl::StatusCode::kInvalidArgument) << bad;
  }
  EXPECT_NE(ParseCheckpointSource("tcp://h:1@newest").status().message().find("'newest'"),
            std::string::npos);
}

TEST(CheckpointSource, MissingCheckpointFile) {
  zmq::context_t ctx;
  absl::StatusOr<CheckpointSource> src = ParseCheckpointSource(test::TempDir("m") + "/nope.pb");
  ASSERT_TRUE(src.ok());
  absl::StatusOr<std::shared_ptr<const EvalPolicy>> p = LoadPolicy(*src, milliseconds(100));
  EXPECT_EQ(p.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(p.status().message().find("nope.pb' does not exist"), std::string::npos) << p.status();
}

TEST(CheckpointSource, LoadsAValidCheckpointFile) {
  const std::string path = test::TempDir("ok") + "/checkpoint.pb";
  ASSERT_TRUE(WriteBinaryProtoFile(path, test::MakeCheckpoint(2, 5, 42)).ok());
  zmq::context_t ctx;
  absl::StatusOr<std::shared_ptr<const EvalPolicy>> p =
      LoadPolicy(*ParseCheckpointSource(path), milliseconds(100));
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ((*p)->attention_heads(), 2);
  EXPECT_EQ((*p)->info().policy_version(), 42);
  EXPECT_EQ((*p)->info().path(), path);
  EXPECT_EQ((*p)->sim().lanes_count, 3);
  EXPECT_EQ((*p)->info().architecture(), "ego-attention (2 heads)");
}

TEST(CheckpointSource, SpecThatDoesNotValidateIsRefused) {
  proto::Checkpoint c = test::MakeCheckpoint(2);
  // A tensor of another shape than the sizes give: a checkpoint from different code.
  c.mutable_spec()->mutable_tensors(0)->set_shape(0, 6);
  absl::StatusOr<std::shared_ptr<EvalPolicy>> p = EvalPolicy::Create(c, "checkpoint 'x.pb'");
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(p.status().message().find("checkpoint 'x.pb': model spec does not validate"),
            std::string::npos)
      << p.status();
  proto::Checkpoint heads = test::MakeCheckpoint(2);
  heads.mutable_spec()->set_attention_heads(3);  // does not divide feature_size 16
  EXPECT_EQ(EvalPolicy::Create(heads, "c").status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(CheckpointSource, ParameterCountMismatchAndNonFiniteAreRefused) {
  proto::Checkpoint c = test::MakeCheckpoint(0);
  c.mutable_parameters()->RemoveLast();
  absl::StatusOr<std::shared_ptr<EvalPolicy>> p = EvalPolicy::Create(c, "c");
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(p.status().message().find("its model spec needs"), std::string::npos) << p.status();
  proto::Checkpoint nan = test::MakeCheckpoint(0);
  nan.set_parameters(3, std::nanf(""));
  p = EvalPolicy::Create(nan, "c");
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(p.status().message().find("parameter 3 is not finite"), std::string::npos);
}

TEST(CheckpointSource, NoSimConfigNeedsAnOverride) {
  proto::Checkpoint c = test::MakeCheckpoint(1);
  c.mutable_config()->clear_sim();
  EXPECT_EQ(EvalPolicy::Create(c, "c").status().code(), absl::StatusCode::kFailedPrecondition);
  absl::StatusOr<std::shared_ptr<EvalPolicy>> p = EvalPolicy::Create(c, "c", test::SmallSim(2));
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ((*p)->sim().duration_s, 2);
  proto::SimConfig bad = test::SmallSim();
  bad.set_lanes_count(0);
  EXPECT_EQ(EvalPolicy::Create(c, "c", bad).status().code(), absl::StatusCode::kInvalidArgument);
}

TEST(CheckpointPull, UnreachableLearnerHitsTheDeadline) {
  zmq::context_t ctx;
  const std::string endpoint = absl::StrCat("tcp://127.0.0.1:", test::FreePort());
  absl::StatusOr<std::shared_ptr<const EvalPolicy>> p =
      LoadPolicy(*ParseCheckpointSource(endpoint + "@latest"), milliseconds(300));
  EXPECT_EQ(p.status().code(), absl::StatusCode::kDeadlineExceeded) << p.status();
  EXPECT_NE(p.status().message().find(endpoint), std::string::npos) << p.status();
  EXPECT_NE(p.status().message().find("within 300 ms"), std::string::npos) << p.status();
}

TEST(CheckpointPull, SilentLearnerHitsTheDeadline) {
  test::FakeLearner learner([](const proto::Envelope&) { return std::nullopt; });
  zmq::context_t ctx;
  service::ControlClient client(&ctx, learner.endpoint());
  absl::StatusOr<proto::CheckpointReply> r = PullCheckpoint(&client, std::nullopt, milliseconds(300));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kDeadlineExceeded) << r.status();
  EXPECT_GE(learner.requests(), 1);
}

TEST(CheckpointPull, PullsLatestAndAVersionFromAFakeLearner) {
  std::vector<int64_t> asked;  // -1: latest
  std::mutex mu;
  test::FakeLearner learner([&](const proto::Envelope& req) -> std::optional<proto::Envelope> {
    proto::Envelope reply;
    if (!req.has_get_checkpoint()) return reply;
    const bool latest = !req.get_checkpoint().has_version();
    {
      std::lock_guard<std::mutex> lock(mu);
      asked.push_back(latest ? -1 : req.get_checkpoint().version());
    }
    const int64_t v = latest ? 9 : req.get_checkpoint().version();
    if (v != 9 && v != 4) {
      reply.mutable_error()->set_code(proto::Error::NOT_FOUND);
      reply.mutable_error()->set_message(absl::StrCat("no checkpoint of version ", v));
      return reply;
    }
    reply.mutable_checkpoint()->set_path(absl::StrCat("/runs/x/checkpoint-", v, ".pb"));
    *reply.mutable_checkpoint()->mutable_checkpoint() = test::MakeCheckpoint(2, 3, v);
    return reply;
  });
  zmq::context_t ctx;
  absl::StatusOr<std::shared_ptr<const EvalPolicy>> latest =
      LoadPolicy(*ParseCheckpointSource(learner.endpoint()), milliseconds(5000));
  ASSERT_TRUE(latest.ok()) << latest.status();
  EXPECT_EQ((*latest)->info().policy_version(), 9);
  EXPECT_EQ((*latest)->info().path(), "/runs/x/checkpoint-9.pb");
  EXPECT_EQ((*latest)->info().source(), learner.endpoint());

  absl::StatusOr<std::shared_ptr<const EvalPolicy>> v4 =
      LoadPolicy(*ParseCheckpointSource(learner.endpoint() + "@4"), milliseconds(5000));
  ASSERT_TRUE(v4.ok()) << v4.status();
  EXPECT_EQ((*v4)->info().policy_version(), 4);

  absl::StatusOr<std::shared_ptr<const EvalPolicy>> missing =
      LoadPolicy(*ParseCheckpointSource(learner.endpoint() + "@5"), milliseconds(5000));
  EXPECT_EQ(missing.status().code(), absl::StatusCode::kNotFound) << missing.status();
  EXPECT_NE(missing.status().message().find("no checkpoint of version 5"), std::string::npos);
  std::lock_guard<std::mutex> lock(mu);
  EXPECT_EQ(asked, (std::vector<int64_t>{-1, 4, 5}));
}

TEST(CheckpointPull, WrongReplyKindIsAnError) {
  test::FakeLearner learner([](const proto::Envelope&) -> std::optional<proto::Envelope> {
    proto::Envelope reply;
    reply.mutable_status()->set_version(3);
    return reply;
  });
  zmq::context_t ctx;
  service::ControlClient client(&ctx, learner.endpoint());
  absl::StatusOr<proto::CheckpointReply> r = PullCheckpoint(&client, std::nullopt, milliseconds(5000));
  EXPECT_EQ(r.status().code(), absl::StatusCode::kInternal) << r.status();
  EXPECT_NE(r.status().message().find("not a checkpoint"), std::string::npos);
}

TEST(CheckpointPull, PulledSpecMismatchIsRefused) {
  test::FakeLearner learner([](const proto::Envelope&) -> std::optional<proto::Envelope> {
    proto::Envelope reply;
    proto::Checkpoint c = test::MakeCheckpoint(2);
    c.mutable_spec()->set_parameter_count(c.spec().parameter_count() + 1);
    *reply.mutable_checkpoint()->mutable_checkpoint() = c;
    return reply;
  });
  zmq::context_t ctx;
  absl::StatusOr<std::shared_ptr<const EvalPolicy>> p =
      LoadPolicy(*ParseCheckpointSource(learner.endpoint()), milliseconds(5000));
  EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument) << p.status();
  EXPECT_NE(p.status().message().find("model spec does not validate"), std::string::npos);
}

}  // namespace
}  // namespace avdrl::evaluator
