// SimParams: the simulator's immutable parameters, validated once from a proto::SimConfig.
//
// Every number here comes from the config (whose defaults are highway-env's); derived quantities
// (time step, frames per policy step, controller gains) are computed once in FromProto. The few
// numbers highway-env itself hard-codes rather than configures (create_random's spacing formula,
// the lane-end and neighbour-search margins, the heading-command clip) are named constants in
// spawn.cc and traffic.cc.
#ifndef AVDRL_COMMON_SIM_PARAMS_H_
#define AVDRL_COMMON_SIM_PARAMS_H_

#include "absl/status/statusor.h"
#include "proto/sim.pb.h"

namespace avdrl::sim {

enum class RewardKind { kPaper, kHighwayEnv };

struct PaperRewardParams {
  double ttc_gate_s;
  double min_forward_speed_mps;
  double desired_speed_mps;
  double speed_scale_mps;
  double speed_div;
  double lateral_div_m2;
  double steering_gain;
  double safe_gap_min_m;
  double safe_gap_headway_s;
  double safe_gap_div;
  double weight_speed;
  double weight_lateral;
  double weight_steering;
  double weight_gap;
  double crash_reward;
  double offroad_reward;
};

struct HighwayEnvRewardParams {
  double collision_reward;
  double right_lane_reward;
  double high_speed_reward;
  double reward_speed_min_mps;
  double reward_speed_max_mps;
  bool normalize_reward;
};

struct SimParams {
  // Road.
  int lanes_count;
  double lane_width_m;
  double road_length_m;
  double speed_limit_mps;
  // Scene.
  int vehicles_count;
  double vehicles_density;
  double ego_spacing;
  int initial_lane_id;  // -1: random
  double ego_initial_speed_mps;
  bool npc_collisions;
  // Episode.
  double simulation_frequency_hz;
  double policy_frequency_hz;
  double duration_s;
  bool offroad_terminal;
  double dt_s;        // 1 / simulation_frequency_hz
  int frames;         // int(simulation_frequency // policy_frequency): sub-steps per policy step
  double policy_dt_s; // 1 / policy_frequency_hz: what the episode clock advances per policy step
  // Vehicle.
  double length_m;
  double width_m;
  double half_length_m;  // length / 2, the bicycle's axle distance
  double diagonal_m;     // sqrt(length^2 + width^2)
  double max_speed_mps;
  double min_speed_mps;
  // Ego action.
  double max_accel_mps2;
  double max_steering_rad;
  // Controllers.
  double kp_a;          // 1 / tau_accel
  double kp_heading;    // 1 / tau_heading
  double kp_lateral;    // 1 / tau_lateral
  double tau_pursuit_s;
  double max_npc_steering_rad;
  // IDM.
  double idm_accel_max_mps2;
  double idm_comfort_accel_mps2;
  double idm_comfort_decel_mps2;  // positive
  double idm_distance_wanted_m;
  double idm_time_wanted_s;
  double idm_two_sqrt_ab;         // 2 sqrt(a b), evaluated as highway-env does
  double idm_delta_min;
  double idm_delta_max;
  double npc_speed_min_frac;
  double npc_speed_max_frac;
  // MOBIL.
  double mobil_politeness;
  double mobil_min_accel_gain_mps2;
  double mobil_max_braking_imposed_mps2;
  double lane_change_delay_s;
  // Observation.
  double perception_distance_m;
  double obs_x_range_m;
  double obs_y_range_m;  // lanes_count * lane_width_m
  double obs_v_range_mps;
  // Reward.
  RewardKind reward;
  PaperRewardParams paper;
  HighwayEnvRewardParams highway_env;

  // Validates `config` and derives the parameters. InvalidArgument names the first bad field.
  static absl::StatusOr<SimParams> FromProto(const proto::SimConfig& config);

  // Centre line of lane k (lane k is centred at y = k * lane_width).
  double LaneCenterY(int k) const { return k * lane_width_m; }
};

}  // namespace avdrl::sim

#endif  // AVDRL_COMMON_SIM_PARAMS_H_
