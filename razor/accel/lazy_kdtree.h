// The per-frame kD-tree over the scene graph (paper 4.2.2): lazy, hierarchical, scan-built.
//
// LAZY. A frame starts from one root node holding the scene's box and one item, the scene
// graph's root (or every primitive, without hierarchy). A lazy node holds a list of
// unprocessed items (scene-graph proxies and base patches) and is expanded only when a ray's
// traversal reaches it: one split (two lazy children) or a leaf. Everything is discarded by
// clear() at the end of the frame. With `lazy` off the whole tree is expanded up front by the
// same code, so a lazy and an eager tree are the same tree (the same splits, the same leaves in
// the same order) and give bit-identical hits.
//
// Threads share ONE tree. A lazy node is expanded once, by the first thread that reaches it
// (a compare-and-swap on the node's state); threads that reach it meanwhile wait for it (an
// atomic wait), then descend into the children, which they may expand themselves. Why shared,
// not per-thread trees as the paper's 2007 system did: an expansion is one split over a short
// item list (hierarchy keeps every list short, the root's included), so waiting is brief and
// rare, while per-thread trees repeat every expansion on every thread (the paper reports its
// parallel speedup at fast quality suffering from exactly that) and multiply the memory.
// Nodes live in chunked arrays whose addresses never move, so readers never see a
// reallocation; a node's 8-byte word is published with a release store after its children.
//
// HIERARCHICAL. Items may be proxies: a scene-graph node or a cluster of a mesh's patches
// standing in, with its box and its primitive count, for everything below it. Before a split
// the builder opens proxies (largest first) until the node has enough candidates, opens
// proxies that the chosen plane cuts through and chooses again (a few rounds), and opens every
// proxy of a node that would become a leaf or reaches the depth limit: leaves hold primitives
// only. Opening keeps only the children that overlap the node's box. With `hierarchical` off
// the root holds every primitive (the build is "top-loaded", paper 4.2.4).
//
// MULTI-SCALE (paper 4.2.1, Figures 4 and 5; LevelRefiner below). With a refiner the tree is the
// merged tree of every level pair: a leaf is final for a range of levels (base leaves: every
// level at which each of their patches is still one small grid; a finer level's leaves: that
// level) and, for the next finer level, the root of a lazy subtree over that level's grids in
// its box, whose leaves root the next level's subtrees, and so on. A ray carries its level
// segments (LevelWindows): at a leaf final for levels [f, l] it visits the leaf if one of its
// segments of those levels overlaps it, then goes on into the finer subtree within the hull of
// its segments finer than l. The node word stays 8 bytes; a
// multi-scale leaf's word points to a small record (primitives, levels, finer root) as a plain
// leaf's points to its primitive list. An eager build expands the base tree only: finer levels
// are always lazy (which ones a frame needs, only its rays know).
//
// SPLITS. Surface area heuristic with items weighted by their primitive count.
//  * scan (Hunt, Mark and Stoll 2006): per axis a few uniform sample planes, counts below and
//    above by one binning pass over the items, a few more samples where the counts change
//    most, a second pass, and the cost minimised on the piecewise-quadratic model between
//    samples (counts interpolated linearly). Nodes with few items: the exact sweep.
//  * sort (Wald and Havran 2006): per axis the items' box events sorted once at the root and
//    kept sorted through every split by linear partitioning (opened proxies' events are sorted
//    and merged in), so a node costs a linear sweep: O(N log N) for the whole tree.
//
// LEAF BOXES. A leaf keeps its primitives' boxes clipped to it and quantized (leaf_boxes.h)
// where they filter well, and the walks hand a leaf's visitor only the primitives whose box in
// the leaf the ray meets: a thin branch's patch crosses many leaves, and the ray through one of
// them seldom meets the branch there; the filter reads one small block per leaf instead of each
// primitive's own box.
//
// WHERE. The class and its node format here; the split finders in kd_sah.h; lazy expansion and
// the builder (proxies opened, nodes decided and partitioned, multi-scale leaves) in
// lazy_kdtree.cpp; the walks (scalar, closest and any hit, packets) in lazy_kdtree_walk.h.
#pragma once

#include <algorithm>
#include <array>
#include <atomic>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <vector>

#include "razor/accel/leaf_boxes.h"
#include "razor/core/chunked_array.h"
#include "razor/core/lanes.h"
#include "razor/core/ray.h"
#include "razor/core/traversal_counts.h"
#include "razor/geometry/grid.h"

