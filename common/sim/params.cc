#include "common/sim/params.h"

#include <cmath>
#include "absl/strings/string_view.h"

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/sim/pymath.h"

namespace avdrl::sim {
namespace {

absl::Status Bad(absl::string_view field, double value, absl::string_view rule) {
  return absl::InvalidArgumentError(
      absl::StrCat("SimConfig.", field, " = ", value, " is invalid: ", rule));
}

#define AVDRL_REQUIRE(cond, field, value, rule) \
  do {                                          \
    if (!(cond)) return Bad(field, value, rule); \
  } while (0)

constexpr double kMaxFrequencyHz = 1000;
constexpr double kMaxDurationS = 86400;

}  // namespace

absl::StatusOr<SimParams> SimParams::FromProto(const proto::SimConfig& c) {
  AVDRL_REQUIRE(c.lanes_count() >= 1 && c.lanes_count() <= 16, "lanes_count", c.lanes_count(),
                "must be in [1, 16]");
  AVDRL_REQUIRE(c.lane_width_m() > 0, "lane_width_m", c.lane_width_m(), "must be > 0");
  AVDRL_REQUIRE(c.road_length_m() > 0, "road_length_m", c.road_length_m(), "must be > 0");
  AVDRL_REQUIRE(c.speed_limit_mps() > 0, "speed_limit_mps", c.speed_limit_mps(), "must be > 0");
  AVDRL_REQUIRE(c.vehicles_count() >= 0 && c.vehicles_count() <= 10000, "vehicles_count",
                c.vehicles_count(), "must be in [0, 10000]");
  AVDRL_REQUIRE(c.vehicles_density() > 0 && c.vehicles_density() <= 100, "vehicles_density", c.vehicles_density(),
                "must be in (0, 100]");
  AVDRL_REQUIRE(c.ego_spacing() > 0, "ego_spacing", c.ego_spacing(), "must be > 0");
  AVDRL_REQUIRE(c.initial_lane_id() >= -1 && c.initial_lane_id() < c.lanes_count(),
                "initial_lane_id", c.initial_lane_id(), "must be -1 (random) or a lane index");
  // Upper bounds keep the frames per policy step (an int) and the steps per episode finite.
  AVDRL_REQUIRE(c.simulation_frequency_hz() > 0 && c.simulation_frequency_hz() <= kMaxFrequencyHz,
                "simulation_frequency_hz", c.simulation_frequency_hz(), "must be in (0, 1000]");
  AVDRL_REQUIRE(c.policy_frequency_hz() > 0 &&
                    c.policy_frequency_hz() <= c.simulation_frequency_hz() &&
                    c.simulation_frequency_hz() / c.policy_frequency_hz() <= kMaxFrequencyHz,
                "policy_frequency_hz", c.policy_frequency_hz(),
                "must be > 0, at most simulation_frequency_hz and at least 1/1000 of it");
  AVDRL_REQUIRE(c.duration_s() > 0 && c.duration_s() <= kMaxDurationS, "duration_s",
                c.duration_s(), "must be in (0, 86400]");
  AVDRL_REQUIRE(c.vehicle_length_m() > 0, "vehicle_length_m", c.vehicle_length_m(), "must be > 0");
  AVDRL_REQUIRE(c.vehicle_width_m() > 0, "vehicle_width_m", c.vehicle_width_m(), "must be > 0");
  AVDRL_REQUIRE(c.max_speed_mps() > c.min_speed_mps(), "max_speed_mps", c.max_speed_mps(),
                "must exceed min_speed_mps");
  AVDRL_REQUIRE(c.max_accel_mps2() > 0, "max_accel_mps2", c.max_accel_mps2(), "must be > 0");
  AVDRL_REQUIRE(c.max_steering_rad() > 0 && c.max_steering_rad() < kHalfPi, "max_steering_rad",
                c.max_steering_rad(), "must be in (0, pi/2)");
  AVDRL_REQUIRE(c.tau_accel_s() > 0, "tau_accel_s", c.tau_accel_s(), "must be > 0");
  AVDRL_REQUIRE(c.tau_heading_s() > 0, "tau_heading_s", c.tau_heading_s(), "must be > 0");
  AVDRL_REQUIRE(c.tau_lateral_s() > 0, "tau_lateral_s", c.tau_lateral_s(), "must be > 0");
  AVDRL_REQUIRE(c.tau_pursuit_s() >= 0, "tau_pursuit_s", c.tau_pursuit_s(), "must be >= 0");
  AVDRL_REQUIRE(c.max_npc_steering_rad() > 0 && c.max_npc_steering_rad() < kHalfPi,
                "max_npc_steering_rad", c.max_npc_steering_rad(), "must be in (0, pi/2)");
  AVDRL_REQUIRE(c.idm_accel_max_mps2() > 0, "idm_accel_max_mps2", c.idm_accel_max_mps2(),
                "must be > 0");
  AVDRL_REQUIRE(c.idm_comfort_accel_mps2() > 0, "idm_comfort_accel_mps2",
                c.idm_comfort_accel_mps2(), "must be > 0");
  AVDRL_REQUIRE(c.idm_comfort_decel_mps2() > 0, "idm_comfort_decel_mps2",
                c.idm_comfort_decel_mps2(), "must be > 0 (a deceleration magnitude)");
  AVDRL_REQUIRE(c.idm_time_wanted_s() >= 0, "idm_time_wanted_s", c.idm_time_wanted_s(),
                "must be >= 0");
  AVDRL_REQUIRE(c.idm_delta_min() > 0 && c.idm_delta_min() <= c.idm_delta_max(), "idm_delta_min",
                c.idm_delta_min(), "must be > 0 and <= idm_delta_max");
  AVDRL_REQUIRE(c.npc_speed_min_frac() >= 0 && c.npc_speed_min_frac() <= c.npc_speed_max_frac(),
                "npc_speed_min_frac", c.npc_speed_min_frac(),
                "must be >= 0 and <= npc_speed_max_frac");
  AVDRL_REQUIRE(c.mobil_politeness() >= 0 && c.mobil_politeness() <= 1, "mobil_politeness",
                c.mobil_politeness(), "must be in [0, 1]");
  AVDRL_REQUIRE(c.lane_change_delay_s() > 0, "lane_change_delay_s", c.lane_change_delay_s(),
                "must be > 0");
  AVDRL_REQUIRE(c.perception_distance_m() > 0, "perception_distance_m", c.perception_distance_m(),
                "must be > 0");
  AVDRL_REQUIRE(c.obs_x_range_m() > 0, "obs_x_range_m", c.obs_x_range_m(), "must be > 0");
  AVDRL_REQUIRE(c.obs_v_range_mps() > 0, "obs_v_range_mps", c.obs_v_range_mps(), "must be > 0");

  SimParams p;
  p.lanes_count = c.lanes_count();
  p.lane_width_m = c.lane_width_m();
  p.road_length_m = c.road_length_m();
  p.speed_limit_mps = c.speed_limit_mps();
  p.vehicles_count = c.vehicles_count();
  p.vehicles_density = c.vehicles_density();
  p.ego_spacing = c.ego_spacing();
  p.initial_lane_id = c.initial_lane_id();
  p.ego_initial_speed_mps = c.ego_initial_speed_mps();
  p.npc_collisions = c.npc_collisions();
  p.simulation_frequency_hz = c.simulation_frequency_hz();
  p.policy_frequency_hz = c.policy_frequency_hz();
  p.duration_s = c.duration_s();
  p.offroad_terminal = c.offroad_terminal();
  p.dt_s = 1.0 / c.simulation_frequency_hz();
  p.frames = static_cast<int>(std::floor(c.simulation_frequency_hz() / c.policy_frequency_hz()));
  p.policy_dt_s = 1.0 / c.policy_frequency_hz();
  p.length_m = c.vehicle_length_m();
  p.width_m = c.vehicle_width_m();
  p.half_length_m = c.vehicle_length_m() / 2;
  p.diagonal_m = std::sqrt(c.vehicle_length_m() * c.vehicle_length_m() +
                           c.vehicle_width_m() * c.vehicle_width_m());
  p.max_speed_mps = c.max_speed_mps();
  p.min_speed_mps = c.min_speed_mps();
  p.max_accel_mps2 = c.max_accel_mps2();
  p.max_steering_rad = c.max_steering_rad();
  p.kp_a = 1 / c.tau_accel_s();
  p.kp_heading = 1 / c.tau_heading_s();
  p.kp_lateral = 1 / c.tau_lateral_s();
  p.tau_pursuit_s = c.tau_pursuit_s();
  p.max_npc_steering_rad = c.max_npc_steering_rad();
  p.idm_accel_max_mps2 = c.idm_accel_max_mps2();
  p.idm_comfort_accel_mps2 = c.idm_comfort_accel_mps2();
  p.idm_comfort_decel_mps2 = c.idm_comfort_decel_mps2();
  p.idm_distance_wanted_m = c.idm_distance_wanted_m();
  p.idm_time_wanted_s = c.idm_time_wanted_s();
  // highway-env: ab = -COMFORT_ACC_MAX * COMFORT_ACC_MIN, then 2 * sqrt(ab).
  p.idm_two_sqrt_ab =
      2 * std::sqrt(-c.idm_comfort_accel_mps2() * -c.idm_comfort_decel_mps2());
  p.idm_delta_min = c.idm_delta_min();
  p.idm_delta_max = c.idm_delta_max();
  p.npc_speed_min_frac = c.npc_speed_min_frac();
  p.npc_speed_max_frac = c.npc_speed_max_frac();
  p.mobil_politeness = c.mobil_politeness();
  p.mobil_min_accel_gain_mps2 = c.mobil_min_accel_gain_mps2();
  p.mobil_max_braking_imposed_mps2 = c.mobil_max_braking_imposed_mps2();
  p.lane_change_delay_s = c.lane_change_delay_s();
  p.perception_distance_m = c.perception_distance_m();
  p.obs_x_range_m = c.obs_x_range_m();
  p.obs_y_range_m = c.lanes_count() * c.lane_width_m();
  p.obs_v_range_mps = c.obs_v_range_mps();

  p.reward = c.reward() == proto::REWARD_HIGHWAY_ENV ? RewardKind::kHighwayEnv : RewardKind::kPaper;
  const proto::PaperReward& pr = c.paper_reward();
  AVDRL_REQUIRE(pr.speed_scale_mps() > 0, "paper_reward.speed_scale_mps", pr.speed_scale_mps(),
                "must be > 0");
  AVDRL_REQUIRE(pr.speed_div() > 0, "paper_reward.speed_div", pr.speed_div(), "must be > 0");
  AVDRL_REQUIRE(pr.lateral_div_m2() > 0, "paper_reward.lateral_div_m2", pr.lateral_div_m2(),
                "must be > 0");
  AVDRL_REQUIRE(pr.safe_gap_min_m() > 0, "paper_reward.safe_gap_min_m", pr.safe_gap_min_m(),
                "must be > 0 (d_safe divides r_x)");
  AVDRL_REQUIRE(pr.safe_gap_headway_s() >= 0, "paper_reward.safe_gap_headway_s",
                pr.safe_gap_headway_s(), "must be >= 0");
  AVDRL_REQUIRE(pr.safe_gap_div() > 0, "paper_reward.safe_gap_div", pr.safe_gap_div(),
                "must be > 0");
  p.paper = {pr.ttc_gate_s(),       pr.min_forward_speed_mps(), pr.desired_speed_mps(),
             pr.speed_scale_mps(),  pr.speed_div(),             pr.lateral_div_m2(),
             pr.steering_gain(),    pr.safe_gap_min_m(),        pr.safe_gap_headway_s(),
             pr.safe_gap_div(),     pr.weight_speed(),          pr.weight_lateral(),
             pr.weight_steering(),  pr.weight_gap(),            pr.crash_reward(),
             pr.offroad_reward()};
  const proto::HighwayEnvReward& hr = c.highway_env_reward();
  AVDRL_REQUIRE(hr.reward_speed_max_mps() > hr.reward_speed_min_mps(),
                "highway_env_reward.reward_speed_max_mps", hr.reward_speed_max_mps(),
                "must exceed reward_speed_min_mps");
  AVDRL_REQUIRE(!hr.normalize_reward() || hr.high_speed_reward() + hr.right_lane_reward() !=
                                              hr.collision_reward(),
                "highway_env_reward.collision_reward", hr.collision_reward(),
                "must differ from high_speed_reward + right_lane_reward when normalising");
  p.highway_env = {hr.collision_reward(),     hr.right_lane_reward(),    hr.high_speed_reward(),
                   hr.reward_speed_min_mps(), hr.reward_speed_max_mps(), hr.normalize_reward()};
  return p;
}

}  // namespace avdrl::sim
