#include "evaluator/output_file.h"

#include <filesystem>

#include "common/util/files.h"
#include "gtest/gtest.h"
#include "tests/evaluator/test_util.h"

namespace avdrl::evaluator {
namespace {

namespace fs = std::filesystem;

TEST(OutputFile, AppearsOnlyOnCommitAndIsReadableByOthers) {
  const std::string dir = test::TempDir("out");
  const std::string path = dir + "/index.html";
  {
    absl::StatusOr<std::unique_ptr<StreamingFile>> f = StreamingFile::Create(path);
    ASSERT_TRUE(f.ok()) << f.status();
    ASSERT_TRUE((*f)->Append("<html>").ok());
    EXPECT_FALSE(fs::exists(path));  // still the temporary
    ASSERT_TRUE((*f)->Append("</html>").ok());
    ASSERT_TRUE((*f)->Commit().ok());
    EXPECT_EQ((*f)->Commit().code(), absl::StatusCode::kFailedPrecondition);
  }
  EXPECT_EQ(*ReadFile(path), "<html></html>");
  const fs::perms p = fs::status(path).permissions();
  EXPECT_NE(p & fs::perms::others_read, fs::perms::none);
  EXPECT_NE(p & fs::perms::group_read, fs::perms::none);
  // Without Commit the old file stays and no temporary is left behind.
  {
    absl::StatusOr<std::unique_ptr<StreamingFile>> f = StreamingFile::Create(path);
    ASSERT_TRUE(f.ok());
    ASSERT_TRUE((*f)->Append("half").ok());
  }
  EXPECT_EQ(*ReadFile(path), "<html></html>");
  int files = 0;
  for ([[maybe_unused]] const auto& e : fs::directory_iterator(dir)) ++files;
  EXPECT_EQ(files, 1);
  ASSERT_TRUE(WriteOutputFile(path, "new").ok());
  EXPECT_EQ(*ReadFile(path), "new");
}

TEST(OutputFile, UnwritableFolderIsAnError) {
  absl::StatusOr<std::unique_ptr<StreamingFile>> f =
      StreamingFile::Create(test::TempDir("x") + "/no/such/folder/a.csv");
  EXPECT_EQ(f.status().code(), absl::StatusCode::kInternal);
  EXPECT_NE(f.status().message().find("a.csv"), std::string::npos) << f.status();
}

}  // namespace
}  // namespace avdrl::evaluator
