#include "razor/render/staged_outputs.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <optional>

#include "razor/core/error.h"
#include "razor/testing/temp_dir.h"

namespace razor {
namespace {

namespace fs = std::filesystem;
using testing_support::TempDir;

std::string contents(const std::string& path) {
  std::ifstream in(path);
  return std::string(std::istreambuf_iterator<char>(in), {});
}

TEST(StagedOutputs, FilesAppearUnderTheirNamesOnlyOnCommit) {
  TempDir dir;
  dir.write("old.json", "old");
  StagedOutputs outputs;
  const std::string image = outputs.stage(dir.path("a.exr"), "--out");
  const std::string stats = outputs.stage(dir.path("old.json"), "--stats");
  EXPECT_EQ(fs::path(image).parent_path(), fs::path(dir.path("a.exr")).parent_path());  // beside its final name
  EXPECT_EQ(fs::path(image).extension(), ".exr");                   // writers choose by extension
  std::ofstream(image) << "image";
  std::ofstream(stats) << "new";
  EXPECT_FALSE(fs::exists(dir.path("a.exr")));
  EXPECT_EQ(contents(dir.path("old.json")), "old");  // replaced whole or not at all
  outputs.commit();
  EXPECT_EQ(contents(dir.path("a.exr")), "image");
  EXPECT_EQ(contents(dir.path("old.json")), "new");
  EXPECT_FALSE(fs::exists(image));
  size_t files = 0;
  for (const auto& entry : fs::directory_iterator(dir.path())) files += entry.is_regular_file();
  EXPECT_EQ(files, 2u);  // no temporaries left
}

TEST(StagedOutputs, AFailedRunLeavesNothingBehind) {
  TempDir dir;
  {
    StagedOutputs outputs;
    std::ofstream(outputs.stage(dir.path("a.exr"), "--out")) << "image";
    outputs.stage(dir.path("never_written.png"), "--png");
    // The run fails here: the outputs go out of scope uncommitted.
  }
  EXPECT_TRUE(fs::is_empty(dir.path()));
}

TEST(StagedOutputs, AMissingDirectoryIsRefusedNamingTheOption) {
  TempDir dir;
  StagedOutputs outputs;
  try {
    outputs.stage(dir.path("no/such/dir/stats.json"), "--stats");
    ADD_FAILURE() << "staged into a missing directory";
  } catch (const Error& e) {
    const std::string message = e.what();
    EXPECT_NE(message.find("--stats"), std::string::npos) << message;
    EXPECT_NE(message.find("does not exist"), std::string::npos) << message;
  }
  EXPECT_THROW(outputs.stage(dir.path(), "--out"), Error);  // a directory is no file
  EXPECT_THROW(outputs.stage("", "--png"), Error);
}

}  // namespace
}  // namespace razor
