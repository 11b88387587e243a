#include "common/sim/spawn.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/sim/pymath.h"

namespace avdrl::sim {
namespace {

// create_random's default spacing: 12 m plus 1 s at the vehicle's speed.
inline constexpr double kSpacingBaseM = 12.0;
inline constexpr double kSpacingHeadwayS = 1.0;
// exp(-5/40 * lanes): denser lanes, closer vehicles.
inline constexpr double kSpacingLaneDecay = -5.0 / 40.0;
// The first vehicle is placed 3 offsets from the road start.
inline constexpr double kFirstVehicleOffsets = 3.0;
// Spacing jitter U(0.9, 1.1).
inline constexpr double kJitterMin = 0.9;
inline constexpr double kJitterMax = 1.1;

double PlaceAhead(const Traffic& traffic, double offset, Rng* rng) {
  double x0;
  if (traffic.size() == 0) {
    x0 = kFirstVehicleOffsets * offset;
  } else {
    x0 = -std::numeric_limits<double>::infinity();
    for (const Vehicle& v : traffic.vehicles()) x0 = std::max(x0, v.x_m);
  }
  x0 += offset * rng->Uniform(kJitterMin, kJitterMax);
  return x0;
}

}  // namespace

double SpawnOffset(const SimParams& p, double spacing, double speed_mps) {
  const double default_spacing = kSpacingBaseM + kSpacingHeadwayS * speed_mps;
  return spacing * default_spacing * std::exp(kSpacingLaneDecay * p.lanes_count);
}

double InitialLaneChangeTimer(const SimParams& p, double x_m, double y_m) {
  return PyMod((x_m + y_m) * kPi, p.lane_change_delay_s);
}

void SpawnHighway(const SimParams& p, Rng* rng, Traffic* traffic) {
  *traffic = Traffic(p);
  {
    const int lane = p.initial_lane_id >= 0 ? p.initial_lane_id
                                            : static_cast<int>(rng->Integer(p.lanes_count));
    const double speed = p.ego_initial_speed_mps;
    const double x0 = PlaceAhead(*traffic, SpawnOffset(p, p.ego_spacing, speed), rng);
    Vehicle ego;
    ego.kind = VehicleKind::kEgo;
    ego.x_m = x0;
    ego.y_m = p.LaneCenterY(lane);
    ego.speed_mps = speed;
    traffic->AddVehicle(p, ego);
  }
  const double npc_spacing = 1 / p.vehicles_density;
  for (int n = 0; n < p.vehicles_count; ++n) {
    const int lane = static_cast<int>(rng->Integer(p.lanes_count));
    const double speed = rng->Uniform(p.npc_speed_min_frac * p.speed_limit_mps,
                                      p.npc_speed_max_frac * p.speed_limit_mps);
    const double x0 = PlaceAhead(*traffic, SpawnOffset(p, npc_spacing, speed), rng);
    Vehicle v;
    v.kind = VehicleKind::kIdm;
    v.x_m = x0;
    v.y_m = p.LaneCenterY(lane);
    v.speed_mps = speed;
    v.target_speed_mps = speed;
    v.timer_s = InitialLaneChangeTimer(p, v.x_m, v.y_m);
    v.target_lane = -1;  // the spawn lane
    v.idm_delta = rng->Uniform(p.idm_delta_min, p.idm_delta_max);
    traffic->AddVehicle(p, v);
  }
  traffic->Reindex();
}

}  // namespace avdrl::sim