namespace razor {

// A candidate of the build: a primitive (here: a base patch) or a proxy for a part of the
// hierarchy.
struct BuildItem {
  Bounds3f box;
  uint32_t id = 0;          // a primitive's index; a proxy's key, the hierarchy's own
  uint32_t sub = 0;         // a proxy's second key
  uint32_t primitives = 1;  // primitives below it: its weight in the SAH
  bool proxy = false;
};

// What the builder asks of the scene: the root proxy and each proxy's children. open() is
// thread safe, returns the same list every time (made once) and keeps it until the frame ends.
// Every proxy's box holds its children's boxes.
class BuildHierarchy {
 public:
  virtual ~BuildHierarchy() = default;
  virtual BuildItem root() const = 0;
  virtual const std::vector<BuildItem>& open(const BuildItem& proxy) const = 0;
  virtual uint64_t primitiveCount() const = 0;
};

// Multi-scale trees (paper 4.2.1, Figures 4 and 5): with a refiner, every leaf is a leaf for a
// range of discrete levels and, for the finer levels, the root of a subtree built over those
// levels' geometry: "numerous separate kD-trees, each built for a different discrete scale pair,
// layered on top of each other". The base tree's leaves hold base primitives (patches) and are
// final for levels 0..baseLeafLevel(); below a leaf, the subtree for level l + 1 is built (lazily,
// like every node, but never by an eager build: which levels a frame needs, only its rays know)
// over refine()'s items: the level's geometry (grids) inside the leaf's box, from the base
// primitives whose bounds (every level's) overlap it. Its leaves are final for level l + 1 and
// root the subtree for l + 2, and so on. A ray segment of fine level f descends until an empty
// leaf or a leaf final for f (walk's LevelWindows).
class LevelRefiner {
 public:
  virtual ~LevelRefiner() = default;
  virtual int levelCount() const = 0;
  // The finest level for which the base primitives `prims` are final leaf geometry, every level
  // from 0 up to it (-1: none).
  virtual int baseLeafLevel(const uint32_t* prims, uint32_t count) const = 0;
  // Level `level`'s items inside `box` (non-proxy BuildItems; their ids are the refiner's), from
  // `candidates`, base primitives; `kept` gets the candidates whose every-level bounds overlap
  // `box` (those that can have geometry there at any level). Thread safe.
  virtual void refine(const uint32_t* candidates, uint32_t count, int level, const Bounds3f& box,
                      std::vector<BuildItem>* items, std::vector<uint32_t>* kept) const = 0;
};

// Which levels a leaf's primitives serve: [first, last]; `grids`: the primitives are refined
// items (refine()'s ids), else base primitives. Trees without a refiner: base, every level.
struct LeafLevels {
  int first = 0, last = 1 << 20;
  bool grids = false;
};

constexpr int kMaxTreeLevels = 16;

// Where along a ray each level is asked for: the ray's segments (their levels and widened
// windows, in any order), read where the walk meets a multi-scale leaf. At a leaf final for
// levels [first, last] the ray visits the leaf if a segment of one of those levels overlaps its
// part in the leaf, and goes on into the finer subtree within the hull of its segments finer
// than `last`. A view: the arrays belong to the caller.
struct LevelWindows {
  int count = 0;
  const int* level = nullptr;
  const float* lo = nullptr;
  const float* hi = nullptr;

