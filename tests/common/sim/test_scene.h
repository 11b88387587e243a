// Hand-built scenes for the simulator tests.
#ifndef AVDRL_TESTS_COMMON_SIM_TEST_SCENE_H_
#define AVDRL_TESTS_COMMON_SIM_TEST_SCENE_H_

#include <initializer_list>

#include "common/sim/params.h"
#include "common/sim/traffic.h"
#include "gtest/gtest.h"
#include "proto/sim.pb.h"

namespace avdrl::sim::testing {

// The paper preset's parameters (3 lanes, 15 Hz / 5 Hz) unless overridden.
inline SimParams PaperParams(int lanes = 3) {
  proto::SimConfig c;
  c.set_lanes_count(lanes);
  c.set_simulation_frequency_hz(15);
  c.set_policy_frequency_hz(5);
  auto p = SimParams::FromProto(c);
  EXPECT_TRUE(p.ok()) << p.status();
  return *p;
}

struct V {
  double x, y, speed;
  VehicleKind kind = VehicleKind::kIdm;
  double heading = 0;
  int target_lane = -1;
  double target_speed = 0;  // 0: the initial speed
  double timer = 0.5;
};

inline Vehicle MakeVehicle(const V& s) {
  Vehicle v;
  v.kind = s.kind;
  v.x_m = s.x;
  v.y_m = s.y;
  v.speed_mps = s.speed;
  v.heading_rad = s.heading;
  v.target_lane = s.target_lane;
  v.target_speed_mps = s.target_speed != 0 ? s.target_speed : s.speed;
  v.timer_s = s.timer;
  return v;
}

inline Traffic MakeScene(const SimParams& p, std::initializer_list<V> vehicles) {
  Traffic t(p);
  for (const V& s : vehicles) t.AddVehicle(p, MakeVehicle(s));
  t.Reindex();
  return t;
}

inline V Ego(double x, double y, double speed) { return V{x, y, speed, VehicleKind::kEgo}; }

}  // namespace avdrl::sim::testing

#endif  // AVDRL_TESTS_COMMON_SIM_TEST_SCENE_H_
