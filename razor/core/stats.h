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
  int kdTrees = 1;       // kD-trees walked (per_thread_trees: one per thread that traced)
  double kdSahCost = 0;  // over the nodes built (a lazy node never reached counts as a leaf)
  // Laziness of the frame's kD-tree build (paper 4.2.2): lazy nodes expanded and never reached,
  // proxy openings and the items split searches looked at; scene-graph nodes and per-mesh patch
  // clusters opened (of how many), base patches whose bounds the build computed (of basePatches).
  uint64_t kdExpanded = 0, kdPending = 0, kdProxiesOpened = 0, kdCandidates = 0, kdPrimitiveReferences = 0;
  // The merged multi-scale tree (paper 4.2.1): leaves that serve a range of levels and root the
  // next finer level's subtree, the finer levels' subtrees rays started, and the grids
  // (sub-patches) those subtrees were built over.
  uint64_t kdMultiScaleLeaves = 0, kdLevelSubtrees = 0, kdLevelItems = 0;
  // Ray packets (camera rays of a pixel block, shadow and AO rays of one point): lanes per
  // packet, packets walked, and the mean share of a packet's lanes still active at the kD nodes
  // it visited (0 without packets).
  int packetWidth = 1;
  uint64_t packets = 0;
  double packetOccupancy = 0;
  uint64_t sceneNodes = 0, sceneNodesOpened = 0, patchClusters = 0, patchClustersOpened = 0;
  uint64_t patchesBounded = 0;
  // --repeat-trace: the frame rendered a second time over what the first pass built (trace and
  // shade; build time = timeBuild + timeTrace + timeShade - timeRetrace, paper 5.3).
  double timeRetrace = -1;
  uint64_t builtMemoryBytes = 0;  // grids + kD-tree made for this frame
  uint64_t peakMemoryBytes = 0;   // the process's peak resident set so far
  uint64_t nanPixels = 0;
  // Geometric error against a finer reference (render --geometric-error-probes; 0 probes: off).
  uint64_t geometricErrorProbes = 0, geometricErrorSilhouettes = 0;
  double geometricErrorMeanPixels = 0, geometricErrorP99Pixels = 0, geometricErrorMaxPixels = 0;
  int geometricErrorReferenceLevel = -1;
  int threads = 1;
};

// The process's peak resident set size, in bytes (getrusage).
uint64_t peakResidentBytes();
// Memory the process can still allocate without swapping, in bytes (/proc/meminfo MemAvailable).
uint64_t availableMemoryBytes();
// CPU model name and logical core count of this machine.
std::string cpuModelName();
int logicalCores();

}  // namespace razor
