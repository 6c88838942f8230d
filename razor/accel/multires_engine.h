// Per-ray multiresolution intersection with geomorphing (paper 4.1): discrete levels made
// lazily, a continuous level along each ray, and the per-vertex blend of two adjacent levels.
//
// A ray's continuous level is lambda(t) = log2(E_0 / (m s(t))), clamped to [0, L - 1], with
// s(t) the isotropic world-space scale of its beam (BeamWidth, paper 4.1.1) and m the wanted
// micropolygon edge in units of that scale (pixels for camera rays). The ray's [tMin, tMax]
// is cut into segments where ceil(lambda) is constant; in the segment of fine level f every
// patch met is intersected with the SAME level pair (f - 1, f): each level-f triangle becomes a
// customised triangle whose vertices V move to P + w (V - P), P the corresponding point on
// level f - 1 and w = clamp(lambda(t_V) - (f - 1), 0, 1) taken at V's projection t_V onto the
// ray. The weights belong to vertices, not triangles, so the blend of two watertight levels is
// watertight, and the surface a ray sees changes continuously along it: no tunneling (Figure 2).
//
// Structure (paper 4.2, Figure 4): the frame's merged multi-scale kD-tree (lazy_kdtree.h: lazy,
// hierarchical over the scene graph and per-mesh patch clusters (lazy_scene_hierarchy.h), scan or
// sorting SAH, as MultiresSettings::build says). Its base tree's leaves hold patches, whose
// conservative bounds hold every level; such a leaf is the leaf for every level at which each
// of its patches is still one grid (at most MultiresSettings::gridCells cells), and for finer
// levels the root of a subtree over grids: the level's lattices cut into sub-patches of at most
// gridCells cells (subtrees of the lattice's BVH), and so on down, one subtree per level. Per
// patch and level a lattice with its BVH is made on first use by whichever thread needs it (a
// level whose rates equal the coarser level's shares that lattice). Tree, patch bounds and
// lattices are all discarded with the frame. A ray walks the tree once (expanding the lazy nodes
// it reaches), going into finer levels' subtrees where its segments ask for them; each patch
// (or grid) it meets is intersected in every segment of the leaf's levels whose window overlaps
// the patch's (grid's) box, with that segment's pair. Packets (multires_packet_query.h) do all of
// this for W rays at once, each lane computing the bits its ray would alone.
//
// What rays must carry: differentials for every ray (a ray without any has scale 0 and asks
// for the finest level everywhere), and, for rays leaving a surface, an origin offset relative
// to the scale (another ray sees another blend near the origin, so a fixed epsilon can
// self-intersect).
#pragma once

#include <array>
#include <atomic>
#include <functional>
#include <memory>
#include <vector>

#include <tbb/enumerable_thread_specific.h>

#include "razor/accel/accelerator.h"
#include "razor/accel/lazy_kdtree.h"
#include "razor/accel/lazy_scene_hierarchy.h"
#include "razor/core/traversal_counts.h"
#include "razor/geometry/levels.h"
#include "razor/geometry/lod.h"
#include "razor/geometry/scene_patches.h"
#include "razor/scene/scene.h"

