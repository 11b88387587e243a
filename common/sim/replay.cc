#include "common/sim/replay.h"

#include "absl/strings/str_cat.h"
#include "common/sim/scenario.h"
#include "common/util/csv.h"
#include "common/util/files.h"

namespace avdrl::sim {
namespace {

void WriteStates(const Traffic& traffic, int64_t substep, std::ostream& out) {
  const auto& vs = traffic.vehicles();
  for (size_t i = 0; i < vs.size(); ++i) {
    const Vehicle& v = vs[i];
    out << substep << ',' << i << ',' << FormatDouble17(v.x_m) << ',' << FormatDouble17(v.y_m)
        << ',' << FormatDouble17(v.heading_rad) << ',' << FormatDouble17(v.speed_mps) << ','
        << v.lane << ',' << (v.crashed ? 1 : 0) << '\n';
  }
}

}  // namespace

absl::StatusOr<std::vector<EgoAction>> ParseActionsCsv(const std::string& text,
                                                       const std::string& source_name) {
  absl::StatusOr<CsvTable> table =
      ParseNumericCsv(text, source_name, /*has_header=*/true, /*allow_non_finite=*/false);
  if (!table.ok()) return table.status();
  if (table->header.size() != 2 || table->header[0] != "throttle" ||
      table->header[1] != "steering") {
    return absl::InvalidArgumentError(
        absl::StrCat(source_name, ": the header must be 'throttle,steering'"));
  }
  std::vector<EgoAction> actions;
  actions.reserve(table->rows.size());
  for (size_t r = 0; r < table->rows.size(); ++r) {
    const auto& row = table->rows[r];
    for (int c = 0; c < 2; ++c) {
      if (row[c] < -1 || row[c] > 1) {
        return absl::InvalidArgumentError(absl::StrCat(source_name, ": action row ", r + 1, " ",
                                                       table->header[c], " = ", row[c],
                                                       " is outside [-1, 1]"));
      }
    }
    actions.push_back({row[0], row[1]});
  }
  return actions;
}

absl::StatusOr<std::vector<EgoAction>> ReadActionsCsv(const std::string& path) {
  absl::StatusOr<std::string> text = ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseActionsCsv(*text, path);
}

absl::Status Replay(const proto::Scenario& scenario, const std::vector<EgoAction>& actions,
                    std::ostream& states, std::ostream* obs) {
  absl::StatusOr<SimParams> params = SimParams::FromProto(ScenarioSimConfig(scenario));
  if (!params.ok()) return params.status();
  absl::StatusOr<Traffic> traffic = TrafficFromScenario(*params, scenario);
  if (!traffic.ok()) return traffic.status();
  HighwayEnv env(&*params);
  env.ResetTo(*traffic);

  states << "substep,vehicle,x_m,y_m,heading_rad,speed_mps,lane,crashed\n";
  WriteStates(env.traffic(), 0, states);
  if (obs != nullptr) {
    *obs << "step";
    for (int k = 0; k < kObsSize; ++k) *obs << ",o" << k;
    *obs << ",reward,terminated,truncated,ttc_s\n";
  }
  float o[kObsSize];
  for (size_t step = 0; step < actions.size(); ++step) {
    const StepResult r = env.StepWith(
        actions[step], [&](int64_t substep) { WriteStates(env.traffic(), substep, states); });
    if (obs != nullptr) {
      env.Observe(o);
      *obs << step + 1;
      for (int k = 0; k < kObsSize; ++k) *obs << ',' << FormatDouble17(o[k]);
      *obs << ',' << FormatDouble17(r.reward) << ',' << (r.terminated ? 1 : 0) << ','
           << (r.truncated ? 1 : 0) << ',' << FormatDouble17(r.ttc_s) << '\n';
    }
  }
  if (!states) return absl::InternalError("writing the states failed");
  if (obs != nullptr && !*obs) return absl::InternalError("writing the observations failed");
  return absl::OkStatus();
}

}  // namespace avdrl::sim
