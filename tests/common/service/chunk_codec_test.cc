// The chunk codec against a naive index oracle: PackChunk writes element (t, e[, k]) of a batch at
// (t * E + e)[ * K + k] of the chunk's arrays, PlaceChunk puts it at step t0 + t and column col + e
// of a larger batch, and episode summaries survive the round trip.
#include "common/service/chunk_codec.h"

#include <cstdint>
#include <vector>

#include "common/service/chunk.h"
#include "gtest/gtest.h"

namespace avdrl::service {
namespace {

// A value that names its array, step, copy and component, so a misplaced value is seen (exact in
// float, and within the +-1000 a chunk may carry, for t, e < 10 and k < 64).
float V(int array, int t, int e, int k) { return static_cast<float>(array * 100 + t * 10 + e) + k / 64.0f; }

// A batch whose every value is V(array, t, e, k).
rl::RolloutBatch Labelled(int steps, int envs, bool labels) {
  rl::RolloutBatch b;
  b.Resize(steps, envs, labels);
  auto v = V;
  for (int t = 0; t < steps; ++t) {
    for (int e = 0; e < envs; ++e) {
      const int64_t i = int64_t{t} * envs + e;
      for (int k = 0; k < rl::kObsSize; ++k) b.observations[i * rl::kObsSize + k] = v(1, t, e, k);
      for (int k = 0; k < rl::kActionDim; ++k) b.actions[i * rl::kActionDim + k] = v(2, t, e, k);
      b.log_probs[i] = v(3, t, e, 0);
      b.values[i] = v(4, t, e, 0);
      b.rewards[i] = v(5, t, e, 0);
      b.final_values[i] = v(6, t, e, 0);
      b.terminated[i] = static_cast<uint8_t>((t + e) % 2);
      b.truncated[i] = static_cast<uint8_t>((t * e) % 3 == 1);
      if (labels) {
        for (int k = 0; k < rl::kActionDim; ++k) b.expert_means[i * rl::kActionDim + k] = v(7, t, e, k);
        b.expert_values[i] = v(8, t, e, 0);
      }
    }
  }
  for (int e = 0; e < envs; ++e) b.last_values[e] = v(9, 0, e, 0);
  return b;
}

std::vector<sim::FinishedEpisode> SomeEpisodes() {
  std::vector<sim::FinishedEpisode> eps(2);
  eps[0].env = 1;
  eps[0].stats.episode_return = 12.5;
  eps[0].stats.length = 33;
  eps[0].stats.crashed = true;
  eps[0].stats.distance_m = 401.25;
  eps[0].stats.mean_speed_mps = 21.75;
  eps[1].env = 0;
  eps[1].stats.episode_return = -0.5;
  eps[1].stats.length = 200;
  eps[1].stats.offroad = true;
  eps[1].stats.distance_m = 812.5;
  eps[1].stats.mean_speed_mps = 20.25;
  return eps;
}

TEST(ChunkCodecTest, PackWritesTheStepMajorLayoutAndAValidChunk) {
  for (bool labels : {false, true}) {
    const int steps = 3, envs = 4, env_begin = 6;
    const rl::RolloutBatch b = Labelled(steps, envs, labels);
    proto::TrajectoryChunk c;
    c.set_protocol(kProtocolVersion);
    PackChunk(b, SomeEpisodes(), env_begin, labels, &c);
    EXPECT_FALSE(ValidateChunk(c, ChunkShape{}).has_value()) << ValidateChunk(c, ChunkShape{})->message;
    EXPECT_EQ(c.num_steps(), steps);
    EXPECT_EQ(c.num_envs(), envs);
    EXPECT_EQ(c.env_begin(), env_begin);
    for (int t = 0; t < steps; ++t) {
      for (int e = 0; e < envs; ++e) {
        const int i = t * envs + e;  // the wire's index, written out by hand
        EXPECT_EQ(c.observations(i * 35 + 34), V(1, t, e, 34));
        EXPECT_EQ(c.actions(i * 2 + 1), V(2, t, e, 1));
        EXPECT_EQ(c.log_probs(i), V(3, t, e, 0));
        EXPECT_EQ(c.values(i), V(4, t, e, 0));
        EXPECT_EQ(c.rewards(i), V(5, t, e, 0));
        EXPECT_EQ(c.truncation_values(i), V(6, t, e, 0));
        EXPECT_EQ(c.terminated()[i], static_cast<char>((t + e) % 2));
        EXPECT_EQ(c.truncated()[i], static_cast<char>((t * e) % 3 == 1));
        if (labels) {
          EXPECT_EQ(c.expert_means(i * 2), V(7, t, e, 0));
          EXPECT_EQ(c.expert_values(i), V(8, t, e, 0));
        }
      }
    }
    EXPECT_EQ(c.expert_means_size(), labels ? steps * envs * 2 : 0);
    ASSERT_EQ(c.last_values_size(), envs);
    EXPECT_EQ(c.last_values(3), V(9, 0, 3, 0));
    // Episodes keep their order and get global copy indices.
    ASSERT_EQ(c.episodes_size(), 2);
    EXPECT_EQ(c.episodes(0).env(), env_begin + 1);
    EXPECT_EQ(c.episodes(1).env(), env_begin + 0);
    EXPECT_TRUE(c.episodes(0).crashed());
    EXPECT_TRUE(c.episodes(1).offroad());
  }
}

TEST(ChunkCodecTest, PackReplacesAnEarlierBody) {
  proto::TrajectoryChunk c;
  PackChunk(Labelled(4, 3, true), SomeEpisodes(), 0, true, &c);
  c.set_actor_id(7);
  PackChunk(Labelled(2, 2, false), {}, 5, false, &c);
  EXPECT_EQ(c.actor_id(), 7u);  // the header is the caller's
  EXPECT_EQ(c.observations_size(), 2 * 2 * 35);
  EXPECT_EQ(c.terminated().size(), 4u);
  EXPECT_EQ(c.expert_means_size(), 0);
  EXPECT_EQ(c.expert_values_size(), 0);
  EXPECT_EQ(c.episodes_size(), 0);
  c.set_protocol(kProtocolVersion);
  EXPECT_FALSE(ValidateChunk(c, ChunkShape{}).has_value());
}

TEST(ChunkCodecTest, PlaceIsTheInverseOfPackAtAnyOffset) {
  for (bool labels : {false, true}) {
    const int steps = 3, envs = 2, t0 = 3, col = 5;
    const rl::RolloutBatch part = Labelled(steps, envs, labels);
    proto::TrajectoryChunk c;
    PackChunk(part, {}, 0, labels, &c);
    rl::RolloutBatch whole;
    whole.Resize(8, 9, labels);
    const float kUntouched = -1.5f;
    for (auto* v : {&whole.observations, &whole.actions, &whole.log_probs, &whole.values, &whole.rewards,
                    &whole.final_values, &whole.expert_means, &whole.expert_values}) {
      std::fill(v->begin(), v->end(), kUntouched);
    }
    std::fill(whole.terminated.begin(), whole.terminated.end(), 7);
    std::fill(whole.truncated.begin(), whole.truncated.end(), 7);
    PlaceChunk(c, t0, col, labels, &whole);
    for (int t = 0; t < whole.num_steps; ++t) {
      for (int e = 0; e < whole.num_envs; ++e) {
        const int64_t w = int64_t{t} * whole.num_envs + e;
        const bool inside = t >= t0 && t < t0 + steps && e >= col && e < col + envs;
        const int64_t p = int64_t{t - t0} * envs + (e - col);
        for (int k = 0; k < rl::kObsSize; ++k) {
          EXPECT_EQ(whole.observations[w * 35 + k], inside ? part.observations[p * 35 + k] : kUntouched);
        }
        for (int k = 0; k < rl::kActionDim; ++k) {
          EXPECT_EQ(whole.actions[w * 2 + k], inside ? part.actions[p * 2 + k] : kUntouched);
          if (labels) {
            EXPECT_EQ(whole.expert_means[w * 2 + k], inside ? part.expert_means[p * 2 + k] : kUntouched);
          }
        }
        EXPECT_EQ(whole.log_probs[w], inside ? part.log_probs[p] : kUntouched);
        EXPECT_EQ(whole.values[w], inside ? part.values[p] : kUntouched);
        EXPECT_EQ(whole.rewards[w], inside ? part.rewards[p] : kUntouched);
        EXPECT_EQ(whole.final_values[w], inside ? part.final_values[p] : kUntouched);
        EXPECT_EQ(whole.terminated[w], inside ? part.terminated[p] : 7);
        EXPECT_EQ(whole.truncated[w], inside ? part.truncated[p] : 7);
        if (labels) {
          EXPECT_EQ(whole.expert_values[w], inside ? part.expert_values[p] : kUntouched);
        }
      }
    }
  }
}

TEST(ChunkCodecTest, EpisodeSummariesRoundTrip) {
  for (const sim::FinishedEpisode& f : SomeEpisodes()) {
    const proto::EpisodeSummary s = ToEpisodeSummary(40 + f.env, f.stats);
    EXPECT_EQ(s.env(), 40 + f.env);
    const sim::EpisodeStats back = ToEpisodeStats(s);
    EXPECT_EQ(back.episode_return, f.stats.episode_return);
    EXPECT_EQ(back.length, f.stats.length);
    EXPECT_EQ(back.crashed, f.stats.crashed);
    EXPECT_EQ(back.offroad, f.stats.offroad);
    EXPECT_EQ(back.distance_m, f.stats.distance_m);
    EXPECT_EQ(back.mean_speed_mps, f.stats.mean_speed_mps);
  }
}

}  // namespace
}  // namespace avdrl::service