namespace razor {

enum class LodMode {
  Geomorph,  // the paper's: blended level pairs per segment
  Naive,     // debug: each segment intersects its fine level alone, no blend, no overlap
             // (the discrete switching that tunnels, paper Figure 2)
};

struct MultiresSettings {
  int levels = kMaxLevels;         // 1..kMaxLevels
  float e0 = 0;                    // level 0's edge threshold; 0: the scene's diagonal
  float micropolygonPixels = 4;    // m: micropolygon edge in units of the ray's scale
  int fixedLevel = -1;             // >= 0: uniform LOD, every ray at this level, no blend
  bool displacement = true;        // apply material displacement
  int threads = 1;                 // for the per-frame build (the caller's task arena bounds it)
  // Each segment accepts hits within [t0 (1 - overlap), t1 (1 + overlap)]. At a segment
  // boundary the ray switches from one pair's surface at weight 0 (level f's lattice moved onto
  // its corresponding points on level c = f - 1) to the next pair's at weight 1 (level c's own
  // lattice). These are the same surface only where level f refines a level-c cell in both
  // directions and no boundary vertices snap; where it refines in one direction only (or
  // snapping differs) the coarse cell's fold lies across fine triangles, the two differ by up to
  // the cell's non-planarity, and a ray crossing the surface near the boundary can slip between
  // them. Hits from the overlap are hits of a valid blended surface, and the closest wins, so
  // the overlap costs only work. Measured (MultiresWatertight.SeamOverlapSweep, 400k rays from
  // inside each of two curved cages, scales spanning every level): overlap 0: 72 and 59 misses;
  // 1/256: 16, 9; 1/64: 5, 1; 1/32: 2, 1; 1/16, 1/8, 1/4: none (and none in 1M rays per shape
  // for 22 shapes at 1/16). On shadow_wall 1/16 makes 12% more micropolygons than 1/64.
  float segmentOverlap = 1.f / 16;
  LodMode mode = LodMode::Geomorph;
  // Rays per packet in occludedPacket and intersectPacket (4, 8 or 16: the kD walk fetches
  // each node once for all lanes, the patch tests run W lanes at a time); 1: every ray alone.
  int packetWidth = 8;
  // How the frame's kD-tree is built (lazy, hierarchical, scan; the variant's switches).
  KdBuildOptions build;
  // Lazy builds: every thread walks (and expands) a kD-tree of its own, as the paper's 2007
  // system did, instead of the one tree all threads share (lazy_kdtree.h says why shared is the
  // default). Lattices stay shared either way. Eager builds always share their one tree.
  bool perThreadTrees = false;
  // The multi-scale tree's grids: at most this many cells each (a patch with more at a level is
  // cut into several there). 0: no multi-scale tree, the base tree's patches serve every level
  // and each patch's whole lattice BVH lies below them (variants/patch_lattices).
  int gridCells = 64;
  // Count the traversal's work per ray type (core/traversal_counts.h; MultiresStats::traversal)
  // for single rays and packets: variants/counters. Off, the queries are the ones compiled
  // without counting; on, their counting twins run (the same hits).
  bool countTraversal = false;
};

struct MultiresStats {
  uint64_t basePatches = 0;
  double secondsBuild = 0;  // what build() did before the first ray (all of the tree, if eager)
  // The kD-tree and its hierarchy, so far (lazy: what rays reached):
  LazyKdStats tree;  // per-thread trees: summed over the threads' trees (maxDepth: the deepest)
  int trees = 1;     // kD-trees walked this frame (per-thread trees: one per thread that traced)
  PatchHierarchy::Stats hierarchy;
  // Made lazily during the frame, so far:
  uint64_t patchesTouched = 0;  // patches with any lattice
  uint64_t lattices = 0;        // lattices made (levels that share a coarser one excluded)
  uint64_t sharedLattices = 0;  // levels whose rates equal the coarser level's: shared
  std::array<uint64_t, kMaxLevels> latticesPerLevel{};
  uint64_t micropolygons = 0;  // cells of the lattices made
  uint64_t vertices = 0;
  uint64_t latticeBytes = 0;   // lattice arrays, BVHs and records
  // Packets (occludedPacket, intersectPacket): packets walked, kD nodes they visited, and active
  // lanes summed over those visits (occupancy = activeLanes / (packetNodes * packetWidth)).
  int packetWidth = 1;
  uint64_t packets = 0, packetNodes = 0, packetActiveLanes = 0;
  uint64_t packetSingleLaneNodes = 0;  // of packetNodes, those one lane walked alone
  // The multi-scale tree: grid records its finer levels' subtrees were built over (one per item
  // of tree.levelItems: a grid that enters the subtrees of two leaves counts twice).
  uint64_t levelGrids = 0;
  // MultiresSettings::countTraversal: the frame's traversal work so far, per ray type as the
  // calling threads labelled their queries (RayTypeLabel; the last entry: unlabelled queries).
  bool traversalCounted = false;
  TraversalCountsByRayType traversal{};
};

class MultiresEngine final : public Accelerator, private LevelRefiner {
 public:
  MultiresEngine();
  ~MultiresEngine() override;
  MultiresEngine(const MultiresEngine&) = delete;
  MultiresEngine& operator=(const MultiresEngine&) = delete;

