// LearnerMetrics and ActorMetrics: what a scrape shows for given hook calls.
#include "common/service/service_metrics.h"

#include <cmath>
#include <sstream>
#include <thread>

#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "prometheus/text_serializer.h"
#include "tests/common/service/http_client.h"

namespace avdrl::service {
namespace {

using namespace std::chrono_literals;
using ::testing::HasSubstr;
using testing::Sample;

std::map<std::string, double> Scrape(const prometheus::Collectable& c) {
  std::ostringstream out;
  prometheus::TextSerializer().Serialize(out, c.Collect());
  return testing::ParsePrometheus(out.str());
}

proto::Status SomeStatus() {
  proto::Status s;
  s.set_phase(proto::PHASE_PPO);
  s.set_version(12);
  s.set_env_steps(1536);
  s.set_target_env_steps(4096);
  s.set_steps_per_s(800);
  s.set_actors_alive(2);
  s.set_total_envs(4);
  s.set_free_envs(0);
  s.set_last_checkpoint_version(10);
  (*s.mutable_rejected())["stale"] = 3;
  (*s.mutable_rejected())["duplicate"] = 0;
  proto::ActorStatus* a = s.add_actors();
  a->set_actor_id(2);
  a->set_hostname("host2");
  a->set_num_envs(2);
  a->set_env_steps(768);
  a->set_version(12);
  a->set_last_heartbeat_age_s(0.1);
  return s;
}

TEST(LearnerMetricsTest, BeforeAnythingOnlyTheBasics) {
  LearnerMetrics m({});
  const auto s = Scrape(m);
  EXPECT_TRUE(Sample(s, "avdrl_learner_uptime_seconds").has_value());
  EXPECT_EQ(Sample(s, "avdrl_learner_curve_enabled"), 0);
  EXPECT_EQ(Sample(s, "avdrl_learner_updates_total"), 0);
  EXPECT_FALSE(Sample(s, "avdrl_learner_policy_version").has_value());
  EXPECT_FALSE(Sample(s, "avdrl_learner_last_update_timestamp_seconds").has_value());
  EXPECT_TRUE(m.Health().ok);  // starting
  EXPECT_FALSE(m.Ready().ok);
  EXPECT_THAT(m.Ready().message, HasSubstr("starting"));
}

TEST(LearnerMetricsTest, StatusAndUpdateRowsBecomeSamples) {
  LearnerMetrics m({});
  m.OnStatus(SomeStatus());
  std::map<std::string, double> row = {{"policy_loss", -0.02}, {"value_loss", 0.5}, {"approx_kl", 0.01},
                                       {"entropy", 2.8},      {"lag_min", 0},       {"lag_mean", 0.5},
                                       {"lag_max", 1},        {"ep_return_mean100", 17.5},
                                       {"crash_rate100", 0.25}, {"episodes", 3},    {"imitation_loss", NAN},
                                       {"envs_in_batch", 4}};
  m.OnUpdate(row);
  m.OnUpdate(row);
  const auto s = Scrape(m);
  EXPECT_EQ(Sample(s, "avdrl_learner_policy_version"), 12);
  EXPECT_EQ(Sample(s, "avdrl_learner_env_steps"), 1536);
  EXPECT_EQ(Sample(s, "avdrl_learner_steps_per_second"), 800);
  EXPECT_EQ(Sample(s, "avdrl_learner_actors_alive"), 2);
  EXPECT_EQ(Sample(s, "avdrl_learner_phase{phase=\"ppo\"}"), 1);
  EXPECT_EQ(Sample(s, "avdrl_learner_phase{phase=\"imitation\"}"), 0);
  EXPECT_EQ(Sample(s, "avdrl_learner_rejected_messages_total{reason=\"stale\"}"), 3);
  EXPECT_EQ(Sample(s, "avdrl_learner_rejected_messages_total{reason=\"duplicate\"}"), 0);
  EXPECT_EQ(Sample(s, "avdrl_learner_actor_env_steps{actor=\"2\",host=\"host2\"}"), 768);
  EXPECT_EQ(Sample(s, "avdrl_learner_last_checkpoint_version"), 10);
  EXPECT_EQ(Sample(s, "avdrl_learner_updates_total"), 2);
  EXPECT_EQ(Sample(s, "avdrl_learner_episodes_total"), 6);
  EXPECT_EQ(Sample(s, "avdrl_learner_loss{kind=\"policy\"}"), -0.02);
  EXPECT_EQ(Sample(s, "avdrl_learner_loss{kind=\"value\"}"), 0.5);
  EXPECT_FALSE(Sample(s, "avdrl_learner_loss{kind=\"imitation\"}").has_value());  // NaN: left out
  EXPECT_EQ(Sample(s, "avdrl_learner_approx_kl"), 0.01);
  EXPECT_EQ(Sample(s, "avdrl_learner_policy_lag{stat=\"max\"}"), 1);
  EXPECT_EQ(Sample(s, "avdrl_learner_episode_return{window=\"100\"}"), 17.5);
  EXPECT_EQ(Sample(s, "avdrl_learner_crash_rate{window=\"100\"}"), 0.25);
  EXPECT_EQ(Sample(s, "avdrl_learner_batch_envs"), 4);
  const double now = std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
  const std::optional<double> t = Sample(s, "avdrl_learner_last_update_timestamp_seconds");
  ASSERT_TRUE(t.has_value());
  EXPECT_LE(*t, now);
  EXPECT_GT(*t, now - 3600);
  EXPECT_TRUE(m.Ready().ok);
  EXPECT_TRUE(m.Health().ok);
}

TEST(LearnerMetricsTest, ADeadActorDisappearsFromTheSamples) {
  LearnerMetrics m({});
  m.OnStatus(SomeStatus());
  EXPECT_TRUE(Sample(Scrape(m), "avdrl_learner_actor_envs{actor=\"2\",host=\"host2\"}").has_value());
  proto::Status s = SomeStatus();
  s.clear_actors();
  s.set_actors_alive(0);
  m.OnStatus(s);
  EXPECT_FALSE(Sample(Scrape(m), "avdrl_learner_actor_envs{actor=\"2\",host=\"host2\"}").has_value());
}

TEST(LearnerMetricsTest, AStalledTrainingLoopFailsLiveness) {
  LearnerMetrics::Options o;
  o.stall_after = 1ms;
  LearnerMetrics m(o);
  m.OnStatus(SomeStatus());
  const auto deadline = std::chrono::steady_clock::now() + 5s;
  while (m.Health().ok && std::chrono::steady_clock::now() < deadline) std::this_thread::sleep_for(2ms);
  const HealthCheck h = m.Health();
  EXPECT_FALSE(h.ok);
  EXPECT_THAT(h.message, HasSubstr("has not reported"));
  m.OnStatus(SomeStatus());  // reporting again: may be healthy at once (1 ms is short)
  EXPECT_TRUE(m.Ready().ok);
}

TEST(LearnerMetricsTest, AuthCountsWhenCurveIsOn) {
  LearnerMetrics::Options o;
  o.auth = [] {
    CurveServer::Counts c;
    c.accepted = 4;
    c.refused_key = 2;
    c.failed_handshakes = 7;
    return c;
  };
  LearnerMetrics m(o);
  const auto s = Scrape(m);
  EXPECT_EQ(Sample(s, "avdrl_learner_curve_enabled"), 1);
  EXPECT_EQ(Sample(s, "avdrl_learner_auth_total{result=\"accepted\"}"), 4);
  EXPECT_EQ(Sample(s, "avdrl_learner_auth_total{result=\"refused_key\"}"), 2);
  EXPECT_EQ(Sample(s, "avdrl_learner_auth_total{result=\"failed_handshake\"}"), 7);
}

TEST(ActorMetricsTest, CountersAndReconnects) {
  ActorSample sample;
  ActorMetrics m([&] { return sample; });
  EXPECT_FALSE(m.Ready().ok);
  auto s = Scrape(m);
  EXPECT_EQ(Sample(s, "avdrl_actor_reconnects_total"), 0);
  EXPECT_EQ(Sample(s, "avdrl_actor_id"), 0);
  sample.actor_id = 3;
  sample.env_steps = 640;
  sample.chunks_sent = 20;
  sample.registrations = 3;
  sample.policy_version = 9;
  sample.envs = 2;
  sample.threads = 1;
  s = Scrape(m);
  EXPECT_TRUE(m.Ready().ok);
  EXPECT_EQ(Sample(s, "avdrl_actor_env_steps_total"), 640);
  EXPECT_EQ(Sample(s, "avdrl_actor_chunks_sent_total"), 20);
  EXPECT_EQ(Sample(s, "avdrl_actor_registrations_total"), 3);
  EXPECT_EQ(Sample(s, "avdrl_actor_reconnects_total"), 2);
  EXPECT_EQ(Sample(s, "avdrl_actor_policy_version"), 9);
  EXPECT_EQ(Sample(s, "avdrl_actor_envs"), 2);
  EXPECT_EQ(Sample(s, "avdrl_actor_id"), 3);
  EXPECT_TRUE(Sample(s, "avdrl_actor_steps_per_second").has_value());
}

}  // namespace
}  // namespace avdrl::service
