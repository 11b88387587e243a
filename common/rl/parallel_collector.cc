#include "common/rl/parallel_collector.h"

#include <algorithm>

#include "common/nn/check.h"

namespace avdrl::rl {

ParallelCollector::ParallelCollector(const sim::SimParams* params, int num_envs, uint64_t seed_base,
                                     int threads)
    : num_envs_(num_envs), runner_(std::max(1, std::min(threads, num_envs))) {
  AVDRL_CHECK(num_envs >= 1 && threads >= 1);
  const int parts = runner_.num_parts();
  groups_.resize(static_cast<size_t>(parts));
  for (int g = 0; g < parts; ++g) {
    Group& group = groups_[g];
    // Contiguous and as even as possible: the first (E mod P) groups get one more copy.
    group.begin = g * (num_envs / parts) + std::min(g, num_envs % parts);
    group.end = group.begin + num_envs / parts + (g < num_envs % parts ? 1 : 0);
    group.env = std::make_unique<SimVectorEnv>(params, group.end - group.begin, seed_base + group.begin);
  }
}

void ParallelCollector::Collect(const PolicyRef& acting, const PolicyRef* labeler, bool deterministic,
                                std::vector<Rng>* noise, int steps, RolloutBatch* batch,
                                std::vector<sim::FinishedEpisode>* episodes) {
  AVDRL_CHECK(deterministic || static_cast<int>(noise->size()) == num_envs_);
  for (Group& g : groups_) {
    g.noise.clear();
    if (!deterministic) g.noise.assign(noise->begin() + g.begin, noise->begin() + g.end);
    g.episodes.clear();
    g.episode_steps.clear();
  }
  runner_.Run([&](int part) {
    Group& g = groups_[part];
    g.collector.Collect(g.env.get(), acting, labeler, deterministic, &g.noise, steps, &g.batch, &g.episodes,
                        &g.episode_steps);
  });
  batch->Resize(steps, num_envs_, labeler != nullptr);
  for (Group& g : groups_) {
    if (!deterministic) std::copy(g.noise.begin(), g.noise.end(), noise->begin() + g.begin);
    PlaceEnvColumns(g.batch, g.begin, batch);
  }
  // Episodes in the order one collector appends them: by step, then by copy (groups are in copy
  // order and each group's episodes of one step are in copy order).
  std::vector<size_t> next(groups_.size(), 0);
  for (int t = 0; t < steps; ++t) {
    for (size_t gi = 0; gi < groups_.size(); ++gi) {
      Group& g = groups_[gi];
      for (; next[gi] < g.episodes.size() && g.episode_steps[next[gi]] == t; ++next[gi]) {
        sim::FinishedEpisode e = g.episodes[next[gi]];
        e.env += g.begin;
        episodes->push_back(e);
      }
    }
  }
}

}  // namespace avdrl::rl
