#include "evaluator/replay.h"

#include <cairo.h>

#include <chrono>
#include <cmath>
#include <filesystem>
#include <limits>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_replace.h"
#include "common/sim/env.h"
#include "evaluator/episode_runner.h"
#include "evaluator/gnuplot.h"
#include "evaluator/html_report.h"
#include "evaluator/metrics.h"
#include "common/util/files.h"
#include "evaluator/trace_io.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

// The palette both outputs draw with: one colour per slot, then "other" and the heads' colours.
constexpr std::array<const char*, sim::kObsRows + 1> kSlotColours = {
    "#1f77b4", "#d62728", "#ff7f0e", "#2ca02c", "#98df8a", "#9467bd", "#c5b0d5", "#b4b4b4"};
constexpr std::array<const char*, 4> kHeadColours = {"#e6550d", "#e7298a", "#66a61e", "#7570b3"};
constexpr int kOtherColour = sim::kObsRows;
// Short slot names under the attention bars.
constexpr std::array<const char*, sim::kObsRows> kSlotShort = {"ego", "L", "F", "LL", "LF", "RL", "RF"};

void Rgb(const char* hex, double* r, double* g, double* b) {
  const unsigned v = static_cast<unsigned>(std::strtoul(hex + 1, nullptr, 16));
  *r = ((v >> 16) & 0xff) / 255.0;
  *g = ((v >> 8) & 0xff) / 255.0;
  *b = (v & 0xff) / 255.0;
}

std::string J(double v, int decimals) {
  if (!std::isfinite(v)) return "null";
  return absl::StrFormat("%.*f", decimals, v);
}

// The layout of a frame: the same numbers in the page's script (kLayout below).
struct Layout {
  double px_per_m;   // horizontal and vertical: to scale
  double road_top;   // pixel row of the road's upper edge
  double bars_top;   // the attention panel
};
Layout MakeLayout(const Replay& r, int width) {
  Layout l;
  l.px_per_m = width / (kReplayBehindM + kReplayAheadM);
  l.road_top = 46;
  l.bars_top = l.road_top + r.lanes_count * r.lane_width_m * l.px_per_m + 34;
  return l;
}

// The colour of each vehicle in a step: its slot's, else "other".
std::vector<int> VehicleColours(const ReplayStep& step, int vehicles) {
  std::vector<int> colour(vehicles, kOtherColour);
  for (int s = 0; s < sim::kObsRows; ++s) {
    if (step.slots[s] >= 0 && step.slots[s] < vehicles) colour[step.slots[s]] = s;
  }
  return colour;
}

}  // namespace

void ReplayChooser::Add(const proto::EpisodeTrace& ep) {
  std::string reason;
  for (const LaneChange& c : DetectLaneChanges(LaneSequence(ep), lanes_count_, reversal_steps_)) {
    bool& have = have_type_[static_cast<int>(c.type)];
    if (have) continue;
    have = true;
    absl::StrAppend(&reason, reason.empty() ? "" : "; ", "first ", LaneChangeTypeTitle(c.type));
  }
  if (ep.stats().crashed() && !have_crash_) {
    have_crash_ = true;
    absl::StrAppend(&reason, reason.empty() ? "" : "; ", "first crash");
  }
  if (ep.stats().offroad() && !have_offroad_) {
    have_offroad_ = true;
    absl::StrAppend(&reason, reason.empty() ? "" : "; ", "first exit from the road");
  }
  if (!reason.empty()) choices_.push_back({ep.episode(), ep.seed(), reason});
}

