#include "common/util/files.h"

#include <sys/stat.h>

#include <filesystem>

#include "common/util/proto_io.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/sim.pb.h"

namespace avdrl {
namespace {

using ::testing::HasSubstr;

std::string TempDir() {
  std::string tmpl = (std::filesystem::temp_directory_path() / "avdrl_files_XXXXXX").string();
  return mkdtemp(tmpl.data());
}

TEST(Files, AtomicWriteReplacesTheWholeFileAndLeavesNoTemporaries) {
  const std::string dir = TempDir();
  const std::string path = dir + "/f.txt";
  ASSERT_TRUE(WriteFileAtomic(path, "first").ok());
  ASSERT_TRUE(WriteFileAtomic(path, "second, longer").ok());
  EXPECT_EQ(*ReadFile(path), "second, longer");
  int entries = 0;
  for (const auto& e : std::filesystem::directory_iterator(dir)) {
    (void)e;
    ++entries;
  }
  EXPECT_EQ(entries, 1);
  std::filesystem::remove_all(dir);
}

TEST(Files, AtomicWriteGivesTheUsualFileMode) {
  const std::string dir = TempDir();
  const mode_t mask = ::umask(022);
  ASSERT_TRUE(WriteFileAtomic(dir + "/m.txt", "x").ok());
  ::umask(mask);
  struct stat st;
  ASSERT_EQ(::stat((dir + "/m.txt").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0644u);  // not mkstemp's 0600
  std::filesystem::remove_all(dir);
}

TEST(Files, ErrorsNameThePath) {
  EXPECT_EQ(ReadFile("/nonexistent/x").status().code(), absl::StatusCode::kNotFound);
  EXPECT_THAT(ReadFile("/tmp").status().message(), HasSubstr("is a directory"));
  EXPECT_THAT(WriteFileAtomic("/nonexistent/dir/x", "a").message(), HasSubstr("/nonexistent/dir/x"));
}

TEST(ProtoIo, TextRoundTripAndUnknownFieldsAreErrors) {
  const std::string dir = TempDir();
  proto::SimConfig c;
  c.set_lanes_count(3);
  ASSERT_TRUE(WriteTextProtoFile(dir + "/c.pbtxt", c).ok());
  proto::SimConfig back;
  ASSERT_TRUE(ReadTextProtoFile(dir + "/c.pbtxt", &back).ok());
  EXPECT_EQ(back.lanes_count(), 3);
  const absl::Status st = ParseTextProto("lanes_count: 3\nlane_count: 2\n", "my.pbtxt", &back);
  EXPECT_EQ(st.code(), absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(st.message(), HasSubstr("my.pbtxt"));
  EXPECT_THAT(st.message(), HasSubstr("line 2"));
  EXPECT_THAT(st.message(), HasSubstr("lane_count"));
  std::filesystem::remove_all(dir);
}

TEST(ProtoIo, CorruptBinaryFileIsDataLoss) {
  const std::string dir = TempDir();
  ASSERT_TRUE(WriteFileAtomic(dir + "/bad.pb", std::string("\xff\xff\xff\xff", 4)).ok());
  proto::SimConfig c;
  const absl::Status st = ReadBinaryProtoFile(dir + "/bad.pb", &c);
  EXPECT_EQ(st.code(), absl::StatusCode::kDataLoss);
  EXPECT_THAT(st.message(), HasSubstr("bad.pb"));
  std::filesystem::remove_all(dir);
}

TEST(AtomicFile, AppearsOnlyOnCommitAndIsReadableByOthers) {
  namespace fs = std::filesystem;
  const std::string dir = TempDir();
  const std::string path = dir + "/index.html";
  const mode_t old_mask = ::umask(022);
  {
    absl::StatusOr<std::unique_ptr<AtomicFile>> f = AtomicFile::Create(path);
    ASSERT_TRUE(f.ok()) << f.status();
    ASSERT_TRUE((*f)->Append("<html>").ok());
    EXPECT_FALSE(fs::exists(path));  // still the temporary
    ASSERT_TRUE((*f)->Append("</html>").ok());
    ASSERT_TRUE((*f)->Commit().ok());
    EXPECT_EQ((*f)->Commit().code(), absl::StatusCode::kFailedPrecondition);
    EXPECT_EQ((*f)->Append("x").code(), absl::StatusCode::kFailedPrecondition);
  }
  EXPECT_EQ(*ReadFile(path), "<html></html>");
  EXPECT_EQ(fs::status(path).permissions() & fs::perms::all, fs::perms(0644));  // 0666 less the umask
  // Without Commit the old file stays and no temporary is left behind.
  {
    absl::StatusOr<std::unique_ptr<AtomicFile>> f = AtomicFile::Create(path);
    ASSERT_TRUE(f.ok());
    ASSERT_TRUE((*f)->Append("half").ok());
  }
  EXPECT_EQ(*ReadFile(path), "<html></html>");
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1);
  // An explicit mode is taken as it is, whatever the umask (a secret key's 0600).
  ::umask(077);
  ASSERT_TRUE(WriteFileAtomic(dir + "/pub", "p", 0644).ok());
  ::umask(022);
  ASSERT_TRUE(WriteFileAtomic(dir + "/key", "k", 0600).ok());
  EXPECT_EQ(fs::status(dir + "/pub").permissions() & fs::perms::all, fs::perms(0644));
  EXPECT_EQ(fs::status(dir + "/key").permissions() & fs::perms::all, fs::perms(0600));
  ::umask(old_mask);
  fs::remove_all(dir);
}

TEST(AtomicFile, UnwritableFolderIsAnErrorNamingThePath) {
  absl::StatusOr<std::unique_ptr<AtomicFile>> f = AtomicFile::Create(TempDir() + "/no/such/folder/a.csv");
  EXPECT_EQ(f.status().code(), absl::StatusCode::kInternal);
  EXPECT_THAT(std::string(f.status().message()), HasSubstr("a.csv"));
}

}  // namespace
}  // namespace avdrl
