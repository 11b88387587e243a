#include "common/sim/scenario.h"

#include <cmath>

#include "absl/strings/str_cat.h"
#include "common/sim/spawn.h"

namespace avdrl::sim {

proto::SimConfig ScenarioSimConfig(const proto::Scenario& s) {
  proto::SimConfig c = s.sim();
  if (s.has_lanes_count() || !c.has_lanes_count()) c.set_lanes_count(s.lanes_count());
  if (s.has_simulation_frequency_hz() || !c.has_simulation_frequency_hz()) {
    c.set_simulation_frequency_hz(s.simulation_frequency_hz());
  }
  if (s.has_policy_frequency_hz() || !c.has_policy_frequency_hz()) {
    c.set_policy_frequency_hz(s.policy_frequency_hz());
  }
  if (s.has_npc_collisions() || !c.has_npc_collisions()) c.set_npc_collisions(s.npc_collisions());
  return c;
}

absl::StatusOr<Traffic> TrafficFromScenario(const SimParams& p, const proto::Scenario& s) {
  if (s.vehicles_size() == 0) {
    return absl::InvalidArgumentError("scenario has no vehicles (vehicle 0 must be the EGO)");
  }
  Traffic traffic(p);
  for (int i = 0; i < s.vehicles_size(); ++i) {
    const proto::ScenarioVehicle& sv = s.vehicles(i);
    const std::string where = absl::StrCat("scenario vehicle ", i);
    const bool is_ego = sv.role() == proto::ScenarioVehicle::EGO;
    if (i == 0 && !is_ego) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": vehicle 0 must have role EGO"));
    }
    if (i > 0 && is_ego) {
      return absl::InvalidArgumentError(
          absl::StrCat(where, ": only vehicle 0 may have role EGO"));
    }
    const double nums[] = {sv.x_m(), sv.y_m(), sv.heading_rad(), sv.speed_mps(),
                           sv.target_speed_mps(), sv.idm_delta(), sv.lane_change_timer_s()};
    const char* names[] = {"x_m", "y_m", "heading_rad", "speed_mps", "target_speed_mps",
                           "idm_delta", "lane_change_timer_s"};
    // Finite and within bounds no scene comes near (the fuzzer's y_m = 4.7e120 once overflowed a
    // lane index): positions within 1e6 m, angles within 1e3 rad, speeds within 1e3 m/s, the IDM
    // exponent and lane-change timer within 1e3.
    const double bounds[] = {1e6, 1e6, 1e3, 1e3, 1e3, 1e3, 1e3};
    for (int k = 0; k < 7; ++k) {
      if (!std::isfinite(nums[k])) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": ", names[k], " is not finite"));
      }
      if (std::abs(nums[k]) > bounds[k]) {
        return absl::InvalidArgumentError(absl::StrCat(where, ": ", names[k], " = ", nums[k],
                                                       " is beyond +-", bounds[k]));
      }
    }
    if (sv.has_target_lane() && (sv.target_lane() < 0 || sv.target_lane() >= p.lanes_count)) {
      return absl::InvalidArgumentError(absl::StrCat(where, ": target_lane ", sv.target_lane(),
                                                     " is not a lane of a ", p.lanes_count,
                                                     "-lane road"));
    }
    Vehicle v;
    v.kind = is_ego ? VehicleKind::kEgo : VehicleKind::kIdm;
    v.x_m = sv.x_m();
    v.y_m = sv.y_m();
    v.heading_rad = sv.heading_rad();
    v.speed_mps = sv.speed_mps();
    v.crashed = sv.crashed();
    if (!is_ego) {
      // ControlledVehicle: target_speed or speed; IDMVehicle: timer or (x + y) pi mod 1.
      v.target_speed_mps = sv.target_speed_mps() != 0 ? sv.target_speed_mps() : sv.speed_mps();
      v.idm_delta = sv.idm_delta();
      v.timer_s = sv.has_lane_change_timer_s() ? sv.lane_change_timer_s()
                                               : InitialLaneChangeTimer(p, v.x_m, v.y_m);
      v.target_lane = sv.has_target_lane() ? sv.target_lane() : -1;
      v.enable_lane_change = sv.enable_lane_change();
    }
    traffic.AddVehicle(p, v);
  }
  traffic.Reindex();
  return traffic;
}

}  // namespace avdrl::sim