  // Starts a frame: discards the last frame's lattices and builds the kD-tree over the scene's
  // base patches (Catmull-Clark meshes through their surfaces, kept across frames; the others
  // planar). The scene must not change until the next build.
  void build(const Scene& scene, const MultiresSettings& settings);
  // The same over any patch source (e.g. Catmull-Clark patches, or tests' own).
  void build(std::shared_ptr<const PatchSource> source, const MultiresSettings& settings,
             float sceneDiagonal);
  // Discards every lattice made this frame (build does it too).
  void endFrame();

  bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const override;
  bool occluded(const Ray& ray, const RayDifferential& diff) const override;
  // Packets of settings().packetWidth rays (multires_packet_query.h); width 1: ray by ray.
  void occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const override;
  void intersectPacket(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                       bool* found) const override;
  // Every triangle the closest-hit query weighs, per window (FrameEngine::crossings).
  void crossings(const Ray& ray, const RayDifferential& diff, std::vector<SurfaceCrossing>* out) const;
  // The closest hit with one level alone (no blend), whatever the mode. Like crossings(), never
  // counted (MultiresSettings::countTraversal counts the rendering queries above).
  bool intersectAtLevel(const Ray& ray, int level, SurfaceHit* hit) const;

  // Uniform LOD (issue 3 item 5, the paper's Figure 9): the one level at which to trace every
  // ray so that the nearest visible geometry is tessellated as finely as the adaptive mode
  // would: the finest level any probe asks for where it first meets the scene's cage (level 0).
  // Probes: a grid of the frame's camera rays, `generate(px, py, ray, diff)` making the ray
  // through film position (px, py). Then setFixedLevel(level) before tracing the frame.
  int uniformLevel(int width, int height,
                   const std::function<void(float, float, Ray*, RayDifferential*)>& generate,
                   int probesPerSide = 64) const;
  // Every ray at `level` (>= 0) without blending, or adaptive again (-1); between frames or
  // before the frame's rays (not while other threads trace).
  void setFixedLevel(int level);

  // The ray's continuous level at t, clamped to [0, L - 1] (NaN scale: the finest level).
  float lambda(const Ray& ray, const RayDifferential& diff, float t) const;
  // The finest level a world-space scale s asks for: ceil(log2(E_0 / (m s))), clamped.
  int levelForScale(float scale) const;
  // The ray's segments, front to back (before widening); returns their count.
  int segments(const Ray& ray, const RayDifferential& diff, LodSegment* out) const;

  const LevelSet& levels() const { return levels_; }
  const MultiresSettings& settings() const { return settings_; }
  // The shared tree (per-thread trees: the root the threads' trees start from, never walked).
  const LazyKdTree& tree() const { return tree_; }
  size_t patchCount() const { return patchCount_; }
  MultiresStats stats() const;
  // LazyKdTree::sahCost of the frame's tree (per-thread trees: their mean); a walk over every
  // node built, so apart from stats(), which memoryBytes() and tests call freely.
  double sahCost() const;
  // The patch kd-tree, bounds and slots plus every lattice made so far.
  size_t memoryBytes() const;
  // Whether patch `patch` has its lattice at `level` made (or shared) this frame.
  bool hasLattice(uint32_t patch, int level) const;
  // The lattice of `patch` at `level`, made now if needed (thread safe).
  const LevelLattice& lattice(uint32_t patch, int level) const;

 private:
  struct Slot;
  struct PatchSlots;
  // A grid of the multi-scale tree: the subtree at `node` of the BVH of patch's lattice at level.
  struct Grid {
    uint32_t patch = 0, node = 0;
    int level = 0;
  };
  struct ThreadData {
    LatticeArena arena;
    LazyKdTree::PacketCounters packets;
    TraversalCountsByRayType traversal{};  // MultiresSettings::countTraversal
    std::unique_ptr<LazyKdTree> tree;  // per-thread trees: this thread's, started by its first ray
  };
  struct Hit;
  struct RaySetup;
  template <bool kAnyHit, bool kAll = false, bool kCount = false>
  struct Query;
  template <int W, bool kAnyHit, bool kCount>
  struct PacketQuery;

