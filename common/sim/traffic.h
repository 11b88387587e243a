// The traffic scene of a straight multi-lane highway: vehicles, their lanes, the neighbour search,
// IDM + MOBIL decisions, the kinematic bicycle step and collisions. A port of highway-env's Road,
// Vehicle, ControlledVehicle and IDMVehicle (docs/simulator.md sections 2-8).
//
// Immutable parameters (SimParams) are kept apart from the mutable, copyable state (Traffic), so a
// scene can be branched by copying it. Nothing here draws random numbers; spawning is in spawn.h.
//
// Thread safety: a Traffic is a plain value; distinct objects may be used from distinct threads.
#ifndef AVDRL_COMMON_SIM_TRAFFIC_H_
#define AVDRL_COMMON_SIM_TRAFFIC_H_

#include <cstdint>
#include <vector>

#include "common/sim/params.h"

namespace avdrl::sim {

inline constexpr int kNoVehicle = -1;

enum class VehicleKind : uint8_t {
  kEgo,  // highway-env's plain kinematic Vehicle, driven by a stored action
  kIdm,  // IDMVehicle: IDM longitudinal control, MOBIL lane changes
};

// One vehicle's full state. Units: metres, radians, m/s, m/s^2, seconds.
struct Vehicle {
  VehicleKind kind = VehicleKind::kIdm;
  double x_m = 0;          // position along the road
  double y_m = 0;          // position across the road (lane k centred at k * lane width)
  double heading_rad = 0;  // never wrapped
  double speed_mps = 0;    // signed
  double steering_rad = 0; // stored action; for the ego it is held for a whole policy step
  double accel_mps2 = 0;
  int lane = 0;            // closest lane index, refreshed after every step
  bool crashed = false;
  bool has_impact = false; // a predicted collision's push, applied (and cleared) on the next step
  double impact_x_m = 0;
  double impact_y_m = 0;
  bool check_collisions = true;
  // IDM / MOBIL state (unused for the ego).
  double target_speed_mps = 0;
  double idm_delta = 4;
  double timer_s = 0;
  int target_lane = 0;
  bool enable_lane_change = true;
  // cos and sin of heading_rad, kept in step with it (velocity = speed * direction).
  double cos_h = 1;
  double sin_h = 0;

  double vx() const { return speed_mps * cos_h; }
  double vy() const { return speed_mps * sin_h; }
};

// The mutable scene. Vehicle 0 is the ego when there is one (controlled vehicles come first).
class Traffic {
 public:
  Traffic() = default;
  explicit Traffic(const SimParams& params)
      : lanes_(params.lanes_count),
        lane_width_m_(params.lane_width_m),
        road_length_m_(params.road_length_m) {}

  // Adds a vehicle: computes its closest lane and direction; for an IDM vehicle a target lane < 0 is
  // replaced by that lane. Call Reindex() after the last AddVehicle and before acting.
  void AddVehicle(const SimParams& params, Vehicle v);
  void Clear() {
    vehicles_.clear();
    Reindex();
  }

  const std::vector<Vehicle>& vehicles() const { return vehicles_; }
  std::vector<Vehicle>& mutable_vehicles() { return vehicles_; }
  int size() const { return static_cast<int>(vehicles_.size()); }

  // Rebuilds the per-lane ordered membership used by the neighbour search. Called by Step(); call
  // it yourself after editing positions through mutable_vehicles().
  void Reindex();

  // Road.neighbour_vehicles(vehicle, lane): the vehicle ahead (smallest s >= the vehicle's s; on a
  // tie the later one in list order) and behind (largest s < the vehicle's s; on a tie the earlier)
  // among vehicles within lane_width/2 + 1 m of the lane centre. No distance limit. kNoVehicle when
  // there is none. REQUIRES: 0 <= lane < lanes_count.
  struct Neighbours {
    int front = kNoVehicle;
    int rear = kNoVehicle;
  };
  Neighbours NeighbourVehicles(int vehicle, int lane) const;

  // Road.act(): every IDM vehicle decides its controls, in list order. The ego keeps its action.
  void Act(const SimParams& params);

