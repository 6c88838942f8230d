// Shared by the fuzz targets: a private scratch directory per process, and writing one input
// to a file in it (the parsers read paths, so the input goes through the file system; on
// Linux the directory is in /dev/shm when it exists, which keeps this off the disk).
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

namespace razor::fuzz {

inline const std::filesystem::path& scratchDirectory() {
  static const std::filesystem::path dir = [] {
    std::error_code ec;
    const std::filesystem::path base = std::filesystem::exists("/dev/shm", ec) ? "/dev/shm" : std::filesystem::temp_directory_path();
    std::filesystem::path d = base / ("razor-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    std::atexit([] { std::error_code e; std::filesystem::remove_all(scratchDirectory(), e); });
    return d;
  }();
  return dir;
}

inline std::string writeInput(const char* name, const uint8_t* data, size_t size) {
  const std::filesystem::path path = scratchDirectory() / name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
  return path.string();
}

}  // namespace razor::fuzz
