#include "evaluator/explain.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "absl/strings/str_cat.h"
#include "evaluator/metrics.h"

namespace avdrl::evaluator {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

}  // namespace

int TargetLeaderSlot(LaneChangeType type) {
  return IsLeft(type) ? sim::kSlotLeftLeader : sim::kSlotRightLeader;
}

Explainer::Explainer(const proto::TraceHeader& header, ExplainOptions options)
    : header_(header),
      options_(std::move(options)),
      heads_(header.attention_heads()),
      lanes_count_(header.sim().lanes_count()),
      dt_s_(header.policy_dt_s()),
      distance_scale_m_(header.distance_scale_m() > 0 ? header.distance_scale_m() : 1.0) {
  reversal_steps_ = ReversalWindowSteps(options_.reversal_window_s, dt_s_);
  spatial_steps_ = std::max(0, static_cast<int>(std::lround(options_.spatial_window_s / dt_s_)));
  before_steps_ = std::max(0, static_cast<int>(std::lround(options_.temporal_before_s / dt_s_)));
  after_steps_ = std::max(0, static_cast<int>(std::lround(options_.temporal_after_s / dt_s_)));
  const int offsets = before_steps_ + after_steps_ + 1;
  for (MeanAccumulator& m : mean_) {
    m.n.assign(offsets, 0);
    m.sum.assign(offsets, std::vector<double>(3 * heads_, 0.0));
    m.sumsq = m.sum;
  }
  weight_sum_.assign(static_cast<size_t>(heads_) * sim::kObsRows, 0.0);
  weight_sum_present_ = weight_sum_;
  corr_.assign(weight_sum_.size(), RunningCorrelation());
}

bool Explainer::IsChosen(const LaneChangeEvent& e) const {
  if (options_.chosen.empty()) return !have_example_[static_cast<int>(e.change.type)];
  return std::find(options_.chosen.begin(), options_.chosen.end(),
                   std::make_pair(e.episode, e.change.step)) != options_.chosen.end();
}

TemporalExample Explainer::MakeExample(const proto::EpisodeTrace& ep,
                                       const LaneChangeEvent& e) const {
  TemporalExample ex;
  ex.event = e;
  for (int o = -before_steps_; o <= after_steps_; ++o) {
    TemporalSample s;
    s.offset = o;
    const int t = e.change.step + o;
    s.valid = t >= 0 && t < ep.steps_size();
    s.weight.assign(heads_, {0.0, 0.0, 0.0});
    if (s.valid) {
      const proto::TraceStep& st = ep.steps(t);
      s.step = t;
      s.lane = st.ego().lane();
      for (int k = 0; k < 3; ++k) {
        s.present[k] = st.slots(kLeaderSlots[k]).present();
        for (int h = 0; h < heads_; ++h) {
          s.weight[h][k] = st.attention(h * sim::kObsRows + kLeaderSlots[k]);
        }
      }
    }
    ex.samples.push_back(std::move(s));
  }
  return ex;
}

void Explainer::AddEpisode(const proto::EpisodeTrace& ep) {
  ++episodes_;
  const int T = ep.steps_size();
  steps_ += T;
  // Head summaries over every step.
  for (const proto::TraceStep& st : ep.steps()) {
    for (int j = 0; j < sim::kObsRows; ++j) {
      const proto::SlotState& slot = st.slots(j);
      if (slot.present()) ++present_count_[j];
      for (int h = 0; h < heads_; ++h) {
        const double w = st.attention(h * sim::kObsRows + j);
        const size_t idx = static_cast<size_t>(h) * sim::kObsRows + j;
        weight_sum_[idx] += w;
        if (slot.present()) {
          weight_sum_present_[idx] += w;
          if (j != sim::kSlotEgo) corr_[idx].Add(slot.distance_m(), w);
        }
      }
    }
  }
  // Lane changes.
  const std::vector<int> lanes = LaneSequence(ep);
  for (const LaneChange& c : DetectLaneChanges(lanes, lanes_count_, reversal_steps_)) {
    LaneChangeEvent e;
    e.id = static_cast<int>(events_.size());
    e.episode = ep.episode();
    e.seed = ep.seed();
    e.change = c;
    e.time_s = c.step * dt_s_;
    const int type = static_cast<int>(c.type);
    // Spatial: back from the point while the ego is still in the source lane.
    const int slot = TargetLeaderSlot(c.type);
    for (int t = c.step - 1; t >= 0 && t >= c.step - spatial_steps_ && lanes[t] == c.from_lane; --t) {
      const proto::TraceStep& st = ep.steps(t);
      const proto::SlotState& s = st.slots(slot);
      if (!s.present() || heads_ == 0) continue;
      SpatialPoint p;
      p.event = e.id;
      p.episode = e.episode;
      p.step = t;
      p.rel_time_s = (t - c.step) * dt_s_;
      p.distance_m = s.distance_m();
      p.distance_norm = std::clamp(s.distance_m() / distance_scale_m_, 0.0, 1.0);
      for (int h = 0; h < heads_; ++h) p.weight.push_back(st.attention(h * sim::kObsRows + slot));
      spatial_[type].push_back(std::move(p));
      ++e.spatial_points;
    }
    // Temporal mean.
    if (heads_ > 0) {
      MeanAccumulator& m = mean_[type];
      for (int o = -before_steps_; o <= after_steps_; ++o) {
        const int t = c.step + o;
        if (t < 0 || t >= T) continue;
        const int i = o + before_steps_;
        ++m.n[i];
        for (int h = 0; h < heads_; ++h) {
          for (int k = 0; k < 3; ++k) {
            const double w = ep.steps(t).attention(h * sim::kObsRows + kLeaderSlots[k]);
            m.sum[i][h * 3 + k] += w;
            m.sumsq[i][h * 3 + k] += w * w;
          }
        }
      }
    }
    if (heads_ > 0 && IsChosen(e)) {
      examples_.push_back(MakeExample(ep, e));
      have_example_[type] = true;
    }
    events_.push_back(e);
  }
}

