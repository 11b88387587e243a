// learner::ValidateServiceConfig: every learner and actor setting is range-checked, infinities,
// NaN and sizes that would overflow further on included (each was once accepted and then aborted
// or misbehaved: a 2^31 KB buffer, an infinite timeout or heartbeat, a 1e-300 s progress interval).
#include <cmath>
#include <limits>
#include <string>

#include "common/rl/config.h"
#include "common/util/proto_io.h"
#include "gtest/gtest.h"
#include "learner/learner.h"

namespace avdrl::learner {
namespace {

std::string Error(const std::string& text) {
  proto::RunConfig c;
  const absl::Status p = ParseTextProto(text, "<test>", &c);
  EXPECT_TRUE(p.ok()) << p;
  return std::string(ValidateServiceConfig(c).message());
}

TEST(ServiceConfigTest, DefaultsPass) { EXPECT_EQ(Error(""), ""); }

TEST(ServiceConfigTest, OutOfRangeValuesNameTheField) {
  EXPECT_EQ(Error("learner { receive_buffer_kb: 2147483647 }"),
            "learner.receive_buffer_kb is invalid: must be in [4, 1048576], got 2147483647");
  EXPECT_EQ(Error("actor { send_buffer_kb: 2147483647 }"),
            "actor.send_buffer_kb is invalid: must be in [4, 1048576], got 2147483647");
  EXPECT_EQ(Error("actor { request_timeout_s: inf }"),
            "actor.request_timeout_s is invalid: must be in [0.01, 3600], got inf");
  EXPECT_EQ(Error("learner { heartbeat_interval_s: inf }"),
            "learner.heartbeat_interval_s is invalid: must be in [0.01, 3600], got inf");
  EXPECT_EQ(Error("learner { heartbeat_interval_s: nan }"),
            "learner.heartbeat_interval_s is invalid: must be in [0.01, 3600], got nan");
  EXPECT_EQ(Error("learner { progress_interval_s: 1e-300 }"),
            "learner.progress_interval_s is invalid: must be in [0.1, 86400], got 1e-300");
  EXPECT_EQ(Error("learner { linger_s: -1 }"), "learner.linger_s is invalid: must be in [0, 3600], got -1");
  EXPECT_EQ(Error("actor { reconnect_max_s: 1e9 }"),
            "actor.reconnect_max_s is invalid: must be in [0.01, 3600], got 1000000000");
  EXPECT_EQ(Error("learner { receive_hwm: 0 }"), "learner.receive_hwm is invalid: must be in [1, 1000000], got 0");
  EXPECT_EQ(Error("actor { inference_batch: -1 }"),
            "actor.inference_batch is invalid: must be in [0, 1048576], got -1");
  EXPECT_EQ(Error("learner { max_message_mb: 100000 }"),
            "learner.max_message_mb is invalid: must be in [1, 4096], got 100000");
}

TEST(RunConfigFiniteTest, EveryFloatingPointFieldMustBeFinite) {
  for (const char* text : {"sim { vehicles_density: inf }", "sim { paper_reward { weight_speed: nan } }",
                           "ppo { learning_rate: inf }", "model { log_std_init: -inf }",
                           "learner { health_stall_s: inf }"}) {
    proto::RunConfig c;
    ASSERT_TRUE(ParseTextProto(text, "<test>", &c).ok());
    const absl::Status s = rl::ValidateRunConfig(c);
    EXPECT_FALSE(s.ok()) << text;
    EXPECT_NE(s.message().find("must be finite"), std::string::npos) << text << ": " << s;
  }
  proto::RunConfig c;
  ASSERT_TRUE(ParseTextProto("sim { vehicles_density: inf }", "<test>", &c).ok());
  EXPECT_EQ(rl::ValidateRunConfig(c).message(), "sim.vehicles_density must be finite, got inf");
  // Finite but absurd: the simulator's own range.
  ASSERT_TRUE(ParseTextProto("sim { vehicles_density: 1e300 }", "<test>", &c).ok());
  EXPECT_NE(rl::ValidateRunConfig(c).message().find("vehicles_density"), std::string::npos);
}

}  // namespace
}  // namespace avdrl::learner