absl::StatusOr<Replay> RecordReplay(const EvalPolicy& policy, uint64_t seed, int episode,
                                    const std::string& label, double reversal_window_s,
                                    const proto::EpisodeTrace* check) {
  if (policy.scripted() && *policy.scripted() == ScriptedDriver::kRandom) {
    return absl::FailedPreconditionError("a replay needs a deterministic driver, not the random one");
  }
  const sim::SimParams& p = policy.sim();
  Replay r;
  r.label = label;
  r.episode = episode;
  r.seed = seed;
  r.heads = policy.attention_heads();
  r.lanes_count = p.lanes_count;
  r.lane_width_m = p.lane_width_m;
  r.vehicle_length_m = p.length_m;
  r.vehicle_width_m = p.width_m;
  r.policy_dt_s = p.policy_dt_s;
  r.frame_dt_s = p.dt_s;

  sim::HighwayEnv env(&p);
  env.Reset(seed);
  PolicyDriver driver(policy, SplitMix64(seed), /*stochastic=*/false);
  float obs[sim::kObsSize];
  auto record_frame = [&](int step) {
    ReplayFrame f;
    f.step = step;
    const auto& vs = env.traffic().vehicles();
    f.ego_x_m = vs[0].x_m;
    for (int i = 0; i < static_cast<int>(vs.size()); ++i) {
      const double dx = vs[i].x_m - f.ego_x_m;
      if (dx < -kReplayBehindM - 10 || dx > kReplayAheadM + 10) continue;
      f.vehicles.push_back({i, static_cast<float>(dx), static_cast<float>(vs[i].y_m),
                            static_cast<float>(vs[i].heading_rad), vs[i].crashed});
    }
    r.frames.push_back(std::move(f));
  };
  std::vector<int> lanes;
  record_frame(0);
  for (int t = 0;; ++t) {
    env.Observe(obs);
    if (check != nullptr) {
      if (absl::Status st = CheckReplayedObservation(*check, t, obs); !st.ok()) return st;
    }
    ReplayStep s;
    s.time_s = env.time_s();
    s.speed_mps = env.ego().vx();
    s.lane = env.ego().lane;
    s.slots = sim::FindSlots(p, env.traffic(), sim::HighwayEnv::kEgo);
    lanes.push_back(s.lane);
    proto::TraceStep decision;
    const sim::EgoAction a = driver.Decide(env, obs, &decision);
    s.throttle = a.throttle;
    s.steering = a.steering;
    s.value = decision.value();
    s.attention.assign(decision.attention().begin(), decision.attention().end());
    const sim::StepResult res = env.StepWith(a, [&](int64_t) { record_frame(t); });
    s.ttc_s = res.ttc_s;
    s.reward = res.reward;
    r.steps.push_back(std::move(s));
    if (res.terminated || res.truncated) break;
  }
  lanes.push_back(env.ego().lane);
  r.lane_changes = DetectLaneChanges(lanes, p.lanes_count, ReversalWindowSteps(reversal_window_s, p.policy_dt_s));
  r.crashed = env.stats().crashed;
  r.offroad = env.stats().offroad;
  r.episode_return = env.stats().episode_return;
  r.distance_m = env.stats().distance_m;
  return r;
}

