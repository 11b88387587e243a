#include "common/sim/env.h"

#include <cmath>
#include <limits>

#include "common/sim/pymath.h"
#include "common/sim/spawn.h"

namespace avdrl::sim {

void HighwayEnv::Reset(uint64_t seed) {
  rng_.Seed(seed);
  ResetNext();
}

void HighwayEnv::ResetNext() {
  SpawnHighway(*params_, &rng_, &traffic_);
  BeginEpisode();
}

void HighwayEnv::ResetTo(const Traffic& traffic) {
  traffic_ = traffic;
  traffic_.Reindex();
  BeginEpisode();
}

void HighwayEnv::BeginEpisode() {
  time_s_ = 0;
  substeps_ = 0;
  start_x_m_ = traffic_.size() > 0 ? ego().x_m : 0;
  stats_ = EpisodeStats{};
}

void HighwayEnv::ApplyAction(const EgoAction& action) {
  // ContinuousAction.get_action: clip to [-1, 1], then lmap onto the acceleration and steering
  // ranges; Vehicle.act replaces the stored action.
  const SimParams& p = *params_;
  const double u0 = Clip(action.throttle, -1, 1);
  const double u1 = Clip(action.steering, -1, 1);
  Vehicle& e = traffic_.mutable_vehicles()[kEgo];
  e.accel_mps2 = Lmap(u0, -1, 1, -p.max_accel_mps2, p.max_accel_mps2);
  e.steering_rad = Lmap(u1, -1, 1, -p.max_steering_rad, p.max_steering_rad);
}

double HighwayEnv::ComputeReward(const EgoAction& action, double ttc_s) const {
  const SimParams& p = *params_;
  const Vehicle& e = ego();
  const double forward_speed = e.speed_mps * std::cos(e.heading_rad);
  const bool on_road = OnRoad(p, e);
  if (p.reward == RewardKind::kHighwayEnv) {
    // HighwayEnv._reward: weighted sum, optional normalisation, times on_road.
    const HighwayEnvRewardParams& r = p.highway_env;
    const double right_lane = static_cast<double>(e.lane) / std::max(p.lanes_count - 1, 1);
    const double scaled_speed =
        Lmap(forward_speed, r.reward_speed_min_mps, r.reward_speed_max_mps, 0, 1);
    double reward = 0;
    reward += r.collision_reward * (e.crashed ? 1.0 : 0.0);
    reward += r.right_lane_reward * right_lane;
    reward += r.high_speed_reward * Clip(scaled_speed, 0, 1);
    if (r.normalize_reward) {
      reward = Lmap(reward, r.collision_reward, r.high_speed_reward + r.right_lane_reward, 0, 1);
    }
    return reward * (on_road ? 1.0 : 0.0);
  }
  // The paper's eq. 2-3.
  const PaperRewardParams& r = p.paper;
  if (e.crashed) return r.crash_reward;
  if (!on_road) return r.offroad_reward;
  if (ttc_s < r.ttc_gate_s || forward_speed < r.min_forward_speed_mps) return 0;
  const double dv = (forward_speed - r.desired_speed_mps) / r.speed_scale_mps;
  const double r_v = std::exp(-(dv * dv) / r.speed_div);
  const double dy = e.y_m - p.LaneCenterY(e.lane);  // y_des: the centre of the ego's lane
  const double r_y = std::exp(-(dy * dy) / r.lateral_div_m2);
  const double steer = r.steering_gain * Clip(action.steering, -1, 1);
  const double r_a = std::exp(-(steer * steer));
  const int leader = traffic_.NeighbourVehicles(kEgo, e.lane).front;
  const double gap = LeaderGap(p, traffic_, kEgo, leader);
  const double d_safe = r.safe_gap_min_m + r.safe_gap_headway_s * std::max(forward_speed, 0.0);
  double r_x = 1.0;
  if (gap < d_safe) {
    const double dd = gap - d_safe;
    r_x = std::exp(-(dd * dd) / (r.safe_gap_div * d_safe));
  }
  return r.weight_speed * r_v + r.weight_lateral * r_y + r.weight_steering * r_a +
         r.weight_gap * r_x;
}

StepResult HighwayEnv::FinishStep(const EgoAction& action) {
  const SimParams& p = *params_;
  const Vehicle& e = ego();
  StepResult res;
  const int leader = traffic_.NeighbourVehicles(kEgo, e.lane).front;
  res.ttc_s = LeaderTtc(p, traffic_, kEgo, leader);
  res.reward = ComputeReward(action, res.ttc_s);
  const bool on_road = OnRoad(p, e);
  res.terminated = e.crashed || (p.offroad_terminal && !on_road);
  res.truncated = time_s_ >= p.duration_s;
  stats_.episode_return += res.reward;
  stats_.length += 1;
  stats_.crashed = stats_.crashed || e.crashed;
  stats_.offroad = stats_.offroad || !on_road;
  stats_.distance_m = e.x_m - start_x_m_;
  stats_.speed_sum_mps += e.speed_mps * std::cos(e.heading_rad);
  stats_.mean_speed_mps = stats_.speed_sum_mps / stats_.length;
  return res;
}

}  // namespace avdrl::sim
