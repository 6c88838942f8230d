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

// Lazy kD-tree build from the scene graph (paper 4.2.2): each frame starts from one root node
// and rays expand the nodes they reach. Off (variants/no_lazy*): the whole tree is built before
// the first ray, by the same code.
#ifndef RAZOR_LAZY_BUILD
#define RAZOR_LAZY_BUILD 1
#endif
// Scene-graph nodes and per-mesh patch clusters as build proxies (paper 4.2.2). Off
// (variants/no_hier*): the root holds every base patch.
#ifndef RAZOR_HIERARCHICAL_BUILD
#define RAZOR_HIERARCHICAL_BUILD 1
#endif
// Scan approximation of the SAH (Hunt, Mark and Stoll 2006). Off (variants/sort_build*): the
// exact sorting SAH build in O(N log N) (Wald and Havran 2006).
#ifndef RAZOR_SCAN_BUILD
#define RAZOR_SCAN_BUILD 1
#endif
// Per-ray adaptive level of detail with geomorphs (paper 4.1). Off (variants/uniform_lod):
// every ray of a frame at the one level that tessellates the nearest visible geometry finely
// enough (the paper's Figure 9 comparison).
#ifndef RAZOR_ADAPTIVE_LOD
#define RAZOR_ADAPTIVE_LOD 1
#endif
// Split-phase shading (paper 4.3): the view-independent shader (texture, bump) runs once per
// grid vertex, cached for the frame, and hits interpolate it. Off (variants/hit_shading): the
// shader runs at every hit as in a conventional ray tracer, with its derivatives from three
// evaluations per hit. Chosen in shade/shading_mode.cpp; both paths are common code.
#ifndef RAZOR_SPLIT_SHADING
#define RAZOR_SPLIT_SHADING 1
#endif
// SIMD ray packets (issue 4 item 5): a 4x4 pixel block's camera rays, and its hits' shadow and
// AO rays two neighbouring points at a time (Integrator::shade), are traced together, as many lanes as the instruction set has (16 with AVX-512, 8 with
// AVX2, else 4): the kD walk fetches each node once for all lanes and the patch, lattice and
// triangle tests run on all lanes at once (accel/multires_packet_query.h). Off (variants/
// single_ray): every ray alone. The images are the same either way (tested).
#ifndef RAZOR_RAY_PACKETS
#define RAZOR_RAY_PACKETS 1
#endif

// Per-thread kD-trees (issue 4 item 2, variants/per_thread_trees): each thread walks and expands a
// lazy tree of its own, as the paper's 2007 system did, instead of the one tree all threads
// share (lazy_kdtree.h says why shared is the default); lattices stay shared.
#ifndef RAZOR_PER_THREAD_TREES
#define RAZOR_PER_THREAD_TREES 0
#endif

// The merged multi-scale kD-tree (paper 4.2.1, Figure 4): leaves serve a range of levels and, for
// finer ones, root subtrees built over the finer levels' grids (sub-patches of at most
// MultiresSettings::gridCells cells). Off (variants/patch_lattices): the base tree's leaves serve
// every level and each patch's whole lattice BVH lies below them.
#ifndef RAZOR_MULTISCALE_TREE
#define RAZOR_MULTISCALE_TREE 1
#endif

// Traversal counters (variants/counters): the multiresolution engine counts its traversal work
// per ray type (kD nodes, patch and grid boxes, windows, lattice BVH nodes, triangles, vertex
// blends, packet lanes; core/traversal_counts.h) into the stats JSON's `traversal` object. Off:
// the engine runs its queries compiled without counting, and the JSON has no such object.
#ifndef RAZOR_TRAVERSAL_COUNTERS
#define RAZOR_TRAVERSAL_COUNTERS 0
#endif

// The Embree visibility engine in place of Razor's (variants/embree*: the comparison tracer of
// issue 6; the same camera, sampling, lights, BRDFs and effect set, Embree for visibility).
#ifndef RAZOR_EMBREE_ENGINE
#define RAZOR_EMBREE_ENGINE 0
#endif
// With the Embree engine: Catmull-Clark meshes as Embree's own subdivision surfaces (edge levels
// from camera distance) instead of Razor's uniform pre-tessellation (variants/embree_subdiv).
#ifndef RAZOR_EMBREE_SUBDIVISION
#define RAZOR_EMBREE_SUBDIVISION 0
#endif
// With the Embree engine: refit the first frame's BVH instead of rebuilding it every frame.
#ifndef RAZOR_EMBREE_REFIT
#define RAZOR_EMBREE_REFIT 0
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
inline constexpr bool kEmbreeSubdivision = RAZOR_EMBREE_SUBDIVISION;
inline constexpr bool kEmbreeRefit = RAZOR_EMBREE_REFIT;
inline constexpr bool kRayPackets = RAZOR_RAY_PACKETS;
inline constexpr bool kPerThreadTrees = RAZOR_PER_THREAD_TREES;
inline constexpr bool kMultiScaleTree = RAZOR_MULTISCALE_TREE;
inline constexpr bool kTraversalCounters = RAZOR_TRAVERSAL_COUNTERS;
// Packet lanes: the instruction set's register width in floats. A wider packet is slower, not
// faster: GCC lowers vector operations wider than the registers piecewise through memory
// (measured on AVX2: 16 lanes 0.4M camera rays/s against 8 lanes' 2.2M, bench/embree_bench.cpp).
#if defined(__AVX512F__)
inline constexpr int kPacketWidth = 16;
#elif defined(__AVX2__)
inline constexpr int kPacketWidth = 8;
#else
inline constexpr int kPacketWidth = 4;
#endif

struct Switch {
  const char* name;
  bool value;
};
inline constexpr Switch kSwitches[] = {
    {"lazy_build", kLazyBuild},       {"hierarchical_build", kHierarchicalBuild},
    {"scan_build", kScanBuild},       {"adaptive_lod", kAdaptiveLod},
    {"split_shading", kSplitShading}, {"embree_engine", kEmbreeEngine},
    {"embree_subdivision", kEmbreeSubdivision}, {"embree_refit", kEmbreeRefit},
    {"ray_packets", kRayPackets}, {"per_thread_trees", kPerThreadTrees},
    {"multiscale_tree", kMultiScaleTree}, {"traversal_counters", kTraversalCounters},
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
