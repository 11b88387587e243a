#include "common/sim/observation.h"

#include <cmath>
#include <limits>

#include "common/sim/pymath.h"

namespace avdrl::sim {
namespace {

// lmap(f, [-range, range], [-1, 1]) then clip, as KinematicObservation.normalize_obs does.
inline float Normalise(double f, double range) {
  return static_cast<float>(Clip(Lmap(f, -range, range, -1, 1), -1, 1));
}

}  // namespace

SlotVehicles FindSlots(const SimParams& p, const Traffic& traffic, int ego) {
  SlotVehicles slots;
  slots.fill(kNoVehicle);
  slots[kSlotEgo] = ego;
  const Vehicle& e = traffic.vehicles()[ego];
  const int lanes[3] = {e.lane, e.lane - 1, e.lane + 1};  // same, left, right
  for (int k = 0; k < 3; ++k) {
    if (lanes[k] < 0 || lanes[k] >= p.lanes_count) continue;  // road edge: no lane, zero rows
    const Traffic::Neighbours nb = traffic.NeighbourVehicles(ego, lanes[k]);
    const int pair[2] = {nb.front, nb.rear};
    for (int m = 0; m < 2; ++m) {
      const int v = pair[m];
      if (v == kNoVehicle) continue;
      const Vehicle& o = traffic.vehicles()[v];
      const double dx = o.x_m - e.x_m, dy = o.y_m - e.y_m;
      if (std::sqrt(dx * dx + dy * dy) < p.perception_distance_m) slots[1 + 2 * k + m] = v;
    }
  }
  return slots;
}

void ObserveSlots(const SimParams& p, const Traffic& traffic, const SlotVehicles& slots,
                  float* out) {
  const Vehicle& e = traffic.vehicles()[slots[kSlotEgo]];
  const double evx = e.vx(), evy = e.vy();
  // The ego row is absolute, as in highway-env (row 0 is the observer's own to_dict()).
  out[kColPresence] = 1.0f;
  out[kColX] = Normalise(e.x_m, p.obs_x_range_m);
  out[kColY] = Normalise(e.y_m, p.obs_y_range_m);
  out[kColVx] = Normalise(evx, p.obs_v_range_mps);
  out[kColVy] = Normalise(evy, p.obs_v_range_mps);
  for (int row = 1; row < kObsRows; ++row) {
    float* r = out + row * kObsCols;
    if (slots[row] == kNoVehicle) {
      for (int c = 0; c < kObsCols; ++c) r[c] = 0.0f;
      continue;
    }
    const Vehicle& o = traffic.vehicles()[slots[row]];
    r[kColPresence] = 1.0f;
    r[kColX] = Normalise(o.x_m - e.x_m, p.obs_x_range_m);
    r[kColY] = Normalise(o.y_m - e.y_m, p.obs_y_range_m);
    r[kColVx] = Normalise(o.vx() - evx, p.obs_v_range_mps);
    r[kColVy] = Normalise(o.vy() - evy, p.obs_v_range_mps);
  }
}

void Observe(const SimParams& p, const Traffic& traffic, int ego, float* out) {
  ObserveSlots(p, traffic, FindSlots(p, traffic, ego), out);
}

double LeaderGap(const SimParams& p, const Traffic& traffic, int ego, int leader) {
  if (leader == kNoVehicle) return std::numeric_limits<double>::infinity();
  const auto& vs = traffic.vehicles();
  return (vs[leader].x_m - vs[ego].x_m) - p.length_m;  // (L_leader + L_ego) / 2 with equal lengths
}

double LeaderTtc(const SimParams& p, const Traffic& traffic, int ego, int leader) {
  if (leader == kNoVehicle) return std::numeric_limits<double>::infinity();
  const Vehicle& e = traffic.vehicles()[ego];
  const Vehicle& l = traffic.vehicles()[leader];
  const double closing = (e.vx() - l.vx()) * e.cos_h + (e.vy() - l.vy()) * e.sin_h;
  if (!(closing > 0)) return std::numeric_limits<double>::infinity();
  return LeaderGap(p, traffic, ego, leader) / closing;
}

}  // namespace avdrl::sim