void DrawReplayFrame(const Replay& r, int frame, int width, int height, uint8_t* argb) {
  cairo_surface_t* surface =
      cairo_image_surface_create_for_data(argb, CAIRO_FORMAT_ARGB32, width, height, 4 * width);
  cairo_t* cr = cairo_create(surface);
  double cr_r, cr_g, cr_b;
  cairo_set_source_rgb(cr, 1, 1, 1);
  cairo_paint(cr);
  const ReplayFrame& f = r.frames[frame];
  const ReplayStep& s = r.steps[std::min<size_t>(f.step, r.steps.size() - 1)];
  const Layout l = MakeLayout(r, width);
  auto X = [&](double dx) { return (dx + kReplayBehindM) * l.px_per_m; };
  auto Y = [&](double y) { return l.road_top + (y + r.lane_width_m / 2) * l.px_per_m; };
  // Road and lane markings.
  cairo_set_source_rgb(cr, 0.36, 0.36, 0.38);
  cairo_rectangle(cr, 0, Y(-r.lane_width_m / 2), width, r.lanes_count * r.lane_width_m * l.px_per_m);
  cairo_fill(cr);
  cairo_set_source_rgb(cr, 1, 1, 1);
  for (int k = 0; k <= r.lanes_count; ++k) {
    const double y = Y(-r.lane_width_m / 2 + k * r.lane_width_m);
    const bool edge = k == 0 || k == r.lanes_count;
    cairo_set_line_width(cr, edge ? 2.5 : 1.5);
    if (edge) {
      cairo_set_dash(cr, nullptr, 0, 0);
    } else {
      const double dash[] = {3 * l.px_per_m, 6 * l.px_per_m};
      cairo_set_dash(cr, dash, 2, std::fmod(f.ego_x_m, 9.0) * l.px_per_m);
    }
    cairo_move_to(cr, 0, y);
    cairo_line_to(cr, width, y);
    cairo_stroke(cr);
  }
  cairo_set_dash(cr, nullptr, 0, 0);
  // Vehicles.
  const int vehicles = f.vehicles.empty() ? 1 : f.vehicles.back().vehicle + 1;
  std::vector<int> colour = VehicleColours(s, std::max(vehicles, 64));
  std::vector<std::pair<double, double>> centre(colour.size(), {NAN, NAN});
  for (const ReplayFrame::Pose& v : f.vehicles) {
    if (v.vehicle < static_cast<int>(centre.size())) centre[v.vehicle] = {X(v.dx_m), Y(v.y_m)};
  }
  // Attention (under the vehicles): a line from the ego to each slot's vehicle per head, width by weight.
  for (int h = 0; h < r.heads; ++h) {
    Rgb(kHeadColours[h % kHeadColours.size()], &cr_r, &cr_g, &cr_b);
    cairo_set_source_rgba(cr, cr_r, cr_g, cr_b, 0.75);
    for (int slot = 1; slot < sim::kObsRows; ++slot) {
      const int v = s.slots[slot];
      if (v < 0 || v >= static_cast<int>(centre.size()) || std::isnan(centre[v].first)) continue;
      const double w = s.attention[h * sim::kObsRows + slot];
      if (w < 0.01) continue;
      const double off = (h - (r.heads - 1) / 2.0) * 3;
      cairo_set_line_width(cr, 1 + 12 * w);
      cairo_move_to(cr, centre[0].first, centre[0].second + off);
      cairo_line_to(cr, centre[v].first, centre[v].second + off);
      cairo_stroke(cr);
    }
  }
  // Vehicles.
  for (const ReplayFrame::Pose& v : f.vehicles) {
    const double cx = X(v.dx_m), cy = Y(v.y_m);
    cairo_save(cr);
    cairo_translate(cr, cx, cy);
    cairo_rotate(cr, v.heading_rad);
    const double L = r.vehicle_length_m * l.px_per_m, W = r.vehicle_width_m * l.px_per_m;
    cairo_rectangle(cr, -L / 2, -W / 2, L, W);
    Rgb(kSlotColours[v.vehicle < static_cast<int>(colour.size()) ? colour[v.vehicle] : kOtherColour], &cr_r, &cr_g, &cr_b);
    cairo_set_source_rgb(cr, cr_r, cr_g, cr_b);
    cairo_fill_preserve(cr);
    cairo_set_line_width(cr, v.crashed ? 3 : 1);
    cairo_set_source_rgb(cr, v.crashed ? 0.9 : 0.1, 0.1, 0.1);
    cairo_stroke(cr);
    cairo_restore(cr);
  }
  // Heads-up text.
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, 15);
  cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
  const double t = frame * r.frame_dt_s;
  const std::string hud = absl::StrFormat(
      "%s  episode %d   t %.1f s   speed %.1f m/s   throttle %+.2f   steering %+.2f   TTC %s   reward %.2f",
      r.label, r.episode, t, s.speed_mps, s.throttle, s.steering,
      std::isfinite(s.ttc_s) ? absl::StrFormat("%.1f s", s.ttc_s) : std::string("-"), s.reward);
  cairo_move_to(cr, 10, 24);
  cairo_show_text(cr, hud.c_str());
  // Attention bars per head and slot.
  cairo_set_font_size(cr, 12);
  const double bar_w = 26, gap = 4, panel_h = height - l.bars_top - 22;
  for (int h = 0; h < r.heads; ++h) {
    const double x0 = 10 + h * (sim::kObsRows * (bar_w + gap) + 40);
    cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
    cairo_move_to(cr, x0, l.bars_top - 4);
    cairo_show_text(cr, absl::StrCat("head ", h + 1).c_str());
    for (int slot = 0; slot < sim::kObsRows; ++slot) {
      const double w = s.attention[h * sim::kObsRows + slot];
      Rgb(kSlotColours[slot], &cr_r, &cr_g, &cr_b);
      cairo_set_source_rgb(cr, cr_r, cr_g, cr_b);
      const double x = x0 + slot * (bar_w + gap);
      cairo_rectangle(cr, x, l.bars_top + panel_h * (1 - w), bar_w, panel_h * w);
      cairo_fill(cr);
      cairo_set_source_rgb(cr, 0.1, 0.1, 0.1);
      cairo_move_to(cr, x + 2, l.bars_top + panel_h + 14);
      cairo_show_text(cr, kSlotShort[slot]);
    }
  }
  cairo_destroy(cr);
  cairo_surface_flush(surface);
  cairo_surface_destroy(surface);
}

