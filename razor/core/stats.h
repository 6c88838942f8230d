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

// Where shading time goes, per effect (shade/integrator.cpp): cycles inside each effect's code,
// including the rays it traces. PhaseOne: filling the phase-one cache (split-phase shading);
// HitShader: the surface shader at hit points (hit-point shading); Reflection includes the
// shading of what the reflected rays see.
enum class EffectTimer : uint8_t { PhaseOne, HitShader, SoftShadows, HardShadows, AmbientOcclusion, Reflection, Count };
constexpr const char* effectTimerName(EffectTimer t) {
  constexpr const char* names[] = {"phase_one", "hit_shader", "soft_shadows", "hard_shadows", "ambient_occlusion",
                                   "reflection"};
  return names[static_cast<int>(t)];
}

struct ThreadCounters {
  std::array<uint64_t, size_t(RayType::Count)> rays{};
  uint64_t traceCycles = 0;  // time stamp counter cycles inside visibility queries
  uint64_t lazyBuildCycles = 0;  // of those, building lazily (LazyBuildClock)
  uint64_t busyCycles = 0;   // cycles spent rendering tiles (trace + shade)
  uint64_t shadedHits = 0;
  // Shading work (shade/phase_one.h): texture lookups; split-phase shading's phase one (grids
  // shaded, and vertices shaded in them: fine vertices plus, above level 0, their coarse
  // points); hit-point shading's shader evaluations (three per hit with a bump map).
  uint64_t textureLookups = 0;
  uint64_t phaseOneGrids = 0, phaseOneVertices = 0;
  uint64_t shaderEvaluations = 0;
  // Surface points shaded each way (shade/integrator.cpp): from the phase-one cache (split
  // shading where the engine names the grid it hit) or by the shader at the hit point. A split
  // variant shades at the hit where its engine has no grids (the Embree twin): these say what ran.
  uint64_t pointsShadedSplit = 0, pointsShadedAtHit = 0;
  std::array<uint64_t, size_t(EffectTimer::Count)> effectCycles{};

  void add(const ThreadCounters& o) {
    for (size_t i = 0; i < rays.size(); ++i) rays[i] += o.rays[i];
    traceCycles += o.traceCycles;
    lazyBuildCycles += o.lazyBuildCycles;
    busyCycles += o.busyCycles;
    shadedHits += o.shadedHits;
    textureLookups += o.textureLookups;
    phaseOneGrids += o.phaseOneGrids;
    phaseOneVertices += o.phaseOneVertices;
    shaderEvaluations += o.shaderEvaluations;
    pointsShadedSplit += o.pointsShadedSplit;
    pointsShadedAtHit += o.pointsShadedAtHit;
    for (size_t i = 0; i < effectCycles.size(); ++i) effectCycles[i] += o.effectCycles[i];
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

// A lazy engine builds inside its visibility queries (kD nodes expanded, lattices made, and the
// waits for another thread's): this thread's cycles spent so, which the integrator reads around
// each query to split trace time into traversal and lazy build. LazyBuildClock times a build;
// nested builds (a lattice made while a kD node expands) count once, in the outermost.
uint64_t& lazyBuildCycles();
class LazyBuildClock {
 public:
  LazyBuildClock() : outermost_(depth()++ == 0), start_(outermost_ ? cycleCount() : 0) {}
  ~LazyBuildClock() {
    --depth();
    if (outermost_) lazyBuildCycles() += cycleCount() - start_;
  }
  LazyBuildClock(const LazyBuildClock&) = delete;
  LazyBuildClock& operator=(const LazyBuildClock&) = delete;

 private:
  static int& depth();
  bool outermost_;
  uint64_t start_;
};


// The process's peak resident set size, in bytes (getrusage).
uint64_t peakResidentBytes();
// Memory the process can still allocate without swapping, in bytes (/proc/meminfo MemAvailable).
uint64_t availableMemoryBytes();
// CPU model name and logical core count of this machine.
std::string cpuModelName();
int logicalCores();

}  // namespace razor
