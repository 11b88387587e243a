#include "common/sim/scripted_policy.h"

#include <cmath>

#include "common/sim/pymath.h"

namespace avdrl::sim {
namespace {

// IDMVehicle.DELTA, the default IDM exponent.
inline constexpr double kIdmDelta = 4.0;

}  // namespace

EgoAction IdmEgoAction(const HighwayEnv& env, double target_speed_mps) {
  const SimParams& p = env.params();
  const Traffic& t = env.traffic();
  const Vehicle& e = env.ego();
  const int kEgo = HighwayEnv::kEgo;
  const int leader = t.NeighbourVehicles(kEgo, e.lane).front;
  const double v0 = Clip(target_speed_mps, 0, p.speed_limit_mps);
  double accel = p.idm_comfort_accel_mps2 *
                 (1 - std::pow(std::max(e.speed_mps, 0.0) / std::abs(NotZero(v0)), kIdmDelta));
  if (leader != kNoVehicle) {
    const double ratio = t.DesiredGap(p, kEgo, leader) / NotZero(t.vehicles()[leader].x_m - e.x_m);
    accel -= p.idm_comfort_accel_mps2 * ratio * ratio;
  }
  const double steering = SteeringControl(p, e, e.lane);
  return {Clip(accel / p.max_accel_mps2, -1, 1), Clip(steering / p.max_steering_rad, -1, 1)};
}

}  // namespace avdrl::sim
