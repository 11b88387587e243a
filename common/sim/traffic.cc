#include "common/sim/traffic.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <utility>

#include "common/sim/pymath.h"

namespace avdrl::sim {
namespace {

// AbstractLane.VEHICLE_LENGTH: the longitudinal margin of on_lane and is_reachable_from (m).
inline constexpr double kLaneEndMarginM = 5.0;
// Lateral margin of the neighbour search: on_lane(margin=1) in Road.neighbour_vehicles (m).
inline constexpr double kNeighbourMarginM = 1.0;
// steering_control clips the heading command to +-pi/4 (controller.py).
inline constexpr double kMaxHeadingCommandRad = kPi / 4;

bool Before(const std::vector<Vehicle>& vs, int a, int b) {
  const double xa = vs[a].x_m, xb = vs[b].x_m;
  return xa < xb || (xa == xb && a < b);
}

// utils.interval_distance.
inline double IntervalDistance(double min_a, double max_a, double min_b, double max_b) {
  return min_a < min_b ? min_b - max_a : min_a - max_b;
}

struct Polygon {
  double x[5];
  double y[5];
};

// RoadObject.polygon(): corners (-L/2,-W/2), (-L/2,W/2), (L/2,W/2), (L/2,-W/2) rotated and moved,
// first corner repeated.
Polygon MakePolygon(const SimParams& p, const Vehicle& v) {
  const double hl = p.length_m / 2, hw = p.width_m / 2;
  const double px[4] = {-hl, -hl, +hl, +hl};
  const double py[4] = {-hw, +hw, +hw, -hw};
  const double c = v.cos_h, s = v.sin_h;
  Polygon poly;
  for (int k = 0; k < 4; ++k) {
    poly.x[k] = (c * px[k] + -s * py[k]) + v.x_m;
    poly.y[k] = (s * px[k] + c * py[k]) + v.y_m;
  }
  poly.x[4] = poly.x[0];
  poly.y[4] = poly.y[0];
  return poly;
}

inline void Project(const Polygon& poly, double nx, double ny, double* lo, double* hi) {
  double mn = poly.x[0] * nx + poly.y[0] * ny;
  double mx = mn;
  for (int k = 1; k < 5; ++k) {
    const double q = poly.x[k] * nx + poly.y[k] * ny;
    if (q < mn) mn = q;
    if (q > mx) mx = q;
  }
  *lo = mn;
  *hi = mx;
}

}  // namespace

int ClosestLane(const SimParams& p, double x_m, double y_m, double heading_rad) {
  // distance_with_heading = |r| + max(s - length, 0) + max(0 - s, 0) + 1.0 * |wrap(heading - 0)|,
  // summed left to right as in lane.py; s = x on every lane of the straight road.
  const double along = std::max(x_m - p.road_length_m, 0.0);
  const double behind = std::max(0 - x_m, 0.0);
  const double angle = 1.0 * std::abs(WrapToPi(heading_rad - 0.0));
  int best = 0;
  double best_d = std::numeric_limits<double>::infinity();
  for (int k = 0; k < p.lanes_count; ++k) {
    const double d = std::abs(y_m - p.LaneCenterY(k)) + along + behind + angle;
    if (d < best_d) {  // np.argmin: the first minimum wins
      best_d = d;
      best = k;
    }
  }
  return best;
}

bool OnLane(const SimParams& p, int lane, double x_m, double y_m, double margin_m) {
  const double r = y_m - p.LaneCenterY(lane);
  return std::abs(r) <= p.lane_width_m / 2 + margin_m && -kLaneEndMarginM <= x_m &&
         x_m < p.road_length_m + kLaneEndMarginM;
}

namespace {

// StraightLane.is_reachable_from: |r| <= 2 * width and 0 <= s < length + 5.
bool IsReachableFrom(const SimParams& p, int lane, double x_m, double y_m) {
  const double r = y_m - p.LaneCenterY(lane);
  return std::abs(r) <= 2 * p.lane_width_m && 0 <= x_m && x_m < p.road_length_m + kLaneEndMarginM;
}

}  // namespace

double SteeringControl(const SimParams& p, const Vehicle& v, int target_lane) {
  const double r = v.y_m - p.LaneCenterY(target_lane);
  const double lane_future_heading = 0.0;  // heading_at() of a straight lane along +x
  const double lateral_speed_command = -p.kp_lateral * r;
  const double heading_command =
      std::asin(Clip(lateral_speed_command / NotZero(v.speed_mps), -1, 1));
  const double heading_ref =
      lane_future_heading + Clip(heading_command, -kMaxHeadingCommandRad, kMaxHeadingCommandRad);
  const double heading_rate_command = p.kp_heading * WrapToPi(heading_ref - v.heading_rad);
  const double slip_angle =
      std::asin(Clip(p.length_m / 2 / NotZero(v.speed_mps) * heading_rate_command, -1, 1));
  const double steering = std::atan(2 * std::tan(slip_angle));
  return Clip(steering, -p.max_npc_steering_rad, p.max_npc_steering_rad);
}

void StepVehicle(const SimParams& p, double dt_s, Vehicle* v) {
  if (v->kind == VehicleKind::kIdm) v->timer_s += dt_s;
  // clip_actions, modifying the stored action in place.
  if (v->crashed) {
    v->steering_rad = 0;
    v->accel_mps2 = -1.0 * v->speed_mps;
  }
  if (v->speed_mps > p.max_speed_mps) {
    v->accel_mps2 = std::min(v->accel_mps2, 1.0 * (p.max_speed_mps - v->speed_mps));
  } else if (v->speed_mps < p.min_speed_mps) {
    v->accel_mps2 = std::max(v->accel_mps2, 1.0 * (p.min_speed_mps - v->speed_mps));
  }
  // Explicit Euler on the kinematic bicycle; position and heading use the old speed and heading.
  const double beta = std::atan(0.5 * std::tan(v->steering_rad));
  const double course = v->heading_rad + beta;
  v->x_m += v->speed_mps * std::cos(course) * dt_s;
  v->y_m += v->speed_mps * std::sin(course) * dt_s;
  if (v->has_impact) {
    v->x_m += v->impact_x_m;
    v->y_m += v->impact_y_m;
    v->crashed = true;
    v->has_impact = false;
  }
  v->heading_rad += v->speed_mps * std::sin(beta) / p.half_length_m * dt_s;
  v->speed_mps += v->accel_mps2 * dt_s;
  v->cos_h = std::cos(v->heading_rad);
  v->sin_h = std::sin(v->heading_rad);
}

SatResult PolygonsIntersecting(const SimParams& p, const Vehicle& a, const Vehicle& b,
                               double dt_s) {
  const Polygon pa = MakePolygon(p, a);
  const Polygon pb = MakePolygon(p, b);
  const double dax = a.vx() * dt_s, day = a.vy() * dt_s;
  const double dbx = b.vx() * dt_s, dby = b.vy() * dt_s;
  // Centres: the mean of the 4 corners, summed in order.
  const double cax = (((pa.x[0] + pa.x[1]) + pa.x[2]) + pa.x[3]) / 4;
  const double cay = (((pa.y[0] + pa.y[1]) + pa.y[2]) + pa.y[3]) / 4;
  const double cbx = (((pb.x[0] + pb.x[1]) + pb.x[2]) + pb.x[3]) / 4;
  const double cby = (((pb.y[0] + pb.y[1]) + pb.y[2]) + pb.y[3]) / 4;
  const double ddx = cax - cbx, ddy = cay - cby;
  SatResult res;
  res.intersecting = true;
  res.will_intersect = true;
  double min_distance = std::numeric_limits<double>::infinity();
  double axis_x = 0, axis_y = 0;
  for (const Polygon* poly : {&pa, &pb}) {
    for (int k = 0; k < 4; ++k) {
      double nx = -poly->y[k + 1] + poly->y[k];
      double ny = poly->x[k + 1] - poly->x[k];
      const double norm = std::sqrt(nx * nx + ny * ny);
      nx /= norm;
      ny /= norm;
      double min_a, max_a, min_b, max_b;
      Project(pa, nx, ny, &min_a, &max_a);
      Project(pb, nx, ny, &min_b, &max_b);
      if (IntervalDistance(min_a, max_a, min_b, max_b) > 0) res.intersecting = false;
      const double velocity_projection = nx * (dax - dbx) + ny * (day - dby);
      if (velocity_projection < 0) {
        min_a += velocity_projection;
      } else {
        max_a += velocity_projection;
      }
      const double distance = IntervalDistance(min_a, max_a, min_b, max_b);
      if (distance > 0) res.will_intersect = false;
      // Once both are ruled out nothing below can change the result.
      if (!res.intersecting && !res.will_intersect) return res;
      if (std::abs(distance) < min_distance) {
        min_distance = std::abs(distance);
        const bool same = ddx * nx + ddy * ny > 0;
        axis_x = same ? nx : -nx;
        axis_y = same ? ny : -ny;
      }
    }
  }
  if (res.will_intersect) {
    res.translation_x = min_distance * axis_x;
    res.translation_y = min_distance * axis_y;
  }
  return res;
}

void Traffic::AddVehicle(const SimParams& p, Vehicle v) {
  if (lanes_.empty()) {
    lanes_.resize(p.lanes_count);
    lane_width_m_ = p.lane_width_m;
    road_length_m_ = p.road_length_m;
  }
  v.cos_h = std::cos(v.heading_rad);
  v.sin_h = std::sin(v.heading_rad);
  v.lane = ClosestLane(p, v.x_m, v.y_m, v.heading_rad);
  if (v.kind == VehicleKind::kIdm) {
    if (v.target_lane < 0) v.target_lane = v.lane;
    v.check_collisions = p.npc_collisions;  // highway-fast-v0 turns NPC checks off
  }
  vehicles_.push_back(v);
  order_.push_back(static_cast<int>(vehicles_.size()) - 1);
}

void Traffic::SortOrder() {
  // Insertion sort: the order barely changes between sub-steps, so this is linear in practice.
  for (size_t i = 1; i < order_.size(); ++i) {
    const int cur = order_[i];
    size_t j = i;
    while (j > 0 && Before(vehicles_, cur, order_[j - 1])) {
      order_[j] = order_[j - 1];
      --j;
    }
    order_[j] = cur;
  }
}

void Traffic::Reindex() {
  if (order_.size() != vehicles_.size()) {
    order_.resize(vehicles_.size());
    for (size_t i = 0; i < order_.size(); ++i) order_[i] = static_cast<int>(i);
  }
  SortOrder();
  RebuildLanes();
}

void Traffic::RebuildLanes() {
  const int n_lanes = static_cast<int>(lanes_.size());
  for (auto& lane : lanes_) lane.clear();
  const double half = lane_width_m_ / 2 + kNeighbourMarginM;
  for (const int i : order_) {
    const Vehicle& v = vehicles_[i];
    if (!(-kLaneEndMarginM <= v.x_m && v.x_m < road_length_m_ + kLaneEndMarginM)) continue;
    // Only lanes whose centre is within `half` of y can accept the vehicle.
    // Clamped before the conversion to int, so that no y overflows it.
    const double lanes = static_cast<double>(n_lanes);
    int k_lo = static_cast<int>(std::clamp(std::ceil((v.y_m - half) / lane_width_m_), -1.0, lanes)) - 1;
    int k_hi = static_cast<int>(std::clamp(std::floor((v.y_m + half) / lane_width_m_), -1.0, lanes)) + 1;
    k_lo = std::max(k_lo, 0);
    k_hi = std::min(k_hi, n_lanes - 1);
    for (int k = k_lo; k <= k_hi; ++k) {
      if (std::abs(v.y_m - k * lane_width_m_) <= half) lanes_[k].push_back({v.x_m, i});
    }
  }
}

int Traffic::lane_membership_size() const {
  int n = 0;
  for (const auto& lane : lanes_) n += static_cast<int>(lane.size());
  return n;
}

Traffic::Neighbours Traffic::NeighbourVehicles(int vehicle, int lane) const {
  const std::vector<LaneEntry>& members = lanes_[lane];
  const double s = vehicles_[vehicle].x_m;
  const auto first_ge = std::lower_bound(
      members.begin(), members.end(), s,
      [](const LaneEntry& e, double value) { return e.x_m < value; });
  Neighbours out;
  // Front: the smallest s_v >= s; among equal s_v the last in list order (highest index).
  auto it = first_ge;
  while (it != members.end() && it->vehicle == vehicle) ++it;
  if (it != members.end()) {
    const double s_front = it->x_m;
    for (; it != members.end() && it->x_m == s_front; ++it) {
      if (it->vehicle != vehicle) out.front = it->vehicle;
    }
  }
  // Rear: the largest s_v < s; among equal s_v the first in list order (lowest index).
  if (first_ge != members.begin()) {
    auto jt = first_ge - 1;
    const double s_rear = jt->x_m;
    while (jt != members.begin() && (jt - 1)->x_m == s_rear) --jt;
    out.rear = jt->vehicle;
  }
  return out;
}

double Traffic::DesiredGap(const SimParams& p, int v, int front) const {
  const Vehicle& e = vehicles_[v];
  const Vehicle& f = vehicles_[front];
  const double dv = (e.vx() - f.vx()) * e.cos_h + (e.vy() - f.vy()) * e.sin_h;
  return p.idm_distance_wanted_m + e.speed_mps * p.idm_time_wanted_s +
         e.speed_mps * dv / p.idm_two_sqrt_ab;
}

double Traffic::FreeRoadTerm(const SimParams& p, int caller, int v) const {
  const Vehicle& e = vehicles_[v];
  // getattr(v, "target_speed", 0): the plain ego has none, hence v0 = 0 (the MOBIL quirk).
  double v0 = e.kind == VehicleKind::kIdm ? e.target_speed_mps : 0.0;
  v0 = Clip(v0, 0, p.speed_limit_mps);
  return 1 - NpPow(std::max(e.speed_mps, 0.0) / std::abs(NotZero(v0)), vehicles_[caller].idm_delta);
}

double Traffic::IdmFromFreeTerm(const SimParams& p, int v, int front, double free_term) const {
  double a = p.idm_comfort_accel_mps2 * free_term;
  if (front != kNoVehicle) {
    const double d = vehicles_[front].x_m - vehicles_[v].x_m;  // lane_distance_to along a straight lane
    const double ratio = DesiredGap(p, v, front) / NotZero(d);
    a -= p.idm_comfort_accel_mps2 * NpPow(ratio, 2);
  }
  return a;
}

double Traffic::IdmAcceleration(const SimParams& p, int caller, int v, int front) const {
  if (v == kNoVehicle) return 0;
  return IdmFromFreeTerm(p, v, front, FreeRoadTerm(p, caller, v));
}

bool Traffic::Mobil(const SimParams& p, int i, int candidate_lane, double self_free_term,
                    OldLaneTerms* old_terms) const {
  // Each IdmAcceleration of highway-env's mobil(), with the free-road terms shared where the
  // (caller, vehicle) pair repeats.
  auto free_term = [&](int v) { return v != kNoVehicle ? FreeRoadTerm(p, i, v) : 0.0; };
  auto accel = [&](int v, int front, double free) {
    return v != kNoVehicle ? IdmFromFreeTerm(p, v, front, free) : 0.0;
  };
  const Neighbours nn = NeighbourVehicles(i, candidate_lane);
  const double rear_free = free_term(nn.rear);
  const double new_following_a = accel(nn.rear, nn.front, rear_free);
  const double new_following_pred_a = accel(nn.rear, i, rear_free);
  if (new_following_pred_a < -p.mobil_max_braking_imposed_mps2) return false;
  if (!old_terms->known) {
    const Neighbours old = NeighbourVehicles(i, vehicles_[i].lane);
    // No route on the highway: the acceleration-gain branch.
    const double old_rear_free = free_term(old.rear);
    old_terms->self_a = IdmFromFreeTerm(p, i, old.front, self_free_term);
    old_terms->old_following_a = accel(old.rear, i, old_rear_free);
    old_terms->old_following_pred_a = accel(old.rear, old.front, old_rear_free);
    old_terms->known = true;
  }
  const double self_pred_a = IdmFromFreeTerm(p, i, nn.front, self_free_term);
  const double jerk = self_pred_a - old_terms->self_a +
                      p.mobil_politeness * (new_following_pred_a - new_following_a +
                                            old_terms->old_following_pred_a - old_terms->old_following_a);
  if (jerk < p.mobil_min_accel_gain_mps2) return false;
  return true;
}

void Traffic::ChangeLanePolicy(const SimParams& p, int i, double self_free_term) {
  Vehicle& self = vehicles_[i];
  if (self.lane != self.target_lane) {
    // A change is in progress: abort it if another controlled vehicle is changing into the same lane
    // just ahead, closer than the desired gap. The plain ego is not a ControlledVehicle.
    for (int j = 0; j < size(); ++j) {
      const Vehicle& v = vehicles_[j];
      if (j != i && v.lane != self.target_lane && v.kind == VehicleKind::kIdm &&
          v.target_lane == self.target_lane) {
        const double d = v.x_m - self.x_m;
        const double d_star = DesiredGap(p, i, j);
        if (0 < d && d < d_star) {
          self.target_lane = self.lane;
          break;
        }
      }
    }
    return;
  }
  if (!(p.lane_change_delay_s < self.timer_s)) return;  // utils.do_every is strict
  self.timer_s = 0;
  const int lanes[2] = {self.lane - 1, self.lane + 1};  // side_lanes: left (index - 1) first
  OldLaneTerms old_terms;
  for (const int lane : lanes) {
    if (lane < 0 || lane >= p.lanes_count) continue;
    if (!IsReachableFrom(p, lane, self.x_m, self.y_m)) continue;
    if (std::abs(self.speed_mps) < 1) continue;
    if (Mobil(p, i, lane, self_free_term, &old_terms)) self.target_lane = lane;  // right, checked last, wins
  }
}

void Traffic::ActIdm(const SimParams& p, int i) {
  if (vehicles_[i].crashed) return;  // the old action stays; clip_actions then brakes
  // Speeds change only in Step, so i's own free-road term is one number for the whole decision.
  const double self_free = FreeRoadTerm(p, i, i);
  if (vehicles_[i].enable_lane_change) ChangeLanePolicy(p, i, self_free);
  Vehicle& self = vehicles_[i];
  const double steering = Clip(SteeringControl(p, self, self.target_lane),
                               -p.max_npc_steering_rad, p.max_npc_steering_rad);
  double accel = IdmFromFreeTerm(p, i, NeighbourVehicles(i, self.lane).front, self_free);
  if (self.lane != self.target_lane) {
    const double target_accel = IdmFromFreeTerm(p, i, NeighbourVehicles(i, self.target_lane).front, self_free);
    accel = target_accel < accel ? target_accel : accel;
  }
  self.steering_rad = steering;
  self.accel_mps2 = Clip(accel, -p.idm_accel_max_mps2, p.idm_accel_max_mps2);
}

void Traffic::Act(const SimParams& p) {
  for (int i = 0; i < size(); ++i) {
    if (vehicles_[i].kind == VehicleKind::kIdm) ActIdm(p, i);
  }
}

void Traffic::HandleCollisions(const SimParams& p, double dt_s) {
  // Broad phase on the x order: a pair further apart in x than the circle pre-check's largest radius
  // cannot pass it, so only nearby pairs are tested. They are then handled in highway-env's order
  // (i ascending, then j ascending), because a later pair overwrites an earlier impact.
  double max_speed = 0;
  for (const Vehicle& v : vehicles_) max_speed = std::max(max_speed, std::abs(v.speed_mps));
  const double reach = p.diagonal_m + max_speed * dt_s;
  pairs_.clear();
  const int n = size();
  for (int a = 0; a < n; ++a) {
    const int ia = order_[a];
    for (int b = a + 1; b < n; ++b) {
      const int ib = order_[b];
      if (vehicles_[ib].x_m - vehicles_[ia].x_m > reach) break;
      const int i = std::min(ia, ib), j = std::max(ia, ib);
      // handle_collisions returns at once unless one of the two checks its collisions.
      if (vehicles_[i].check_collisions || vehicles_[j].check_collisions) pairs_.emplace_back(i, j);
    }
  }
  std::sort(pairs_.begin(), pairs_.end());
  for (const auto& [i, j] : pairs_) {
    Vehicle& a = vehicles_[i];
    Vehicle& b = vehicles_[j];
    // _is_colliding's circle pre-check; only a's speed enters it.
    const double dx = b.x_m - a.x_m, dy = b.y_m - a.y_m;
    if (std::sqrt(dx * dx + dy * dy) > (p.diagonal_m + p.diagonal_m) / 2 + a.speed_mps * dt_s) {
      continue;
    }
    const SatResult r = PolygonsIntersecting(p, a, b, dt_s);
    if (r.will_intersect) {
      a.has_impact = true;
      a.impact_x_m = r.translation_x / 2;
      a.impact_y_m = r.translation_y / 2;
      b.has_impact = true;
      b.impact_x_m = -r.translation_x / 2;
      b.impact_y_m = -r.translation_y / 2;
    }
    if (r.intersecting) {
      a.crashed = true;
      b.crashed = true;
    }
  }
}

void Traffic::Step(const SimParams& p, double dt_s) {
  for (Vehicle& v : vehicles_) {
    StepVehicle(p, dt_s, &v);
    v.lane = ClosestLane(p, v.x_m, v.y_m, v.heading_rad);
  }
  SortOrder();
  HandleCollisions(p, dt_s);  // moves nothing: order_ stays sorted
  RebuildLanes();
}

}  // namespace avdrl::sim