  // Road.step(dt): every vehicle integrates the bicycle model, then collisions are handled for every
  // pair i < j in list order (one-step prediction, impulse, crashed flags). Reindexes.
  void Step(const SimParams& params, double dt_s);

  // IDMVehicle.acceleration(ego_vehicle=v, front_vehicle=front) with `caller`'s IDM exponent, as
  // highway-env evaluates it for prediction. v may be kNoVehicle (then 0), front may be kNoVehicle.
  double IdmAcceleration(const SimParams& params, int caller, int v, int front) const;

  // IDMVehicle.desired_gap(v, front). REQUIRES: both are valid indices.
  double DesiredGap(const SimParams& params, int v, int front) const;

  // Sum over lanes of their member counts (a vehicle mid lane change counts in two lanes).
  int lane_membership_size() const;

 private:
  struct LaneEntry {
    double x_m;
    int vehicle;
  };

  // IDM's free-road term 1 - (v / v0)^delta of vehicle v (not kNoVehicle) with caller's delta,
  // and the acceleration built from it: IdmAcceleration(caller, v, front) ==
  // IdmFromFreeTerm(v, front, FreeRoadTerm(caller, v)) bit for bit. Within one Act phase no speed
  // changes, so the term is computed once per (caller, v) where highway-env computes it repeatedly.
  double FreeRoadTerm(const SimParams& params, int caller, int v) const;
  double IdmFromFreeTerm(const SimParams& params, int v, int front, double free_term) const;

  // MOBIL's old-lane terms, the same for both candidate lanes; computed on first use.
  struct OldLaneTerms {
    bool known = false;
    double self_a = 0, old_following_a = 0, old_following_pred_a = 0;
  };

  void ActIdm(const SimParams& params, int i);
  void ChangeLanePolicy(const SimParams& params, int i, double self_free_term);
  bool Mobil(const SimParams& params, int i, int candidate_lane, double self_free_term,
             OldLaneTerms* old_terms) const;
  void HandleCollisions(const SimParams& params, double dt_s);
  void SortOrder();
  // The per-lane member lists from order_ (REQUIRES: order_ sorted and sized).
  void RebuildLanes();

  std::vector<Vehicle> vehicles_;
  std::vector<std::vector<LaneEntry>> lanes_;  // per lane, members sorted by (x, vehicle index)
  std::vector<int> order_;                     // all vehicles sorted by (x, index)
  std::vector<std::pair<int, int>> pairs_;     // scratch: candidate collision pairs
  double lane_width_m_ = 4;
  double road_length_m_ = 10000;
};

// get_closest_lane_index with the heading term: argmin over lanes of highway-env's
// distance_with_heading, the first minimum winning.
int ClosestLane(const SimParams& params, double x_m, double y_m, double heading_rad);

// AbstractLane.on_lane(position, margin) on lane k of the straight road.
bool OnLane(const SimParams& params, int lane, double x_m, double y_m, double margin_m);

// The ego's on_road: on its closest lane with margin 0.
inline bool OnRoad(const SimParams& params, const Vehicle& v) {
  return OnLane(params, v.lane, v.x_m, v.y_m, 0.0);
}

// ControlledVehicle.steering_control toward `target_lane` (before the +-pi/3 clip of act()).
double SteeringControl(const SimParams& params, const Vehicle& v, int target_lane);

// The kinematic bicycle step of one vehicle (Vehicle.step without the lane refresh; IDM vehicles'
// timers are advanced too). Exposed for tests.
void StepVehicle(const SimParams& params, double dt_s, Vehicle* v);

// utils.are_polygons_intersecting on the two vehicles' rectangles with displacements vel * dt.
struct SatResult {
  bool intersecting = false;
  bool will_intersect = false;
  double translation_x = 0;  // valid when will_intersect
  double translation_y = 0;
};
SatResult PolygonsIntersecting(const SimParams& params, const Vehicle& a, const Vehicle& b,
                               double dt_s);

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_TRAFFIC_H_
