#include "evaluator/trace_io.h"

#include <filesystem>
#include <fstream>

#include "absl/strings/str_split.h"
#include "common/util/csv.h"
#include "common/util/files.h"
#include "google/protobuf/io/zero_copy_stream_impl_lite.h"
#include "google/protobuf/util/delimited_message_util.h"
#include "google/protobuf/util/message_differencer.h"
#include "gtest/gtest.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

using google::protobuf::util::MessageDifferencer;

Trace SampleTrace(int heads, int episodes) {
  Trace t;
  t.header = test::MakeHeader(heads);
  t.header.set_seed(40);
  t.header.set_episodes(episodes);
  for (int e = 0; e < episodes; ++e) {
    proto::EpisodeTrace ep;
    ep.set_episode(e);
    ep.set_seed(40 + e);
    for (int s = 0; s < 3 + e; ++s) {
      proto::TraceStep st = test::MakeStep(s, 0.2, 2.0 * s, 25 + e, 1, s == 1 ? 0.7 : test::kInf, heads);
      test::SetSlot(&st, sim::kSlotLeftLeader, 30 + s, 0.25f, heads);
      st.set_throttle(0.1f * s);
      st.set_raw_steering(-1.5f);
      st.set_steering(-1.0f);
      *ep.add_steps() = st;
    }
    ep.mutable_final_ego()->set_x_m(100);
    ep.mutable_stats()->set_length(3 + e);
    t.episodes.push_back(ep);
  }
  return t;
}

TEST(TraceIo, RoundTripIsExact) {
  const Trace t = SampleTrace(2, 4);
  const std::string path = test::TempDir("rt") + "/trace.pb";
  ASSERT_TRUE(WriteTrace(path, t).ok());
  absl::StatusOr<Trace> back = ReadTrace(path);
  ASSERT_TRUE(back.ok()) << back.status();
  EXPECT_EQ(back->header.magic(), kTraceMagic);
  EXPECT_EQ(back->header.format_version(), static_cast<uint32_t>(proto::TRACE_FORMAT_CURRENT));
  EXPECT_EQ(back->header.seed(), 40u);
  ASSERT_EQ(back->episodes.size(), 4u);
  for (size_t i = 0; i < 4; ++i) {
    EXPECT_TRUE(MessageDifferencer::Equals(back->episodes[i], t.episodes[i])) << i;
  }
  EXPECT_TRUE(std::isinf(back->episodes[0].steps(0).ttc_s()));
  // A folder resolves to its trace.pb.
  EXPECT_EQ(ResolveTracePath(std::filesystem::path(path).parent_path().string()), path);
}

TEST(TraceIo, MissingFileIsNotFound) {
  absl::StatusOr<Trace> t = ReadTrace(test::TempDir("none") + "/trace.pb");
  EXPECT_EQ(t.status().code(), absl::StatusCode::kNotFound);
  EXPECT_NE(t.status().message().find("trace.pb"), std::string::npos);
}

TEST(TraceIo, OtherFilesAreRejected) {
  const std::string path = test::TempDir("other") + "/x.pb";
  ASSERT_TRUE(WriteFileAtomic(path, "episode,seed\n1,2\n").ok());
  absl::StatusOr<Trace> t = ReadTrace(path);
  EXPECT_EQ(t.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(t.status().message().find("not an avdrl trace"), std::string::npos) << t.status();
}

TEST(TraceIo, TruncatedFileNamesTheEpisode) {
  const Trace t = SampleTrace(1, 3);
  const std::string path = test::TempDir("trunc") + "/trace.pb";
  ASSERT_TRUE(WriteTrace(path, t).ok());
  const auto size = std::filesystem::file_size(path);
  std::filesystem::resize_file(path, size - 10);
  absl::StatusOr<Trace> back = ReadTrace(path);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(back.status().message().find("episode #2"), std::string::npos) << back.status();
}

TEST(TraceIo, FutureFormatVersionIsRefused) {
  Trace t = SampleTrace(1, 1);
  const std::string path = test::TempDir("ver") + "/trace.pb";
  ASSERT_TRUE(WriteTrace(path, t).ok());
  // Rewrite the header with version 99 by hand (the writer always stamps the current one).
  absl::StatusOr<std::string> bytes = ReadFile(path);
  ASSERT_TRUE(bytes.ok());
  proto::TraceHeader h = t.header;
  h.set_format_version(99);
  std::string out;
  {
    google::protobuf::io::StringOutputStream s(&out);
    ASSERT_TRUE(google::protobuf::util::SerializeDelimitedToZeroCopyStream(h, &s));
  }
  ASSERT_TRUE(WriteFileAtomic(path, out).ok());
  absl::StatusOr<Trace> back = ReadTrace(path);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kFailedPrecondition) << back.status();
}

