// The files a run writes (images, PNGs, the stats JSON), staged: each is written under a
// temporary name in its own directory and renamed into place only once the whole run has
// succeeded, so a run that fails at any point (a bad --stats path after the frames, a full disk,
// an error in frame 7 of 10) leaves no partial output behind, and an existing file at that path
// is replaced whole or not at all.
#pragma once

#include <string>
#include <utility>
#include <vector>

namespace razor {

class StagedOutputs {
 public:
  StagedOutputs() = default;
  ~StagedOutputs();  // removes every temporary not committed
  StagedOutputs(const StagedOutputs&) = delete;
  StagedOutputs& operator=(const StagedOutputs&) = delete;

  // The temporary path to write `path` to: beside it (a rename never crosses file systems) and
  // with its extension (writers choose the format by it). Throws razor::Error naming `what`
  // (the option) when the directory does not exist, before anything is rendered.
  std::string stage(const std::string& path, const std::string& what);
  // Renames every staged file onto its path, in the order staged. Throws razor::Error.
  void commit();

  const std::vector<std::pair<std::string, std::string>>& files() const { return files_; }

 private:
  std::vector<std::pair<std::string, std::string>> files_;  // (temporary, final)
  bool committed_ = false;
};

// Checks that `path` can be staged (its directory exists and is one); throws razor::Error.
void checkOutputPath(const std::string& path, const std::string& what);

}  // namespace razor
