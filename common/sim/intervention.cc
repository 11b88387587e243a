#include "common/sim/intervention.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"

namespace avdrl::sim {

const char* InterventionKindName(InterventionKind kind) {
  switch (kind) {
    case InterventionKind::kNone: return "none";
    case InterventionKind::kRemove: return "remove";
    case InterventionKind::kCloser: return "closer";
    case InterventionKind::kFurther: return "further";
    case InterventionKind::kSlower: return "slower";
    case InterventionKind::kFaster: return "faster";
    case InterventionKind::kFreeze: return "freeze";
  }
  return "?";
}

absl::StatusOr<InterventionKind> ParseInterventionKind(const std::string& name) {
  std::vector<std::string> names;
  for (int k = 0; k < kNumInterventionKinds; ++k) {
    const auto kind = static_cast<InterventionKind>(k);
    if (name == InterventionKindName(kind)) return kind;
    names.push_back(InterventionKindName(kind));
  }
  return absl::InvalidArgumentError(absl::StrCat("unknown intervention '", name,
                                                 "' (one of: ", absl::StrJoin(names, ", "), ")"));
}

absl::Status ValidateInterventionParams(const InterventionParams& p) {
  if (!(std::isfinite(p.shift_m) && p.shift_m > 0)) {
    return absl::InvalidArgumentError(absl::StrCat("shift_m must be a finite number > 0, got ", p.shift_m));
  }
  if (!(std::isfinite(p.speed_delta_mps) && p.speed_delta_mps > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat("speed_delta_mps must be a finite number > 0, got ", p.speed_delta_mps));
  }
  if (!(std::isfinite(p.min_gap_m) && p.min_gap_m >= 0)) {
    return absl::InvalidArgumentError(absl::StrCat("min_gap_m must be a finite number >= 0, got ", p.min_gap_m));
  }
  return absl::OkStatus();
}

namespace {

// Whether vehicle `moved`, placed at x, keeps the rule against every other vehicle: vehicles that
// overlap it laterally (|dy| < width) keep a bumper gap of at least min_gap.
absl::Status CheckPlacement(const SimParams& sp, const std::vector<Vehicle>& vs, int moved, double x_m,
                            double min_gap_m) {
  const Vehicle& m = vs[moved];
  const double ego_x = vs[HighwayEnv::kEgo].x_m;
  if ((x_m - ego_x) * (m.x_m - ego_x) <= 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("infeasible: the move puts vehicle ", moved, " level with or past the ego"));
  }
  for (int j = 0; j < static_cast<int>(vs.size()); ++j) {
    if (j == moved) continue;
    if (std::abs(vs[j].y_m - m.y_m) >= sp.width_m) continue;
    const double gap = std::abs(vs[j].x_m - x_m) - sp.length_m;
    if (gap < min_gap_m) {
      return absl::FailedPreconditionError(absl::StrCat(
          "infeasible: vehicle ", moved, " would be ", gap, " m from vehicle ", j, " (at least ",
          min_gap_m, " m)"));
    }
  }
  return absl::OkStatus();
}

}  // namespace

absl::Status ApplyIntervention(HighwayEnv* env, int vehicle, InterventionKind kind,
                               const InterventionParams& params) {
  if (absl::Status s = ValidateInterventionParams(params); !s.ok()) return s;
  Traffic& traffic = env->mutable_traffic();
  std::vector<Vehicle>& vs = traffic.mutable_vehicles();
  if (vehicle == HighwayEnv::kEgo) {
    return absl::InvalidArgumentError("interventions change a neighbour, not the ego (vehicle 0)");
  }
  if (vehicle < 0 || vehicle >= static_cast<int>(vs.size())) {
    return absl::InvalidArgumentError(
        absl::StrCat("vehicle ", vehicle, " is not in the scene (", vs.size(), " vehicles)"));
  }
  const SimParams& sp = env->params();
  Vehicle& v = vs[vehicle];
  switch (kind) {
    case InterventionKind::kNone:
      return absl::OkStatus();
    case InterventionKind::kRemove:
      vs.erase(vs.begin() + vehicle);
      break;
    case InterventionKind::kCloser:
    case InterventionKind::kFurther: {
      const double away = v.x_m >= vs[HighwayEnv::kEgo].x_m ? 1.0 : -1.0;
      const double sign = kind == InterventionKind::kFurther ? away : -away;
      const double x = v.x_m + sign * params.shift_m;
      if (absl::Status s = CheckPlacement(sp, vs, vehicle, x, params.min_gap_m); !s.ok()) return s;
      v.x_m = x;
      break;
    }
    case InterventionKind::kSlower:
    case InterventionKind::kFaster: {
      const double delta = kind == InterventionKind::kFaster ? params.speed_delta_mps : -params.speed_delta_mps;
      const double speed = std::clamp(v.speed_mps + delta, 0.0, sp.max_speed_mps);
      v.speed_mps = speed;
      if (v.kind == VehicleKind::kIdm) v.target_speed_mps = speed;
      break;
    }
    case InterventionKind::kFreeze:
      v.kind = VehicleKind::kEgo;  // the plain kinematic Vehicle: drives on its stored action
      v.accel_mps2 = 0;
      v.steering_rad = 0;
      v.heading_rad = 0;
      v.cos_h = 1;
      v.sin_h = 0;
      break;
  }
  traffic.Reindex();
  return absl::OkStatus();
}

}  // namespace avdrl::sim