  bool asks(int first, int last, float t0, float t1) const {
    for (int k = 0; k < count; ++k)
      if (level[k] >= first && level[k] <= last && lo[k] <= t1 && hi[k] >= t0) return true;
    return false;
  }
  // [t0, t1] narrowed to the hull of the segments finer than `last`; false when that is empty.
  bool finer(int last, float* t0, float* t1) const {
    float a = kInfinity, b = -kInfinity;
    for (int k = 0; k < count; ++k)
      if (level[k] > last) a = std::min(a, lo[k]), b = std::max(b, hi[k]);
    *t0 = std::max(*t0, a);
    *t1 = std::min(*t1, b);
    return *t0 <= *t1;
  }
};

struct KdBuildOptions {
  bool lazy = true;
  bool hierarchical = true;
  bool scan = true;
  float traversalCost = 1;
  float intersectionCost = 4;  // a patch costs a few box tests and triangles
  float emptyBonus = 0.5f;
  int minCandidates = 32;  // hierarchical: proxies opened until a node has this many items
  float proxyShare = 1.f / 16;  // hierarchical: proxies holding more of the node's primitives open
  int refineRounds = 3;    // hierarchical: rounds of "open the proxies the plane cuts, choose again"
  int scanSamples = 8;     // scan: uniform samples per axis, and as many adaptive ones
  int scanExactBelow = 32; // scan: nodes with fewer items use the exact sweep
  bool singleLeaf = false; // tests: one leaf holding every primitive, each visited (brute force: no LeafBoxes)
  // "lazy+hier+scan", "eager+flat+sort", ...
  std::string name() const;
};

struct LazyKdStats {
  uint64_t nodes = 0;          // kD nodes made (interior, leaves and pending lazy nodes)
  uint64_t leaves = 0, emptyLeaves = 0;
  uint64_t expanded = 0;       // lazy nodes expanded (every node, when eager)
  uint64_t pending = 0;        // lazy nodes never reached
  uint64_t proxiesOpened = 0;  // proxy openings by the builder (a proxy may open in two nodes)
  uint64_t candidates = 0;     // items the split searches looked at
  uint64_t primitiveReferences = 0;
  uint32_t maxDepth = 0;
  // Multi-scale trees (a refiner): leaves that root a finer level's subtree, those subtrees
  // started by rays (their roots expanded; a root never reached is not pending: no ray asked
  // for the level there) and the items refine() gave them.
  uint64_t multiScaleLeaves = 0, levelSubtrees = 0, levelItems = 0;
};

class LazyKdTree {
 public:
  LazyKdTree();
  ~LazyKdTree();
  LazyKdTree(const LazyKdTree&) = delete;
  LazyKdTree& operator=(const LazyKdTree&) = delete;

  // Starts the frame's tree over `hierarchy` (kept by reference until clear()); eager options
  // build all of it now (in parallel inside the caller's task arena). With `refiner` (kept by
  // reference too) the tree is multi-scale (LevelRefiner above).
  void build(const BuildHierarchy& hierarchy, const KdBuildOptions& options,
             const LevelRefiner* refiner = nullptr);
  // Expands every lazy node now (what an eager build does) but the finer levels' subtrees; not
  // while rays traverse the tree.
  void expandAll();
  // Discards the tree (every node, lazy or built).
  void clear();
  bool empty() const { return root_ == kNone; }
  const Bounds3f& bounds() const { return bounds_; }
  const KdBuildOptions& options() const { return options_; }
  LazyKdStats stats() const;
  // Expected cost of a random ray through the root box over the nodes built so far (a pending
  // lazy node counts as a leaf of its items); the quality measure of Figure 8's comparison.
  double sahCost() const;
  size_t memoryBytes() const;