absl::Status WriteReplayMp4(const Replay& r, const std::string& path, const std::string& ffmpeg) {
  if (r.frames.empty()) return absl::InvalidArgumentError("the replay has no frames");
  std::error_code ec;
  const fs::path tmp = fs::path(path).parent_path() / absl::StrCat(".frames-", fs::path(path).filename().string());
  fs::remove_all(tmp, ec);
  fs::create_directories(tmp, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", tmp.string(), "': ", ec.message()));
  const int w = kReplayVideoWidth, h = kReplayVideoHeight;
  std::vector<uint8_t> pixels(4 * w * h);
  for (int k = 0; k < static_cast<int>(r.frames.size()); ++k) {
    DrawReplayFrame(r, k, w, h, pixels.data());
    cairo_surface_t* s = cairo_image_surface_create_for_data(pixels.data(), CAIRO_FORMAT_ARGB32, w, h, 4 * w);
    const std::string png = (tmp / absl::StrFormat("f%05d.png", k)).string();
    const cairo_status_t st = cairo_surface_write_to_png(s, png.c_str());
    cairo_surface_destroy(s);
    if (st != CAIRO_STATUS_SUCCESS) {
      fs::remove_all(tmp, ec);
      return absl::InternalError(absl::StrCat("cannot write '", png, "': ", cairo_status_to_string(st)));
    }
  }
  const std::string fps = absl::StrFormat("%g", 1.0 / r.frame_dt_s);
  const std::string out = fs::absolute(path).string();
  std::string output;
  absl::Status st = RunProcess({ffmpeg, "-y", "-loglevel", "error", "-framerate", fps, "-i", "f%05d.png",
                                "-c:v", "libx264", "-pix_fmt", "yuv420p", "-movflags", "+faststart", out},
                               tmp.string(), std::chrono::minutes(5), &output);
  fs::remove_all(tmp, ec);
  if (absl::IsInternal(st) && output.empty()) {
    return absl::NotFoundError(absl::StrCat("cannot run ffmpeg ('", ffmpeg, "'): ", st.message(),
                                            " (Debian: apt-get install ffmpeg)"));
  }
  if (!st.ok()) return absl::InternalError(absl::StrCat("ffmpeg failed: ", st.message(), ": ", output));
  return absl::OkStatus();
}

std::string ReplayHtml(const Replay& r) {
  // The data: steps (per policy step) and frames (per sub-step), compact.
  std::string data = absl::StrFormat(
      "{\"label\":\"%s\",\"episode\":%d,\"seed\":%s,\"heads\":%d,\"lanes\":%d,\"laneWidth\":%s,"
      "\"length\":%s,\"width\":%s,\"policyDt\":%s,\"frameDt\":%s,\"behind\":%s,\"ahead\":%s,"
      "\"crashed\":%s,\"offroad\":%s,\"return\":%s,\"distance\":%s,",
      absl::StrReplaceAll(r.label, {{"\\", "\\\\"}, {"\"", "\\\""}, {"<", "\\u003c"}}), r.episode, absl::StrCat(r.seed), r.heads,
      r.lanes_count, J(r.lane_width_m, 3), J(r.vehicle_length_m, 3), J(r.vehicle_width_m, 3), J(r.policy_dt_s, 6),
      J(r.frame_dt_s, 6), J(kReplayBehindM, 1), J(kReplayAheadM, 1), r.crashed ? "true" : "false",
      r.offroad ? "true" : "false", J(r.episode_return, 3), J(r.distance_m, 2));
  absl::StrAppend(&data, "\"slotColours\":[");
  for (size_t i = 0; i < kSlotColours.size(); ++i) absl::StrAppend(&data, i ? "," : "", "\"", kSlotColours[i], "\"");
  absl::StrAppend(&data, "],\"headColours\":[");
  for (size_t i = 0; i < kHeadColours.size(); ++i) absl::StrAppend(&data, i ? "," : "", "\"", kHeadColours[i], "\"");
  absl::StrAppend(&data, "],\"slotShort\":[");
  for (size_t i = 0; i < kSlotShort.size(); ++i) absl::StrAppend(&data, i ? "," : "", "\"", kSlotShort[i], "\"");
  absl::StrAppend(&data, "],\"slotNames\":[");
  for (int i = 0; i < sim::kObsRows; ++i) absl::StrAppend(&data, i ? "," : "", "\"", sim::kSlotNames[i], "\"");
  absl::StrAppend(&data, "],\"laneChanges\":[");
  for (size_t i = 0; i < r.lane_changes.size(); ++i) {
    const LaneChange& c = r.lane_changes[i];
    absl::StrAppend(&data, i ? "," : "", "{\"step\":", c.step, ",\"left\":", c.left() ? "true" : "false",
                    ",\"title\":\"", LaneChangeTypeTitle(c.type), "\"}");
  }
  absl::StrAppend(&data, "],\"steps\":[");
  for (size_t i = 0; i < r.steps.size(); ++i) {
    const ReplayStep& s = r.steps[i];
    absl::StrAppend(&data, i ? "," : "", "[", J(s.time_s, 2), ",", J(s.speed_mps, 3), ",", J(s.throttle, 4), ",",
                    J(s.steering, 4), ",", J(s.ttc_s, 3), ",", J(s.reward, 4), ",", J(s.value, 3), ",", s.lane, ",[");
    for (int k = 0; k < sim::kObsRows; ++k) absl::StrAppend(&data, k ? "," : "", s.slots[k]);
    absl::StrAppend(&data, "],[");
    for (size_t k = 0; k < s.attention.size(); ++k) absl::StrAppend(&data, k ? "," : "", J(s.attention[k], 4));
    absl::StrAppend(&data, "]]");
  }
  absl::StrAppend(&data, "],\"frames\":[");
  for (size_t i = 0; i < r.frames.size(); ++i) {
    const ReplayFrame& f = r.frames[i];
    absl::StrAppend(&data, i ? "," : "", "[", f.step, ",", J(f.ego_x_m, 2), ",[");
    for (size_t k = 0; k < f.vehicles.size(); ++k) {
      const ReplayFrame::Pose& v = f.vehicles[k];
      absl::StrAppend(&data, k ? "," : "", v.vehicle, ",", J(v.dx_m, 2), ",", J(v.y_m, 2), ",",
                      J(v.heading_rad, 4), ",", v.crashed ? 1 : 0);
    }
    absl::StrAppend(&data, "]]");
  }
  absl::StrAppend(&data, "]}");

  const std::string title = absl::StrFormat("avdrl replay: %s, episode %d", r.label, r.episode);
  return absl::StrCat(R"HTML(<!DOCTYPE html>
<html lang="en"><head><meta charset="utf-8"><title>)HTML", HtmlEscape(title), R"HTML(</title>
<style>
body { font-family: sans-serif; margin: 16px; color: #222; }
canvas { border: 1px solid #ccc; display: block; margin: 6px 0; }
#controls button { font-size: 14px; margin-right: 4px; }
#scrub { width: 640px; vertical-align: middle; }
.legend span { display: inline-block; margin-right: 12px; font-size: 13px; }
.legend i { display: inline-block; width: 14px; height: 10px; margin-right: 4px; border: 1px solid #333; }
#status { font-size: 12px; color: #666; }
</style></head><body>
<h1 style="font-size:20px">)HTML", HtmlEscape(title), R"HTML(</h1>
<div id="summary"></div>
<canvas id="scene" width="1280" height="300"></canvas>
<div id="controls">
<button id="play">Play</button><button id="back">&#9664; step</button><button id="fwd">step &#9654;</button>
<input id="scrub" type="range" min="0" value="0"> <span id="clock"></span>
<select id="speed"><option value="0.5">0.5x</option><option value="1" selected>1x</option><option value="2">2x</option><option value="4">4x</option></select>
</div>
<div class="legend" id="legend"></div>
<canvas id="timeline" width="1280" height="300"></canvas>
<p id="status"></p>
<script id="replay-data" type="application/json">)HTML", data, R"HTML(</script>
<script>
"use strict";
const D = JSON.parse(document.getElementById("replay-data").textContent);
const scene = document.getElementById("scene"), sc = scene.getContext("2d");
const tl = document.getElementById("timeline"), tc = tl.getContext("2d");
const scrub = document.getElementById("scrub");
scrub.max = D.frames.length - 1;
const OTHER = D.slotNames.length;
let frame = 0, playing = false, timer = null;
const errors = [];
window.addEventListener("error", e => { errors.push(String(e.message)); status(); });
function status(extra) {
  document.getElementById("status").textContent =
    "frames " + D.frames.length + ", frame " + frame + ", errors " + errors.length + (extra ? ", " + extra : "");
}
function layout(w) {
  const px = w / (D.behind + D.ahead), top = 46;
  return { px: px, top: top, bars: top + D.lanes * D.laneWidth * px + 34 };
}
function draw(k) {
  const f = D.frames[k], s = D.steps[Math.min(f[0], D.steps.length - 1)];
  const W = scene.width, H = scene.height, L = layout(W);
  const X = dx => (dx + D.behind) * L.px, Y = y => L.top + (y + D.laneWidth / 2) * L.px;
  sc.setTransform(1, 0, 0, 1, 0, 0);
  sc.fillStyle = "#fff"; sc.fillRect(0, 0, W, H);
  sc.fillStyle = "#5c5c61"; sc.fillRect(0, Y(-D.laneWidth / 2), W, D.lanes * D.laneWidth * L.px);
  sc.strokeStyle = "#fff";
  for (let i = 0; i <= D.lanes; i++) {
    const y = Y(-D.laneWidth / 2 + i * D.laneWidth), edge = i === 0 || i === D.lanes;
    sc.lineWidth = edge ? 2.5 : 1.5;
    sc.setLineDash(edge ? [] : [3 * L.px, 6 * L.px]);
    sc.lineDashOffset = edge ? 0 : ((f[1] % 9) * L.px);
    sc.beginPath(); sc.moveTo(0, y); sc.lineTo(W, y); sc.stroke();
  }
  sc.setLineDash([]);
  const colour = {}; s[8].forEach((v, slot) => { if (v >= 0) colour[v] = slot; });
  const centre = {};
  const vs = f[2];
  for (let i = 0; i < vs.length; i += 5) centre[vs[i]] = [X(vs[i + 1]), Y(vs[i + 2])];
  for (let h = 0; h < D.heads; h++) {
    sc.strokeStyle = D.headColours[h % D.headColours.length]; sc.globalAlpha = 0.75;
    for (let slot = 1; slot < D.slotNames.length; slot++) {
      const v = s[8][slot], wgt = s[9][h * D.slotNames.length + slot];
      if (v < 0 || !(v in centre) || !(0 in centre) || wgt < 0.01) continue;
      const off = (h - (D.heads - 1) / 2) * 3;
      sc.lineWidth = 1 + 12 * wgt;
      sc.beginPath(); sc.moveTo(centre[0][0], centre[0][1] + off); sc.lineTo(centre[v][0], centre[v][1] + off); sc.stroke();
    }
    sc.globalAlpha = 1;
  }
  for (let i = 0; i < vs.length; i += 5) {
    const id = vs[i], cx = X(vs[i + 1]), cy = Y(vs[i + 2]), hd = vs[i + 3], crashed = vs[i + 4];
    sc.save(); sc.translate(cx, cy); sc.rotate(hd);
    const l = D.length * L.px, w = D.width * L.px;
    sc.fillStyle = D.slotColours[id in colour ? colour[id] : OTHER];
    sc.fillRect(-l / 2, -w / 2, l, w);
    sc.lineWidth = crashed ? 3 : 1; sc.strokeStyle = crashed ? "#e61a1a" : "#1a1a1a";
    sc.strokeRect(-l / 2, -w / 2, l, w);
    sc.restore();
  }
  sc.fillStyle = "#1a1a1a"; sc.font = "15px sans-serif";
  const ttc = s[4] === null ? "-" : s[4].toFixed(1) + " s";
  sc.fillText(D.label + "  episode " + D.episode + "   t " + (k * D.frameDt).toFixed(1) + " s   speed " + s[1].toFixed(1) +
              " m/s   throttle " + (s[2] >= 0 ? "+" : "") + s[2].toFixed(2) + "   steering " + (s[3] >= 0 ? "+" : "") +
              s[3].toFixed(2) + "   TTC " + ttc + "   reward " + s[5].toFixed(2), 10, 24);
  sc.font = "12px sans-serif";
  const bw = 26, gap = 4, ph = H - L.bars - 22;
  for (let h = 0; h < D.heads; h++) {
    const x0 = 10 + h * (D.slotNames.length * (bw + gap) + 40);
    sc.fillStyle = "#1a1a1a"; sc.fillText("head " + (h + 1), x0, L.bars - 4);
    for (let slot = 0; slot < D.slotNames.length; slot++) {
      const wgt = s[9][h * D.slotNames.length + slot];
      sc.fillStyle = D.slotColours[slot];
      sc.fillRect(x0 + slot * (bw + gap), L.bars + ph * (1 - wgt), bw, ph * wgt);
      sc.fillStyle = "#1a1a1a"; sc.fillText(D.slotShort[slot], x0 + slot * (bw + gap) + 2, L.bars + ph + 14);
    }
  }
  drawTimeline(k);
  scrub.value = k;
  document.getElementById("clock").textContent = (k * D.frameDt).toFixed(1) + " / " +
      ((D.frames.length - 1) * D.frameDt).toFixed(1) + " s (policy step " + f[0] + ")";
  status();
}
// Timeline: speed, throttle, steering, TTC (capped at 10 s), reward; lane changes and the crash.
const series = [
  { name: "speed (m/s)", col: 1, lo: 15, hi: 35, colour: "#1f77b4" },
  { name: "throttle", col: 2, lo: -1, hi: 1, colour: "#d62728" },
  { name: "steering", col: 3, lo: -1, hi: 1, colour: "#2ca02c" },
  { name: "TTC (s, <=10)", col: 4, lo: 0, hi: 10, colour: "#9467bd" },
  { name: "reward", col: 5, lo: 0, hi: 1, colour: "#ff7f0e" }];
function drawTimeline(k) {
  const W = tl.width, H = tl.height, rowH = (H - 20) / series.length, n = D.steps.length;
  const T = (D.frames.length - 1) * D.frameDt, X = t => 110 + (W - 120) * t / Math.max(T, 1e-9);
  tc.fillStyle = "#fff"; tc.fillRect(0, 0, W, H); tc.font = "12px sans-serif";
  series.forEach((se, i) => {
    const y0 = 4 + i * rowH, Y = v => y0 + rowH - 4 - (rowH - 8) * (Math.min(Math.max(v, se.lo), se.hi) - se.lo) / (se.hi - se.lo);
    tc.fillStyle = "#333"; tc.fillText(se.name, 4, y0 + rowH / 2 + 4);
    tc.strokeStyle = "#ddd"; tc.lineWidth = 1; tc.strokeRect(110, y0, W - 120, rowH - 2);
    tc.strokeStyle = se.colour; tc.lineWidth = 1.5; tc.beginPath();
    let started = false;
    for (let j = 0; j < n; j++) {
      const v = D.steps[j][se.col] === null ? se.hi : D.steps[j][se.col];
      const x = X(D.steps[j][0]), y = Y(v);
      if (!started) { tc.moveTo(x, y); started = true; } else tc.lineTo(x, y);
    }
    tc.stroke();
  });
  D.laneChanges.forEach(c => {
    const x = X(c.step * D.policyDt);
    tc.strokeStyle = "#555"; tc.setLineDash([4, 3]); tc.beginPath(); tc.moveTo(x, 0); tc.lineTo(x, H - 16); tc.stroke();
    tc.setLineDash([]); tc.fillStyle = "#333"; tc.fillText(c.left ? "L" : "R", x - 4, H - 4);
  });
  if (D.crashed || D.offroad) {
    const x = X(T); tc.fillStyle = "#e61a1a"; tc.fillText(D.crashed ? "crash" : "off road", Math.min(x - 30, W - 60), H - 4);
  }
  const x = X(k * D.frameDt);
  tc.strokeStyle = "#000"; tc.lineWidth = 2; tc.beginPath(); tc.moveTo(x, 0); tc.lineTo(x, H - 16); tc.stroke();
}
function setFrame(k) { frame = Math.max(0, Math.min(D.frames.length - 1, k | 0)); draw(frame); }
function play() {
  if (playing) return; playing = true; document.getElementById("play").textContent = "Pause";
  const rate = parseFloat(document.getElementById("speed").value);
  timer = setInterval(() => { if (frame >= D.frames.length - 1) { pause(); return; } setFrame(frame + 1); }, 1000 * D.frameDt / rate);
}
function pause() { playing = false; clearInterval(timer); document.getElementById("play").textContent = "Play"; }
document.getElementById("play").onclick = () => (playing ? pause() : play());
document.getElementById("back").onclick = () => { pause(); setFrame(frame - 1); };
document.getElementById("fwd").onclick = () => { pause(); setFrame(frame + 1); };
document.getElementById("speed").onchange = () => { if (playing) { pause(); play(); } };
scrub.oninput = () => { pause(); setFrame(parseInt(scrub.value, 10)); };
document.addEventListener("keydown", e => {
  if (e.key === " ") { e.preventDefault(); playing ? pause() : play(); }
  if (e.key === "ArrowRight") { pause(); setFrame(frame + 1); }
  if (e.key === "ArrowLeft") { pause(); setFrame(frame - 1); }
});
document.getElementById("legend").innerHTML =
  D.slotNames.map((n, i) => "<span><i style=\"background:" + D.slotColours[i] + "\"></i>" + n + "</span>").join("") +
  "<span><i style=\"background:" + D.slotColours[OTHER] + "\"></i>other</span>" +
  Array.from({ length: D.heads }, (_, h) => "<span><i style=\"background:" + D.headColours[h % D.headColours.length] +
  "\"></i>attention, head " + (h + 1) + "</span>").join("");
document.getElementById("summary").textContent = "Seed " + D.seed + ": " + D.steps.length + " policy steps, " +
  D.laneChanges.length + " lane changes, return " + D.return.toFixed(1) + ", " + D.distance.toFixed(0) + " m" +
  (D.crashed ? ", crashed" : "") + (D.offroad ? ", left the road" : "") + ".";
// #frame=K opens at frame K; #test advances a few frames by itself and reports in #status (the tests).
const m = /frame=(\d+)/.exec(location.hash);
setFrame(m ? parseInt(m[1], 10) : 0);
if (/test/.test(location.hash)) {
  const start = frame; for (let i = 0; i < 5; i++) document.getElementById("fwd").click();
  const px = sc.getImageData(0, 0, scene.width, scene.height).data;
  const hex = D.slotColours[0], r = parseInt(hex.substr(1, 2), 16), g = parseInt(hex.substr(3, 2), 16), b = parseInt(hex.substr(5, 2), 16);
  let ego = 0; for (let i = 0; i < px.length; i += 4) if (px[i] === r && px[i + 1] === g && px[i + 2] === b) ego++;
  status("advanced " + (frame - start) + ", ego pixels " + ego);
}
window.avdrlReplay = { setFrame: setFrame, play: play, pause: pause, frames: D.frames.length, get frame() { return frame; } };
</script></body></html>
)HTML");
}

bool FfmpegAvailable(const std::string& ffmpeg) {
  std::string output;
  return RunProcess({ffmpeg, "-hide_banner", "-version"}, ".", std::chrono::seconds(20), &output).ok();
}

absl::Status WriteReplayFiles(const Replay& r, const std::string& dir, const std::string& name, bool mp4,
                              const std::string& ffmpeg) {
  std::error_code ec;
  fs::create_directories(dir, ec);
  if (ec) return absl::InternalError(absl::StrCat("cannot create '", dir, "': ", ec.message()));
  if (absl::Status s = WriteFileAtomic((fs::path(dir) / (name + ".html")).string(), ReplayHtml(r)); !s.ok()) {
    return s;
  }
  if (!mp4) return absl::OkStatus();
  return WriteReplayMp4(r, (fs::path(dir) / (name + ".mp4")).string(), ffmpeg);
}

absl::Status RenderCommand(const RenderCommandOptions& o, std::ostream* out) {
  if (o.out_dir.empty()) return absl::InvalidArgumentError("--out DIR is required");
  if (o.checkpoint.empty() == o.policy.empty()) {
    return absl::InvalidArgumentError("give exactly one of --checkpoint FILE and --policy idm");
  }
  if (o.trace.empty() == !o.seed.has_value()) {
    return absl::InvalidArgumentError("give exactly one of --trace DIR|FILE (with --episode K) and --seed S");
  }
  if (!o.trace.empty() && !o.episode.has_value()) {
    return absl::InvalidArgumentError("--trace needs --episode K (the trace's episode to replay)");
  }
  std::optional<proto::SimConfig> sim = o.sim_override;
  std::optional<proto::EpisodeTrace> recorded;
  if (!o.trace.empty()) {
    absl::StatusOr<Trace> trace = ReadTrace(ResolveTracePath(o.trace));
    if (!trace.ok()) return trace.status();
    if (trace->header.stochastic()) {
      return absl::FailedPreconditionError(
          "the trace was recorded with sampled actions (--stochastic); a replay drives with the mean");
    }
    for (const proto::EpisodeTrace& ep : trace->episodes) {
      if (ep.episode() == *o.episode) recorded = ep;
    }
    if (!recorded) {
      return absl::NotFoundError(absl::StrCat("the trace has no episode ", *o.episode, " (it has ",
                                              trace->episodes.size(), " episodes)"));
    }
    if (!sim) sim = trace->header.sim();
  }
  std::shared_ptr<EvalPolicy> policy;
  std::string label;
  if (!o.checkpoint.empty()) {
    absl::StatusOr<proto::Checkpoint> c = ReadCheckpointFile(o.checkpoint);
    if (!c.ok()) return c.status();
    absl::StatusOr<std::shared_ptr<EvalPolicy>> p =
        EvalPolicy::Create(*std::move(c), absl::StrCat("checkpoint '", o.checkpoint, "'"), sim);
    if (!p.ok()) return p.status();
    policy = *p;
    label = fs::path(o.checkpoint).stem().string();
  } else {
    absl::StatusOr<ScriptedDriver> d = ParseScriptedDriver(o.policy);
    if (!d.ok()) return d.status();
    if (!sim) return absl::InvalidArgumentError("--policy needs --sim-config SIM.pbtxt or --trace");
    absl::StatusOr<std::shared_ptr<EvalPolicy>> p = EvalPolicy::CreateScripted(*d, *sim);
    if (!p.ok()) return p.status();
    policy = *p;
    label = o.policy;
  }
  const int episode = o.episode.value_or(0);
  const uint64_t seed = recorded ? recorded->seed() : *o.seed;
  absl::StatusOr<Replay> replay =
      RecordReplay(*policy, seed, episode, label, o.reversal_window_s, recorded ? &*recorded : nullptr);
  if (!replay.ok()) return replay.status();
  const std::string name = absl::StrCat("episode-", episode);
  if (absl::Status s = WriteReplayFiles(*replay, o.out_dir, name, o.mp4, o.ffmpeg); !s.ok()) return s;
  if (out != nullptr) {
    *out << absl::StrFormat("render: %s, episode %d (seed %d): %d steps, %d frames, %d lane changes%s\n", label,
                            episode, seed, replay->steps.size(), replay->frames.size(), replay->lane_changes.size(),
                            replay->crashed ? ", crashed" : "");
    *out << "  " << (fs::path(o.out_dir) / (name + ".html")).string() << "\n";
    if (o.mp4) *out << "  " << (fs::path(o.out_dir) / (name + ".mp4")).string() << "\n";
  }
  return absl::OkStatus();
}

}  // namespace avdrl::evaluator
