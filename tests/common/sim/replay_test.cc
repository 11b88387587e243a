// avdrl-sim replay against trajectories produced by highway-env itself, and the replay formats.
#include "common/sim/replay.h"

#include <cmath>
#include <filesystem>
#include <map>
#include <sstream>

#include "absl/strings/str_split.h"
#include "common/sim/scenario.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "common/util/proto_io.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace avdrl::sim {
namespace {

using ::testing::HasSubstr;

const std::string kDataDir = std::string(AVDRL_SOURCE_DIR) + "/tests/data/highway_env";

struct Row {
  double x, y, heading, speed;
  int lane, crashed;
};

std::map<std::pair<int, int>, Row> ParseStates(const std::string& text, const std::string& name) {
  auto table = ParseNumericCsv(text, name, true);
  EXPECT_TRUE(table.ok()) << table.status();
  std::map<std::pair<int, int>, Row> rows;
  for (const auto& r : table->rows) {
    rows[{static_cast<int>(r[0]), static_cast<int>(r[1])}] =
        Row{r[2], r[3], r[4], r[5], static_cast<int>(r[6]), static_cast<int>(r[7])};
  }
  return rows;
}

// The references were produced by tests/tools/highway_env_reference.py (highway-env v1.12.1 driven
// with AbstractEnv._simulate's loop, numpy's float64 SIMD routines disabled so that numpy uses the C
// library). Scenes of 24-49 vehicles, 60 policy steps, with lane changes, NPC pile-ups and ego
// crashes; every third sub-step is stored.
TEST(Replay, ReproducesHighwayEnvTrajectories) {
  int scenes = 0;
  for (const auto& entry : std::filesystem::directory_iterator(kDataDir)) {
    if (!entry.is_directory()) continue;
    const std::string dir = entry.path().string();
    SCOPED_TRACE(dir);
    proto::Scenario scenario;
    ASSERT_TRUE(ReadTextProtoFile(dir + "/scenario.pbtxt", &scenario).ok());
    auto actions = ReadActionsCsv(dir + "/actions.csv");
    ASSERT_TRUE(actions.ok()) << actions.status();
    ASSERT_EQ(actions->size(), 60u);
    std::ostringstream ours;
    ASSERT_TRUE(Replay(scenario, *actions, ours, nullptr).ok());
    const auto got = ParseStates(ours.str(), "ours");
    auto ref_text = ReadFile(dir + "/states.csv");
    ASSERT_TRUE(ref_text.ok());
    const auto want = ParseStates(*ref_text, dir);
    ASSERT_GT(want.size(), 1000u);
    double max_pos_err = 0;
    int crashed_rows = 0;
    for (const auto& [key, w] : want) {
      auto it = got.find(key);
      ASSERT_NE(it, got.end()) << "sub-step " << key.first << " vehicle " << key.second;
      const Row& g = it->second;
      max_pos_err = std::max({max_pos_err, std::abs(g.x - w.x), std::abs(g.y - w.y)});
      ASSERT_EQ(g.lane, w.lane) << "sub-step " << key.first << " vehicle " << key.second;
      ASSERT_EQ(g.crashed, w.crashed) << "sub-step " << key.first << " vehicle " << key.second;
      ASSERT_NEAR(g.heading, w.heading, 1e-9);
      ASSERT_NEAR(g.speed, w.speed, 1e-9);
      crashed_rows += w.crashed;
    }
    EXPECT_LE(max_pos_err, 1e-6);
    EXPECT_GT(crashed_rows, 0);
    RecordProperty("max_position_error_m_" + entry.path().filename().string(),
                   std::to_string(max_pos_err));
    ++scenes;
  }
  EXPECT_GE(scenes, 5);
}

constexpr char kIssueScenario[] = R"pb(
  lanes_count: 3
  simulation_frequency_hz: 15
  policy_frequency_hz: 5
  npc_collisions: true
  vehicles { role: EGO x_m: 201.1 y_m: 8 heading_rad: 0 speed_mps: 25 }
  vehicles { role: IDM x_m: 221.7 y_m: 4 heading_rad: 0 speed_mps: 21.1 target_speed_mps: 21.1
             idm_delta: 4.31 lane_change_timer_s: 0.93 target_lane: 1 }
)pb";

TEST(Replay, WritesTheFixedFormats) {
  proto::Scenario scenario;
  ASSERT_TRUE(ParseTextProto(kIssueScenario, "scenario", &scenario).ok());
  auto actions = ParseActionsCsv("throttle,steering\n0.5,0\n-0.25,0.1\n", "actions");
  ASSERT_TRUE(actions.ok()) << actions.status();
  std::ostringstream states, obs;
  ASSERT_TRUE(Replay(scenario, *actions, states, &obs).ok());
  std::vector<std::string> lines = absl::StrSplit(states.str(), '\n', absl::SkipEmpty());
  ASSERT_EQ(lines.size(), 1 + 2 * (1 + 6));  // header + 2 vehicles x (initial + 6 sub-steps)
  EXPECT_EQ(lines[0], "substep,vehicle,x_m,y_m,heading_rad,speed_mps,lane,crashed");
  EXPECT_EQ(lines[1], "0,0,201.09999999999999,8,0,25,2,0");  // 17 significant digits
  std::vector<std::string> obs_lines = absl::StrSplit(obs.str(), '\n', absl::SkipEmpty());
  ASSERT_EQ(obs_lines.size(), 3u);
  std::vector<std::string> header = absl::StrSplit(obs_lines[0], ',');
  ASSERT_EQ(header.size(), 1 + 35 + 4u);
  EXPECT_EQ(header[0], "step");
  EXPECT_EQ(header[1], "o0");
  EXPECT_EQ(header[35], "o34");
  EXPECT_EQ(header[36], "reward");
  EXPECT_EQ(header[39], "ttc_s");
  EXPECT_THAT(obs_lines[1], ::testing::StartsWith("1,1,1,0.6666666"));  // ego row: presence, x, y
}