int Explainer::EventCount(LaneChangeType type) const {
  return static_cast<int>(std::count_if(events_.begin(), events_.end(), [&](const LaneChangeEvent& e) {
    return e.change.type == type;
  }));
}

Histogram2D Explainer::SpatialHistogram(LaneChangeType type, int head) const {
  Histogram2D hist(options_.distance_bins, 0, 1, options_.weight_bins, 0, 1);
  for (const SpatialPoint& p : spatial_points(type)) hist.Add(p.distance_norm, p.weight[head]);
  return hist;
}

double Explainer::SpatialCorrelation(LaneChangeType type, int head) const {
  std::vector<double> x, y;
  for (const SpatialPoint& p : spatial_points(type)) {
    x.push_back(p.distance_norm);
    y.push_back(p.weight[head]);
  }
  return PearsonCorrelation(x, y);
}

std::vector<std::pair<int, int>> Explainer::MissingChosen() const {
  std::vector<std::pair<int, int>> missing;
  for (const auto& c : options_.chosen) {
    const bool found = std::any_of(examples_.begin(), examples_.end(), [&](const TemporalExample& ex) {
      return ex.event.episode == c.first && ex.event.change.step == c.second;
    });
    if (!found) missing.push_back(c);
  }
  return missing;
}

std::vector<TemporalMeanPoint> Explainer::TemporalMean(LaneChangeType type) const {
  const MeanAccumulator& m = mean_[static_cast<int>(type)];
  std::vector<TemporalMeanPoint> out;
  for (size_t i = 0; i < m.n.size(); ++i) {
    TemporalMeanPoint p;
    p.offset = static_cast<int>(i) - before_steps_;
    p.n = m.n[i];
    p.mean.assign(heads_, {kNaN, kNaN, kNaN});
    p.sd.assign(heads_, {0.0, 0.0, 0.0});
    for (int h = 0; h < heads_ && p.n > 0; ++h) {
      for (int k = 0; k < 3; ++k) {
        const double s = m.sum[i][h * 3 + k], ss = m.sumsq[i][h * 3 + k];
        p.mean[h][k] = s / p.n;
        if (p.n > 1) p.sd[h][k] = std::sqrt(std::max(0.0, (ss - s * s / p.n) / (p.n - 1)));
      }
    }
    out.push_back(std::move(p));
  }
  return out;
}

HeadSlotSummary Explainer::HeadSummary(int head, int slot) const {
  const size_t idx = static_cast<size_t>(head) * sim::kObsRows + slot;
  HeadSlotSummary s;
  s.n_present = present_count_[slot];
  s.share = steps_ > 0 ? weight_sum_[idx] / steps_ : kNaN;
  s.presence_rate = steps_ > 0 ? static_cast<double>(present_count_[slot]) / steps_ : kNaN;
  s.mean_when_present = s.n_present > 0 ? weight_sum_present_[idx] / s.n_present : kNaN;
  s.corr_distance = corr_[idx].Value();
  return s;
}

}  // namespace avdrl::evaluator
