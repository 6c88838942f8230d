// The compile-time switches of a variant (variants/*.cmake sets them; one binary per variant,
// so an ablation measures exactly one change). Each switch is read in few places, so the code
// path it removes is easy to see. Switches whose feature has not landed yet are 0 in every
// variant and say so in `razor --version`.
#pragma once

#ifndef RAZOR_VARIANT_NAME
#define RAZOR_VARIANT_NAME "full"
#endif
#ifndef RAZOR_VERSION
#define RAZOR_VERSION "0.0.0"
#endif

// Lazy kD-tree build from the scene graph (paper 4.2.2). Not implemented yet: eager build.
#ifndef RAZOR_LAZY_BUILD
#define RAZOR_LAZY_BUILD 0
#endif
// Scene-graph boxes as build proxies (paper 4.2.2). Not implemented yet.
#ifndef RAZOR_HIERARCHICAL_BUILD
#define RAZOR_HIERARCHICAL_BUILD 0
#endif
// Scan approximation of the SAH (Hunt et al. 2006). Not implemented yet: sorting SAH build.
#ifndef RAZOR_SCAN_BUILD
#define RAZOR_SCAN_BUILD 0
#endif
// Per-ray adaptive level of detail with geomorphs (paper 4.1). Off (variants/uniform_lod):
// every ray of a frame at the one level that tessellates the nearest visible geometry finely
// enough (the paper's Figure 9 comparison).
#ifndef RAZOR_ADAPTIVE_LOD
#define RAZOR_ADAPTIVE_LOD 1
#endif
// Split-phase shading at grid vertices (paper 4.3). Not implemented yet: hit-point shading.
#ifndef RAZOR_SPLIT_SHADING
#define RAZOR_SPLIT_SHADING 0
#endif

// The Embree visibility engine in place of Razor's (variants/embree*: the comparison tracer of
// issue 6; the same camera, sampling, lights, BRDFs and effect set, Embree for visibility).
#ifndef RAZOR_EMBREE_ENGINE
#define RAZOR_EMBREE_ENGINE 0
#endif

namespace razor::config {

inline constexpr const char* kVariant = RAZOR_VARIANT_NAME;
inline constexpr const char* kVersion = RAZOR_VERSION;
inline constexpr bool kLazyBuild = RAZOR_LAZY_BUILD;
inline constexpr bool kHierarchicalBuild = RAZOR_HIERARCHICAL_BUILD;
inline constexpr bool kScanBuild = RAZOR_SCAN_BUILD;
inline constexpr bool kAdaptiveLod = RAZOR_ADAPTIVE_LOD;
inline constexpr bool kSplitShading = RAZOR_SPLIT_SHADING;
inline constexpr bool kEmbreeEngine = RAZOR_EMBREE_ENGINE;

struct Switch {
  const char* name;
  bool value;
};
inline constexpr Switch kSwitches[] = {
    {"lazy_build", kLazyBuild},       {"hierarchical_build", kHierarchicalBuild},
    {"scan_build", kScanBuild},       {"adaptive_lod", kAdaptiveLod},
    {"split_shading", kSplitShading}, {"embree_engine", kEmbreeEngine},
};

// The instruction set this binary was compiled for.
constexpr const char* simdLevel() {
#if defined(__AVX512F__)
  return "avx512";
#elif defined(__AVX2__)
  return "avx2";
#elif defined(__SSE4_2__)
  return "sse4.2";
#else
  return "sse2";
#endif
}

}  // namespace razor::config