TEST(Replay, RejectsBadActions) {
  EXPECT_THAT(ParseActionsCsv("a,b\n0,0\n", "f.csv").status().message(),
              HasSubstr("header must be 'throttle,steering'"));
  EXPECT_THAT(ParseActionsCsv("throttle,steering\n0,1.5\n", "f.csv").status().message(),
              HasSubstr("action row 1 steering = 1.5 is outside [-1, 1]"));
  EXPECT_THAT(ParseActionsCsv("throttle,steering\n0,x\n", "f.csv").status().message(),
              HasSubstr("line 2 column 2: 'x' is not a number"));
  EXPECT_THAT(ParseActionsCsv("throttle,steering\n0\n", "f.csv").status().message(),
              HasSubstr("line 2 has 1 columns, expected 2"));
  EXPECT_THAT(ParseActionsCsv("throttle,steering\nnan,0\n", "f.csv").status().message(),
              HasSubstr("not a finite number"));
  EXPECT_EQ(ReadActionsCsv("/nonexistent/a.csv").status().code(), absl::StatusCode::kNotFound);
}

TEST(Replay, RejectsBadScenarios) {
  const SimParams p = *SimParams::FromProto(proto::SimConfig());
  auto parse = [](const char* text) {
    proto::Scenario s;
    EXPECT_TRUE(ParseTextProto(text, "s", &s).ok());
    return s;
  };
  EXPECT_THAT(TrafficFromScenario(p, parse("lanes_count: 3")).status().message(),
              HasSubstr("no vehicles"));
  EXPECT_THAT(TrafficFromScenario(p, parse("vehicles { role: IDM x_m: 1 }")).status().message(),
              HasSubstr("vehicle 0 must have role EGO"));
  EXPECT_THAT(
      TrafficFromScenario(p, parse("vehicles { role: EGO } vehicles { role: EGO }")).status().message(),
      HasSubstr("scenario vehicle 1: only vehicle 0 may have role EGO"));
  EXPECT_THAT(TrafficFromScenario(p, parse("vehicles { role: EGO } vehicles { target_lane: 9 }"))
                  .status()
                  .message(),
              HasSubstr("target_lane 9 is not a lane"));
  EXPECT_THAT(TrafficFromScenario(p, parse("vehicles { role: EGO x_m: inf }")).status().message(),
              HasSubstr("x_m is not finite"));
  // Found by fuzz/fuzz_scenario: a finite but huge y once overflowed a lane index (UB).
  EXPECT_THAT(TrafficFromScenario(p, parse("vehicles { role: EGO y_m: 4.6e120 speed_mps: 50 }"))
                  .status()
                  .message(),
              HasSubstr("y_m = 4.6e+120 is beyond +-1e+06"));
  EXPECT_THAT(TrafficFromScenario(p, parse("vehicles { role: EGO } vehicles { speed_mps: -2e3 }"))
                  .status()
                  .message(),
              HasSubstr("scenario vehicle 1: speed_mps"));
  proto::Scenario s;
  const absl::Status st = ParseTextProto("lanes_count: 3 bogus: 1", "s.pbtxt", &s);
  EXPECT_THAT(st.message(), HasSubstr("s.pbtxt"));
  EXPECT_THAT(st.message(), HasSubstr("bogus"));
}

TEST(Replay, ScenarioDefaultsFollowHighwayEnvConstructors) {
  proto::Scenario s;
  ASSERT_TRUE(ParseTextProto("vehicles { role: EGO x_m: 100 } vehicles { x_m: 130 y_m: 0 speed_mps: 22 }",
                             "s", &s)
                  .ok());
  const SimParams p = *SimParams::FromProto(ScenarioSimConfig(s));
  EXPECT_EQ(p.lanes_count, 3);
  EXPECT_EQ(p.frames, 3);
  auto t = TrafficFromScenario(p, s);
  ASSERT_TRUE(t.ok());
  const Vehicle& v = t->vehicles()[1];
  EXPECT_EQ(v.timer_s, 0.40704496667308376);  // (130 + 0) pi mod 1
  EXPECT_EQ(v.target_speed_mps, 22);            // target_speed or speed
  EXPECT_EQ(v.target_lane, 0);                  // target_lane_index or lane_index
  EXPECT_EQ(v.idm_delta, 4);
}

}  // namespace
}  // namespace avdrl::sim
