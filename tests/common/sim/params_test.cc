#include "common/sim/params.h"

#include <cmath>

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace avdrl::sim {
namespace {

using ::testing::HasSubstr;

TEST(SimParams, DefaultsAreHighwayEnvs) {
  auto p = SimParams::FromProto(proto::SimConfig());
  ASSERT_TRUE(p.ok()) << p.status();
  EXPECT_EQ(p->lanes_count, 4);
  EXPECT_EQ(p->vehicles_count, 50);
  EXPECT_EQ(p->simulation_frequency_hz, 15);
  EXPECT_EQ(p->policy_frequency_hz, 1);
  EXPECT_EQ(p->frames, 15);
  EXPECT_EQ(p->duration_s, 40);
  EXPECT_EQ(p->length_m, 5);
  EXPECT_EQ(p->width_m, 2);
  EXPECT_NEAR(p->diagonal_m, 5.385164807, 1e-9);
  EXPECT_EQ(p->max_speed_mps, 40);
  EXPECT_EQ(p->min_speed_mps, -40);
  EXPECT_EQ(p->max_accel_mps2, 5);
  EXPECT_DOUBLE_EQ(p->max_steering_rad, M_PI / 4);
  EXPECT_DOUBLE_EQ(p->max_npc_steering_rad, M_PI / 3);
  EXPECT_DOUBLE_EQ(p->kp_a, 1 / 0.6);
  EXPECT_DOUBLE_EQ(p->kp_heading, 5.0);
  EXPECT_DOUBLE_EQ(p->kp_lateral, 1 / 0.6);
  EXPECT_DOUBLE_EQ(p->tau_pursuit_s, 0.1);
  EXPECT_EQ(p->idm_accel_max_mps2, 6);
  EXPECT_EQ(p->idm_comfort_accel_mps2, 3);
  EXPECT_EQ(p->idm_comfort_decel_mps2, 5);
  EXPECT_EQ(p->idm_distance_wanted_m, 10);
  EXPECT_EQ(p->idm_time_wanted_s, 1.5);
  EXPECT_NEAR(p->idm_two_sqrt_ab, 7.745966692, 1e-9);
  EXPECT_EQ(p->mobil_politeness, 0);
  EXPECT_EQ(p->mobil_min_accel_gain_mps2, 0.2);
  EXPECT_EQ(p->mobil_max_braking_imposed_mps2, 2);
  EXPECT_EQ(p->lane_change_delay_s, 1);
  EXPECT_EQ(p->perception_distance_m, 200);
  EXPECT_EQ(p->obs_x_range_m, 200);
  EXPECT_EQ(p->obs_y_range_m, 16);  // 4 lanes x 4 m
  EXPECT_EQ(p->obs_v_range_mps, 80);
}

TEST(SimParams, FramesIsTheFloorOfTheFrequencyRatio) {
  proto::SimConfig c;
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(2);
  auto p = SimParams::FromProto(c);
  ASSERT_TRUE(p.ok());
  EXPECT_EQ(p->frames, 7);  // 7 frames = 0.467 s per policy step, while the clock moves 0.5 s
  EXPECT_DOUBLE_EQ(p->policy_dt_s, 0.5);
}

TEST(SimParams, RejectsOutOfRangeValuesNamingTheField) {
  struct Case {
    void (*edit)(proto::SimConfig*);
    const char* field;
  };
  const Case cases[] = {
      {[](proto::SimConfig* c) { c->set_lanes_count(0); }, "lanes_count"},
      {[](proto::SimConfig* c) { c->set_vehicles_count(-1); }, "vehicles_count"},
      {[](proto::SimConfig* c) { c->set_policy_frequency_hz(30); }, "policy_frequency_hz"},
      {[](proto::SimConfig* c) { c->set_simulation_frequency_hz(0); }, "simulation_frequency_hz"},
      // Found by fuzz_config_text: the frames per policy step overflowed an int.
      {[](proto::SimConfig* c) { c->set_simulation_frequency_hz(1.5e69); }, "simulation_frequency_hz"},
      {[](proto::SimConfig* c) { c->set_simulation_frequency_hz(INFINITY); }, "simulation_frequency_hz"},
      {[](proto::SimConfig* c) { c->set_policy_frequency_hz(1e-300); }, "policy_frequency_hz"},
      {[](proto::SimConfig* c) { c->set_duration_s(1e300); }, "duration_s"},
      {[](proto::SimConfig* c) { c->set_duration_s(NAN); }, "duration_s"},
      {[](proto::SimConfig* c) { c->set_initial_lane_id(4); }, "initial_lane_id"},
      {[](proto::SimConfig* c) { c->set_idm_delta_min(5); }, "idm_delta_min"},
      {[](proto::SimConfig* c) { c->set_lane_change_delay_s(0); }, "lane_change_delay_s"},
      {[](proto::SimConfig* c) { c->mutable_paper_reward()->set_safe_gap_min_m(0); },
       "paper_reward.safe_gap_min_m"},
  };
  for (const Case& k : cases) {
    proto::SimConfig c;
    k.edit(&c);
    auto p = SimParams::FromProto(c);
    ASSERT_FALSE(p.ok()) << k.field;
    EXPECT_EQ(p.status().code(), absl::StatusCode::kInvalidArgument);
    EXPECT_THAT(p.status().message(), HasSubstr(std::string("SimConfig.") + k.field));
  }
}

}  // namespace
}  // namespace avdrl::sim