  // The walk of one ray: `visitLeaf(primitives, count, limit, levels)` for every non-empty leaf
  // it reaches with the leaf's primitives whose boxes in it the ray meets (LeafBoxes: the
  // others cannot be hit in this leaf), front to back, while *limit >= the leaf's entry (the visitor lowers *limit;
  // -inf ends the walk). Multi-scale trees: `windows` says where the ray needs which levels
  // (null: every leaf is visited, no finer level's subtree).
  // Expands the lazy nodes it reaches (thread safe). `counts`: none (the walk counts nothing), or
  // the record it adds its interior and leaf node visits to (the engine's traversal counters).
  // A pack, so that a walk without counting is the call it was before counting existed (with an
  // unused argument, even an empty one, GCC 12 cloned the packet walk and inlined it into its
  // callers: another default build).
  template <typename LeafVisitor, typename... Counts>
  void walk(const Ray& ray, const Vec3f& invDir, float* limit, const LevelWindows* windows,
            LeafVisitor&& visitLeaf, Counts*... counts) const;
  // Closest hit (trees without a refiner): `test(primitive, tMax)` returns the distance of a
  // hit closer than tMax, or +inf.
  template <typename PrimitiveTest>
  float intersect(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const;
  // Any hit: `test(primitive)` returns true when the primitive blocks the ray.
  template <typename PrimitiveTest>
  bool occluded(const Ray& ray, const Vec3f& invDir, PrimitiveTest&& test) const;

  // A packet of up to W rays walked together (SIMD width W: 4, 8 or 16, a template parameter
  // as in Embree): each node word is fetched once for all lanes, where a scalar walk is bound
  // by one dependent node load per ray and node. Every lane keeps its own interval and visits
  // exactly the leaves its scalar walk would visit (in the packet's order, which follows the
  // first active lane), so any-hit results equal the scalar ones, and closest-hit lanes, which
  // keep their own limit, too. `visitLeaf(primitives, count, laneMasks)` tests the leaf's
  // primitives, each for the lanes in its mask (the lanes that meet its box in the leaf,
  // LeafBoxes), and lowers their `limit` (-inf ends a lane); multi-scale trees also pass
  // the leaf's LeafLevels and send each lane on into finer levels within its Packet::finer
  // windows. Where a packet thins out to one lane, that lane walks the rest of the subtree as a
  // single ray. `counts`, as walk's: none, or the record of its node visits, each with the lanes
  // active there.
  template <int W>
  struct Packet {
    static_assert(W >= 1 && W <= 32);
    // The lanes [0, count) are set by the caller, the others by clearUnusedLanes (the walk's
    // vector steps read all W lanes). Not zero-initialised as a whole: a packet is made per W
    // rays, and clearing it all (memset) cost a tenth of a shadow packet's setup.
    int count = 0;
    float origin[3][W], inverse[3][W], direction[3][W];
    float tMin[W], tMax[W];
    float limit[W];  // per lane: tMax, then the closest hit so far
    // Multi-scale trees: each lane's LevelWindows (read at multi-scale leaves only).
    const LevelWindows* windows[W];

    void clearUnusedLanes() {
      for (int i = count; i < W; ++i) {
        for (int a = 0; a < 3; ++a) origin[a][i] = inverse[a][i] = direction[a][i] = 0;
        tMin[i] = tMax[i] = limit[i] = 0;
        windows[i] = nullptr;
      }
    }
  };
  struct PacketCounters {
    uint64_t packets = 0, nodes = 0, activeLanes = 0;  // active lanes summed over visited nodes
    uint64_t singleLaneNodes = 0;  // of those nodes, the ones a lane left alone walked as a single ray
  };
  template <int W, typename LeafVisitor, typename... Counts>
  void walkPacket(Packet<W>& packet, LeafVisitor&& visitLeaf, PacketCounters* counters, Counts*... counts) const;

 private:
  // The deepest path: the base tree's depth limit plus every level's subtree (each capped so
  // that a path stays below this).
  static constexpr int kMaxTraversalDepth = 384;
  static constexpr uint32_t kNone = ~0u;
  // Node word: low 32 bits `bits`, high 32 bits the payload (split plane or record index).
  // bits 0-1: split axis 0..2, or 3: leaf or lazy. Interior: bits 2-31 the index of the
  // children pair (below, above). Kind 3: bit 2 set for lazy (payload: its record); else a
  // leaf, bits 4-31 its primitive count, bit 3 set for a multi-scale leaf (payload: its
  // MultiScaleLeaf record), else payload: its primitive list's record.
  static bool isLazy(uint64_t w) { return (w & 7) == 7; }
  static bool isLeaf(uint64_t w) { return (w & 7) == 3; }
  static bool isMultiScale(uint64_t w) { return (w & 15) == 11; }
  static int axisOf(uint64_t w) { return int(w & 3); }
  static uint32_t childrenOf(uint64_t w) { return uint32_t(w) >> 2; }
  static uint32_t countOf(uint64_t w) { return uint32_t(w) >> 4; }
  static uint32_t payloadOf(uint64_t w) { return uint32_t(w >> 32); }
  static float splitOf(uint64_t w) { return std::bit_cast<float>(payloadOf(w)); }

  template <typename T>
  using Chunked = ChunkedArray<T>;
  struct Items;
  struct LazyNode;
  // A lazy node's persistent part, one word: the address of its build record with the claim
  // state in the low bits (0: lazy, 1: being expanded, 2: expanded, the record freed). Waiting
  // threads watch the word; only the claiming thread reads the record, and it frees it once the
  // node is published (a frame's expanded nodes keep 8 bytes each, not their records).
  struct LazyRecord {
    static constexpr uintptr_t kClaimed = 1, kExpanded = 2, kStateBits = 3;
    std::atomic<uintptr_t> word{0};

    static bool pending(uintptr_t w) { return (w & kStateBits) == 0; }
    static LazyNode* nodeOf(uintptr_t w) { return reinterpret_cast<LazyNode*>(w & ~kStateBits); }
    // Lazy -> being expanded: the record, or null when another thread claimed it first.
    LazyNode* claim() {
      uintptr_t w = word.load(std::memory_order_acquire);
      if (!pending(w) || !word.compare_exchange_strong(w, w | kClaimed, std::memory_order_acq_rel)) return nullptr;
      return nodeOf(w);
    }
    void waitExpanded() const {
      for (uintptr_t w; ((w = word.load(std::memory_order_acquire)) & kStateBits) != kExpanded;)
        word.wait(w, std::memory_order_acquire);
    }
  };
  // A multi-scale leaf: its primitives, final for levels [first, last], and the root of the
  // subtree for level last + 1 (kNone: the finest level, or nothing there at any level).
  struct MultiScaleLeaf {
    const uint32_t* primitives = nullptr;
    const LeafBoxes* boxes = nullptr;  // the primitives' boxes in the leaf (null: none kept)
    uint32_t count = 0;
    uint32_t finer = ~0u;
    int16_t first = 0, last = 0;
    bool grids = false;
  };
  // A plain leaf: its primitives and their boxes in it (null: none kept).
  struct PlainLeaf {
    const uint32_t* primitives = nullptr;
    const LeafBoxes* boxes = nullptr;
  };
  struct Counters;
  struct Builder;

  uint64_t word(uint32_t index) const { return (*nodes_)[index].load(std::memory_order_acquire); }
  uint64_t expand(uint32_t index) const;  // returns the node's new word
  // A lazy record for `node` (owned by the tree from now on), and its end: the record freed,
  // the node marked expanded and its waiters woken (its word already published).
  uint32_t newRecord(LazyNode* node) const;
  void finishRecord(LazyRecord* record, LazyNode* node) const;
  // The scalar walk of the subtree at `index` over [tMin, tMax], the ray's part inside it (the
  // ray as components, `rayTMin` its own start, against which leaf boxes are tested); returns
  // the nodes it visited (and adds them to `counts`, if given).
  // Leaves hand their primitives to visitors at most this many at a time.
  static constexpr uint32_t kLeafChunk = 64;
  // Packets with more lanes than this at a leaf test its boxes one at a time for all lanes;
  // fewer lanes test 8 boxes at a time each (LeafBoxes::hits and lanesHit agree bit for bit).
  static constexpr int kLanesPerBox = 2;
  // `visit(primitives, count)` with the primitives of a leaf whose boxes in it (LeafBoxes) the
  // ray meets within [tMin, *limit] (every primitive where the leaf keeps no boxes), a chunk at
  // a time while *limit >= tMin.
  template <typename Visit>
  static void visitPassing(const uint32_t* prims, const LeafBoxes* boxes, uint32_t count, const float origin[3],
                           const float inverse[3], float tMin, const float* limit, Visit&& visit);
  // The same for the packet's lanes in `lanes`: `visit(primitives, count, masks)`, masks[k] the
  // lanes that meet primitive k's box (each lane within [tMin, limit]).
  template <int W, typename Visit>
  static void visitPassingLanes(const uint32_t* prims, const LeafBoxes* boxes, uint32_t count, uint32_t lanes,
                                const Packet<W>& p, Visit&& visit);
  template <typename LeafVisitor, typename... Counts>
  uint64_t walkFrom(uint32_t index, float tMin, float tMax, float rayTMin, const float origin[3], const float inverse[3],
                    const float direction[3], float* limit, const LevelWindows* windows,
                    LeafVisitor&& visitLeaf, Counts*... counts) const;

  const BuildHierarchy* hierarchy_ = nullptr;
  const LevelRefiner* refiner_ = nullptr;
  KdBuildOptions options_;
  Bounds3f bounds_;
  uint32_t root_ = kNone;
  int maxDepth_ = 0;
  std::unique_ptr<Chunked<std::atomic<uint64_t>>> nodes_;
  std::unique_ptr<Chunked<LazyRecord>> lazy_;
  std::unique_ptr<Chunked<PlainLeaf>> leaves_;
  std::unique_ptr<Chunked<MultiScaleLeaf>> multiScale_;
  std::unique_ptr<Builder> builder_;
  std::unique_ptr<Counters> counters_;
};

}  // namespace razor

// The walks (scalar and packets), templates over the caller's leaf visitor.
#include "razor/accel/lazy_kdtree_walk.h"
