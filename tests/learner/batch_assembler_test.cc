// The learner's batch assembly without sockets: chunks packed by the codec from slices of a known
// T x E batch, offered out of order, duplicated, stale and misshapen; the assembled batch is
// checked cell by cell against the whole it was cut from.
#include "learner/batch_assembler.h"

#include <map>
#include <string>
#include <vector>

#include "common/service/chunk_codec.h"
#include "gtest/gtest.h"

namespace avdrl::learner {
namespace {

constexpr int kObs = 35;

// The value of every cell of the whole batch, by global step t and env copy e (exact in float).
float Cell(int t, int e, int k = 0) { return static_cast<float>(t * 100 + e) + k / 64.0f; }

// A chunk of actor `actor` (env copies [env_begin, env_begin + n)) for steps [t0, t0 + steps).
proto::TrajectoryChunk MakeChunk(uint32_t actor, int env_begin, int n, int t0, int steps,
                                 bool imitation) {
  rl::RolloutBatch b;
  b.Resize(steps, n, imitation);
  for (int t = 0; t < steps; ++t) {
    for (int e = 0; e < n; ++e) {
      const int i = t * n + e, gt = t0 + t, ge = env_begin + e;
      for (int k = 0; k < kObs; ++k) b.observations[i * kObs + k] = Cell(gt, ge, k);
      for (int k = 0; k < 2; ++k) b.actions[i * 2 + k] = -Cell(gt, ge, k);
      b.log_probs[i] = Cell(gt, ge, 1);
      b.values[i] = Cell(gt, ge, 2);
      b.rewards[i] = Cell(gt, ge, 3);
      b.terminated[i] = (gt + ge) % 3 == 0;
      b.truncated[i] = (gt + ge) % 5 == 0;
      b.final_values[i] = Cell(gt, ge, 4);
      if (imitation) {
        for (int k = 0; k < 2; ++k) b.expert_means[i * 2 + k] = Cell(gt, ge, 5 + k);
        b.expert_values[i] = Cell(gt, ge, 7);
      }
    }
  }
  for (int e = 0; e < n; ++e) b.last_values[e] = Cell(t0 + steps, env_begin + e, 8);
  std::vector<sim::FinishedEpisode> episodes(1);
  episodes[0].env = 0;
  episodes[0].stats.episode_return = t0 * 10 + env_begin;  // tells the chunks apart
  episodes[0].stats.length = steps;
  proto::TrajectoryChunk c;
  service::PackChunk(b, episodes, env_begin, imitation, &c);
  c.set_actor_id(actor);
  c.set_phase(imitation ? proto::PHASE_IMITATION : proto::PHASE_PPO);
  return c;
}

// Checks columns [col, col + n) of `b` hold env copies [env_begin, env_begin + n) of the whole.
void ExpectColumns(const rl::RolloutBatch& b, int col, int env_begin, int n, int t0, bool imitation) {
  const int E = b.num_envs;
  for (int t = 0; t < b.num_steps; ++t) {
    for (int e = 0; e < n; ++e) {
      const int i = t * E + col + e, gt = t0 + t, ge = env_begin + e;
      SCOPED_TRACE(testing::Message() << "step " << t << " column " << col + e);
      for (int k = 0; k < kObs; ++k) ASSERT_EQ(b.observations[i * kObs + k], Cell(gt, ge, k));
      for (int k = 0; k < 2; ++k) ASSERT_EQ(b.actions[i * 2 + k], -Cell(gt, ge, k));
      ASSERT_EQ(b.log_probs[i], Cell(gt, ge, 1));
      ASSERT_EQ(b.values[i], Cell(gt, ge, 2));
      ASSERT_EQ(b.rewards[i], Cell(gt, ge, 3));
      ASSERT_EQ(b.terminated[i], (gt + ge) % 3 == 0);
      ASSERT_EQ(b.truncated[i], (gt + ge) % 5 == 0);
      ASSERT_EQ(b.final_values[i], Cell(gt, ge, 4));
      if (imitation) {
        ASSERT_EQ(b.expert_means[i * 2 + 1], Cell(gt, ge, 6));
        ASSERT_EQ(b.expert_values[i], Cell(gt, ge, 7));
      }
    }
  }
}

std::map<uint32_t, ActorInfo> Actors(std::vector<std::pair<uint32_t, std::pair<int, int>>> list) {
  std::map<uint32_t, ActorInfo> m;
  for (const auto& [id, range] : list) {
    ActorInfo a;
    a.id = id;
    a.env_begin = range.first;
    a.num_envs = range.second;
    m[id] = a;
  }
  return m;
}

CollectionState Now(int64_t version, bool imitation = false) {
  CollectionState s;
  s.version = version;
  s.phase = imitation ? proto::PHASE_IMITATION : proto::PHASE_PPO;
  return s;
}

TEST(SyncAssemblerTest, ChunksInAnyOrderMakeTheCollectorsLayout) {
  for (bool imitation : {false, true}) {
    SCOPED_TRACE(imitation ? "imitation" : "ppo");
    // Two actors: 7 owns env copies [2, 5), 3 owns [0, 2); 2 chunks of 4 steps a batch.
    SyncAssembler a(4, 2);
    a.Begin(9, Actors({{7, {2, 3}}, {3, {0, 2}}}));
    EXPECT_TRUE(a.active());
    EXPECT_EQ(a.actors(), (std::vector<uint32_t>{3, 7}));
    auto chunk = [&](uint32_t actor, int begin, int n, int k) {
      proto::TrajectoryChunk c = MakeChunk(actor, begin, n, 4 * k, 4, imitation);
      c.set_batch_id(9);
      c.set_chunk_index(k);
      c.set_policy_version(6);
      return c;
    };
    const CollectionState now = Now(6, imitation);
    EXPECT_EQ(a.Add(chunk(7, 2, 3, 1), now), std::nullopt);
    EXPECT_EQ(a.Add(chunk(7, 2, 3, 1), now), service::Reject::kDuplicate);
    EXPECT_FALSE(a.Complete());
    EXPECT_EQ(a.Add(chunk(3, 0, 2, 1), now), std::nullopt);
    EXPECT_EQ(a.PendingSteps(), 4 * 3 + 4 * 2);
    // Not this batch's: another batch id, another version, an actor outside the batch, a chunk
    // index past the batch, a chunk of the wrong width.
    proto::TrajectoryChunk other_batch = chunk(3, 0, 2, 0);
    other_batch.set_batch_id(8);
    EXPECT_EQ(a.Add(other_batch, now), service::Reject::kStale);
    proto::TrajectoryChunk old = chunk(3, 0, 2, 0);
    old.set_policy_version(5);
    EXPECT_EQ(a.Add(old, now), service::Reject::kStale);
    EXPECT_EQ(a.Add(chunk(4, 0, 2, 0), now), service::Reject::kStale);
    proto::TrajectoryChunk past = chunk(3, 0, 2, 0);
    past.set_chunk_index(2);
    EXPECT_EQ(a.Add(past, now), service::Reject::kShape);
    EXPECT_EQ(a.Add(chunk(3, 0, 3, 0), now), service::Reject::kShape);
    EXPECT_FALSE(a.Complete());
    EXPECT_EQ(a.Add(chunk(7, 2, 3, 0), now), std::nullopt);
    EXPECT_EQ(a.Add(chunk(3, 0, 2, 0), now), std::nullopt);
    ASSERT_TRUE(a.Complete());

    AssembledBatch out;
    a.Assemble(imitation, 7, &out);
    EXPECT_FALSE(a.active());
    EXPECT_EQ(a.PendingSteps(), 0);
    ASSERT_EQ(out.batch.num_steps, 8);
    ASSERT_EQ(out.batch.num_envs, 5);
    ExpectColumns(out.batch, 0, 0, 5, 0, imitation);  // env index order, then steps
    for (int e = 0; e < 5; ++e) EXPECT_EQ(out.batch.last_values[e], Cell(8, e, 8)) << e;
    EXPECT_EQ(out.lags, (std::vector<int64_t>{1, 1, 1, 1}));
    // Episodes in the batch's order: actor 3's chunks 0 and 1, then actor 7's.
    std::vector<double> returns;
    for (const proto::EpisodeSummary& ep : out.episodes) returns.push_back(ep.episode_return());
    EXPECT_EQ(returns, (std::vector<double>{0, 40, 2, 42}));
    EXPECT_TRUE(rl::ValidateRolloutBatch(out.batch, imitation).ok());
  }
}

TEST(SyncAssemblerTest, ADeadActorLeavesTheBatchAndAnEmptyBatchEnds) {
  SyncAssembler a(4, 1);
  a.Begin(1, Actors({{1, {0, 2}}, {2, {2, 2}}}));
  proto::TrajectoryChunk c = MakeChunk(1, 0, 2, 0, 4, false);
  c.set_batch_id(1);
  ASSERT_EQ(a.Add(c, Now(0)), std::nullopt);
  EXPECT_FALSE(a.Complete());
  EXPECT_FALSE(a.ActorDied(5)) << "not in the batch";
  EXPECT_TRUE(a.ActorDied(2));
  ASSERT_TRUE(a.Complete());
  AssembledBatch out;
  a.Assemble(false, 0, &out);
  EXPECT_EQ(out.batch.num_envs, 2);
  ExpectColumns(out.batch, 0, 0, 2, 0, false);

  a.Begin(2, Actors({{1, {0, 2}}}));
  EXPECT_TRUE(a.ActorDied(1));
  EXPECT_FALSE(a.active());
  EXPECT_FALSE(a.Complete());
  proto::TrajectoryChunk late = MakeChunk(1, 0, 2, 0, 4, false);
  late.set_batch_id(2);
  EXPECT_EQ(a.Add(late, Now(0)), service::Reject::kStale) << "no batch is being collected";
}

TEST(LaggedAssemblerTest, OldestChunksMakeTheBatchInActorThenSequenceOrder) {
  // Batches of 12 env steps; chunks of 2 steps x 2 or 3 envs.
  LaggedAssembler a(2, 12);
  auto chunk = [](uint32_t actor, uint64_t seq, int begin, int n, int64_t version) {
    proto::TrajectoryChunk c = MakeChunk(actor, begin, n, 0, 2, false);
    c.set_sequence(seq);
    c.set_policy_version(version);
    return c;
  };
  CollectionState now = Now(10);
  now.sync = false;
  now.max_policy_lag = 2;
  EXPECT_EQ(a.Add(chunk(2, 5, 3, 3, 9), now), std::nullopt);   // 6 steps
  EXPECT_EQ(a.Add(chunk(1, 8, 0, 2, 7), now), service::Reject::kStale) << "lag 3 > 2";
  proto::TrajectoryChunk imitation = chunk(1, 8, 0, 2, 10);
  imitation.set_phase(proto::PHASE_IMITATION);
  EXPECT_EQ(a.Add(imitation, now), service::Reject::kStale) << "another phase";
  proto::TrajectoryChunk long_chunk = MakeChunk(1, 0, 2, 0, 4, false);
  long_chunk.set_policy_version(10);
  EXPECT_EQ(a.Add(long_chunk, now), service::Reject::kShape);
  EXPECT_EQ(a.Add(chunk(1, 9, 0, 2, 8), now), std::nullopt);   // 4 steps
  EXPECT_FALSE(a.Complete());
  EXPECT_EQ(a.Add(chunk(1, 7, 0, 2, 10), now), std::nullopt);  // 4 steps: 14 >= 12
  EXPECT_EQ(a.Add(chunk(2, 6, 3, 3, 10), now), std::nullopt);  // waits for the next batch
  ASSERT_TRUE(a.Complete());
  EXPECT_EQ(a.PendingSteps(), 20);

  AssembledBatch out;
  a.Assemble(false, 10, &out);
  ASSERT_EQ(out.batch.num_steps, 2);
  ASSERT_EQ(out.batch.num_envs, 7);
  // (actor, sequence) order: actor 1 seq 7, actor 1 seq 9, actor 2 seq 5; each its own columns.
  ExpectColumns(out.batch, 0, 0, 2, 0, false);
  ExpectColumns(out.batch, 2, 0, 2, 0, false);
  ExpectColumns(out.batch, 4, 3, 3, 0, false);
  EXPECT_EQ(out.lags, (std::vector<int64_t>{0, 2, 1}));
  for (int e = 0; e < 2; ++e) EXPECT_EQ(out.batch.last_values[e], Cell(2, e, 8));
  EXPECT_EQ(out.batch.last_values[4], Cell(2, 3, 8));
  EXPECT_EQ(a.PendingSteps(), 6);
  EXPECT_FALSE(a.Complete());
}

TEST(ChunkStalenessTest, OneRuleForBothModes) {
  proto::TrajectoryChunk c;
  c.set_phase(proto::PHASE_PPO);
  c.set_policy_version(4);
  c.set_batch_id(3);
  CollectionState sync = Now(4);
  sync.batch_id = 3;
  sync.actor_in_batch = true;
  EXPECT_EQ(ChunkStaleness(c, sync), std::nullopt);
  CollectionState s = sync;
  s.actor_in_batch = false;
  EXPECT_NE(ChunkStaleness(c, s), std::nullopt);
  s = sync;
  s.batch_id = 4;
  ASSERT_NE(ChunkStaleness(c, s), std::nullopt);
  EXPECT_EQ(*ChunkStaleness(c, s), "version 4 batch 3 is not the batch being collected");
  s = sync;
  s.version = 5;
  EXPECT_NE(ChunkStaleness(c, s), std::nullopt);
  s = sync;
  s.phase = proto::PHASE_IMITATION;
  EXPECT_EQ(*ChunkStaleness(c, s), "from another training phase");

  CollectionState lagged = Now(6);
  lagged.sync = false;
  lagged.max_policy_lag = 2;
  EXPECT_EQ(ChunkStaleness(c, lagged), std::nullopt);  // lag 2
  lagged.version = 7;
  EXPECT_EQ(*ChunkStaleness(c, lagged), "lag 3 > max 2");
}

}  // namespace
}  // namespace avdrl::learner
