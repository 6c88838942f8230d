// Per-frame statistics: each stage counts its own work so experiments can explain their times.
// Render threads count into their own ThreadCounters (no sharing, no atomics) and the frame
// sums them at the end.
#pragma once

#include <array>
#include <chrono>
#include <cstdint>
#include <string>
#include <vector>

#include <x86intrin.h>

#include "razor/core/ray.h"

namespace razor {

struct ThreadCounters {
  std::array<uint64_t, size_t(RayType::Count)> rays{};
  uint64_t traceCycles = 0;  // time stamp counter cycles inside visibility queries
  uint64_t busyCycles = 0;   // cycles spent rendering tiles (trace + shade)
  uint64_t shadedHits = 0;

  void add(const ThreadCounters& o) {
    for (size_t i = 0; i < rays.size(); ++i) rays[i] += o.rays[i];
    traceCycles += o.traceCycles;
    busyCycles += o.busyCycles;
    shadedHits += o.shadedHits;
  }
  uint64_t totalRays() const {
    uint64_t n = 0;
    for (uint64_t r : rays) n += r;
    return n;
  }
};

// Wall-clock seconds since construction.
class Stopwatch {
 public:
  Stopwatch() : start_(std::chrono::steady_clock::now()) {}
  double seconds() const {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  }

 private:
  std::chrono::steady_clock::time_point start_;
};

// Converts time stamp counter cycles to seconds, calibrated against the steady clock over an
// interval the caller measured both ways.
inline uint64_t cycleCount() { return __rdtsc(); }

struct FrameStats {
  int frame = 0;
  double timeTotal = 0, timeBuild = 0, timeTrace = 0, timeShade = 0;
  double timeTessellate = 0, timeKdBuild = 0;  // the two parts of timeBuild
  ThreadCounters counters;
  uint64_t basePatches = 0, grids = 0, micropolygons = 0, gridVertices = 0;
  uint64_t patchesBuilt = 0;  // base patches that got any geometry (all of them, when eager)
  int uniformLevel = -1;      // the one level of a uniform-LOD frame; -1 when adaptive
  std::vector<uint64_t> latticesPerLevel;  // grids made per discrete level (multires engines)
  uint64_t kdNodes = 0, kdLeaves = 0, kdMaxDepth = 0;
  double kdSahCost = 0;
  uint64_t builtMemoryBytes = 0;  // grids + kD-tree made for this frame
  uint64_t peakMemoryBytes = 0;   // the process's peak resident set so far
  uint64_t nanPixels = 0;
  int threads = 1;
};

// The process's peak resident set size, in bytes (getrusage).
uint64_t peakResidentBytes();
// CPU model name and logical core count of this machine.
std::string cpuModelName();
int logicalCores();

}  // namespace razor
