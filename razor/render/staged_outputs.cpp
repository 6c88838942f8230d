#include "razor/render/staged_outputs.h"

#include <unistd.h>

#include <filesystem>
#include <system_error>

#include "razor/core/error.h"

namespace razor {

namespace fs = std::filesystem;

void checkOutputPath(const std::string& path, const std::string& what) {
  if (path.empty()) throw Error("{}: the path is empty", what);
  const fs::path p(path);
  if (!p.has_filename() || p.filename() == "." || p.filename() == "..")
    throw Error("{} '{}': names a directory, not a file", what, path);
  const fs::path dir = p.has_parent_path() ? p.parent_path() : fs::path(".");
  std::error_code ec;
  if (!fs::exists(dir, ec)) throw Error("{} '{}': the directory '{}' does not exist", what, path, dir.string());
  if (!fs::is_directory(dir, ec)) throw Error("{} '{}': '{}' is not a directory", what, path, dir.string());
  if (fs::is_directory(p, ec)) throw Error("{} '{}': is a directory, not a file", what, path);
}

StagedOutputs::~StagedOutputs() {
  if (committed_) return;
  for (const auto& [temporary, final] : files_) {
    std::error_code ec;  // a temporary never written is no error
    fs::remove(temporary, ec);
  }
}

std::string StagedOutputs::stage(const std::string& path, const std::string& what) {
  checkOutputPath(path, what);
  const fs::path p(path);
  // ".name.razor-<pid>-<k>.ext": hidden, unique per process and file, the extension kept.
  const std::string name = "." + p.stem().string() + ".razor-" + std::to_string(getpid()) + "-" +
                           std::to_string(files_.size()) + p.extension().string();
  const std::string temporary = (p.has_parent_path() ? p.parent_path() / name : fs::path(name)).string();
  files_.emplace_back(temporary, path);
  return temporary;
}

void StagedOutputs::commit() {
  for (const auto& [temporary, final] : files_) {
    std::error_code ec;
    fs::rename(temporary, final, ec);
    if (ec) throw Error("cannot move '{}' into place as '{}': {}", temporary, final, ec.message());
  }
  committed_ = true;
}

}  // namespace razor
