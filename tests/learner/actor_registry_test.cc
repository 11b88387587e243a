#include "learner/actor_registry.h"

#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace avdrl::learner {
namespace {

using ::testing::HasSubstr;

proto::Hello HelloFor(int envs) {
  proto::Hello h;
  h.set_num_envs(envs);
  h.set_hostname("h");
  return h;
}

TEST(ActorRegistry, AssignsContiguousRangesAndRefusesWhenFull) {
  ActorRegistry r(16, std::chrono::milliseconds(3000));
  const auto t0 = Clock::now();
  auto a = r.Register(HelloFor(8), t0);
  auto b = r.Register(HelloFor(4), t0);
  ASSERT_TRUE(a.ok() && b.ok());
  EXPECT_EQ((*a)->env_begin, 0);
  EXPECT_EQ((*b)->env_begin, 8);
  EXPECT_NE((*a)->id, (*b)->id);
  auto c = r.Register(HelloFor(8), t0);
  ASSERT_FALSE(c.ok());
  EXPECT_EQ(c.status().code(), absl::StatusCode::kResourceExhausted);
  EXPECT_THAT(c.status().message(), HasSubstr("4 are free"));
  auto d = r.Register(HelloFor(0), t0);  // 0: all that is left
  ASSERT_TRUE(d.ok());
  EXPECT_EQ((*d)->env_begin, 12);
  EXPECT_EQ((*d)->num_envs, 4);
  EXPECT_EQ(r.assigned_envs(), 16);
}

TEST(ActorRegistry, ExpiresSilentActorsAndFreesTheirRange) {
  ActorRegistry r(8, std::chrono::milliseconds(3000));
  const auto t0 = Clock::now();
  const uint32_t a = (*r.Register(HelloFor(4), t0))->id;
  const uint32_t b = (*r.Register(HelloFor(4), t0))->id;
  EXPECT_TRUE(r.Touch(b, t0 + std::chrono::milliseconds(2500)));
  EXPECT_TRUE(r.ExpireDead(t0 + std::chrono::milliseconds(2900)).empty());
  const auto dead = r.ExpireDead(t0 + std::chrono::milliseconds(3100));
  EXPECT_EQ(dead, std::vector<uint32_t>{a});
  EXPECT_FALSE(r.Touch(a, t0 + std::chrono::milliseconds(3200)));
  EXPECT_EQ(r.alive_count(), 1);
  // A new actor gets the freed range; ids are not reused.
  auto c = r.Register(HelloFor(4), t0);
  ASSERT_TRUE(c.ok());
  EXPECT_EQ((*c)->env_begin, 0);
  EXPECT_NE((*c)->id, a);
}

TEST(ActorRegistry, ReadmitsAReturningActorWithItsIdRangeAndSequence) {
  ActorRegistry r(8, std::chrono::milliseconds(1000));
  const auto t0 = Clock::now();
  const ActorInfo* first = *r.Register(HelloFor(4), t0);
  const uint32_t id = first->id;
  (void)*r.Register(HelloFor(4), t0);  // occupies [4, 8)
  ASSERT_EQ(first->env_begin, 0);
  r.SetLastSequence(id, 41);
  r.ExpireDead(t0 + std::chrono::seconds(5));  // both expire
  proto::Hello back = HelloFor(4);
  back.set_previous_actor_id(id);
  back.set_previous_env_begin(4);
  auto again = r.Register(back, t0 + std::chrono::seconds(6));
  ASSERT_TRUE(again.ok());
  EXPECT_EQ((*again)->id, id);
  EXPECT_EQ((*again)->env_begin, 4);
  EXPECT_EQ((*again)->last_sequence, 41);  // chunks already accepted are not accepted again
  EXPECT_EQ(r.LastSequence(id), 41);
}

}  // namespace
}  // namespace avdrl::learner