TEST(TraceIo, WrongAttentionShapeIsRejected) {
  Trace t = SampleTrace(2, 1);
  t.episodes[0].mutable_steps(1)->mutable_attention()->RemoveLast();
  const std::string path = test::TempDir("shape") + "/trace.pb";
  ASSERT_TRUE(WriteTrace(path, t).ok());
  absl::StatusOr<Trace> back = ReadTrace(path);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(back.status().message().find("step 1"), std::string::npos) << back.status();
}

TEST(TraceIo, LaneOutsideTheRoadIsRejected) {
  Trace t = SampleTrace(1, 2);
  t.episodes[1].mutable_steps(2)->mutable_ego()->set_lane(3);  // a 3-lane road has lanes 0..2
  const std::string path = test::TempDir("lane") + "/trace.pb";
  ASSERT_TRUE(WriteTrace(path, t).ok());
  absl::StatusOr<Trace> back = ReadTrace(path);
  EXPECT_EQ(back.status().code(), absl::StatusCode::kInvalidArgument);
  EXPECT_NE(back.status().message().find("episode 1 step 2 is in lane 3"), std::string::npos)
      << back.status();
}

TEST(TraceIo, CsvExportHasOneRowPerStepAndTheDocumentedColumns) {
  const Trace t = SampleTrace(2, 2);
  const std::string dir = test::TempDir("csv");
  ASSERT_TRUE(WriteTrace(dir + "/trace.pb", t).ok());
  ASSERT_TRUE(ExportTraceCsv(dir + "/trace.pb", dir + "/trace.csv").ok());
  absl::StatusOr<CsvTable> csv = ReadNumericCsv(dir + "/trace.csv", true);
  ASSERT_TRUE(csv.ok()) << csv.status();
  EXPECT_EQ(csv->header, TraceCsvColumns(2));
  EXPECT_EQ(csv->header.size(), 13u + 6 * 9 + 5 + 2 * 7 + 4);
  ASSERT_EQ(csv->rows.size(), 3u + 4u);
  const auto& row = csv->rows[1];  // episode 0, step 1
  EXPECT_EQ(row[csv->Column("episode")], 0);
  EXPECT_EQ(row[csv->Column("step")], 1);
  EXPECT_DOUBLE_EQ(row[csv->Column("time_s")], 0.2);
  EXPECT_DOUBLE_EQ(row[csv->Column("ttc_s")], 0.7);
  EXPECT_EQ(row[csv->Column("left_leader_present")], 1);
  EXPECT_DOUBLE_EQ(row[csv->Column("left_leader_distance_m")], 31);
  EXPECT_EQ(row[csv->Column("leader_present")], 0);
  EXPECT_FLOAT_EQ(row[csv->Column("attn_h2_left_leader")], 0.25f);
  EXPECT_FLOAT_EQ(row[csv->Column("attn_h1_ego")], 0.75f);
  EXPECT_FLOAT_EQ(row[csv->Column("raw_steering")], -1.5f);
  EXPECT_TRUE(std::isinf(csv->rows[0][csv->Column("ttc_s")]));
  EXPECT_TRUE(std::isinf(row[csv->Column("leader_ttc_s")]));
}

}  // namespace
}  // namespace avdrl::evaluator