  // LevelRefiner: the multi-scale tree's finer levels (the base tree's items are patches).
  int levelCount() const override { return levels_.count; }
  int baseLeafLevel(const uint32_t* patches, uint32_t count) const override;
  void refine(const uint32_t* patches, uint32_t count, int level, const Bounds3f& box,
              std::vector<BuildItem>* items, std::vector<uint32_t>* kept) const override;
  // The finest level at which the patch is one grid (-1: none), found once per frame.
  int finestWholeLevel(uint32_t patch) const;
  bool multiScale() const { return settings_.gridCells > 0 && levels_.count > 1; }
  const LevelRefiner* refiner() const { return multiScale() ? this : nullptr; }
  const Grid& grid(uint32_t id) const { return grids_[id]; }

  void start(std::shared_ptr<const PatchSource> source, const MultiresSettings& settings, float sceneDiagonal,
             const Scene* scene, const std::vector<const CatmullClarkMesh*>& surfaces);
  // The kD-tree the calling thread walks: the shared one, or (per-thread trees) its own.
  const LazyKdTree& treeForThisThread() const;
  bool perThreadTrees() const { return settings_.perThreadTrees && settings_.build.lazy; }
  // Patch `patch` at `level`, made on first use (inline in multires_query.h: the ready case is
  // two loads, the patch's words and the level's); readySlot: the same if it is made already, else a slot without a lattice (makes
  // nothing).
  Slot slot(uint32_t patch, int level) const;
  Slot readySlot(uint32_t patch, int level) const;
  Slot makeOrAwaitSlot(uint32_t patch, int level) const;
  Slot makeSlot(uint32_t patch, int level) const;
  static Slot slotOfWord(uintptr_t word);
  static uintptr_t wordOfSlot(Slot made);
  // The patch's slot words, made on first use (a patch no ray reaches costs its pointer alone).
  PatchSlots& slotsOf(uint32_t patch) const;
  // kCount: the counting twin (MultiresSettings::countTraversal).
  template <bool kAnyHit, bool kCount = false>
  bool trace(const Ray& ray, const RayDifferential& diff, int fixedLevel, Hit* hit) const;
  SurfaceHit surfaceHit(const Ray& ray, const Hit& h) const;
  // Any hit (result: blocked) or closest hit (result: found, and `hits`), W rays at a time.
  template <int W, bool kAnyHit, bool kCount>
  void tracePackets(const Ray* rays, const RayDifferential* diffs, int count, bool* result, SurfaceHit* hits) const;
  template <bool kAnyHit, bool kCount>
  void tracePacketsOfWidth(const Ray* rays, const RayDifferential* diffs, int count, bool* result,
                           SurfaceHit* hits) const;
  // The counting twins of intersect, occluded and the packet queries (multires_counting.cpp).
  bool intersectCounted(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const;
  bool occludedCounted(const Ray& ray, const RayDifferential& diff) const;
  void occludedPacketCounted(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const;
  void intersectPacketCounted(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                              bool* found) const;
  // Where the calling thread counts its query's work: its record of the labelled ray type.
  TraversalCounts& countsForThisThread() const;

  MultiresSettings settings_;
  LevelSet levels_;
  LevelScales scales_;
  std::shared_ptr<const PatchSource> source_;
  CatmullClarkCache catmullClark_;  // geometry/scene_patches.h: per mesh, across frames
  size_t patchCount_ = 0;
  std::unique_ptr<std::atomic<PatchSlots*>[]> slots_;
  std::unique_ptr<std::atomic<int8_t>[]> wholeLevel_;  // finestWholeLevel per patch; -2: not yet
  mutable ChunkedArray<Grid> grids_;
  MeshClusterCache clusters_;                // per mesh, across frames
  std::unique_ptr<PatchHierarchy> hierarchy_;  // the frame's
  LazyKdTree tree_;
  double secondsBuild_ = 0;
  mutable tbb::enumerable_thread_specific<ThreadData> threads_;
  struct Counters;
  std::unique_ptr<Counters> counters_;
};

}  // namespace razor
