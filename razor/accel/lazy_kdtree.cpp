#include "razor/accel/lazy_kdtree.h"

#include "razor/accel/kd_sah.h"
#include "razor/core/stats.h"

#include <tbb/enumerable_thread_specific.h>
#include <tbb/parallel_for.h>
#include <tbb/parallel_sort.h>
#include <tbb/task_group.h>

#include <algorithm>
#include <new>
#include <numeric>


namespace razor {

std::string KdBuildOptions::name() const {
  std::string s = lazy ? "lazy" : "eager";
  s += hierarchical ? "+hier" : "+flat";
  s += scan ? "+scan" : "+sort";
  return s;
}

namespace {

using kd::Event;
using kd::Split;
using kd::makeEvents;

bool overlaps(const Bounds3f& a, const Bounds3f& b) {
  for (int k = 0; k < 3; ++k)
    if (!(a.lower[k] <= b.upper[k] && a.upper[k] >= b.lower[k])) return false;
  return true;
}

bool usable(const Bounds3f& b) { return !b.empty() && isFinite(b.lower) && isFinite(b.upper); }

float clippedArea(const Bounds3f& item, const Bounds3f& box) { return intersectBounds(item, box).surfaceArea(); }

// Whether a leaf keeps its items' boxes (LeafBoxes): where they can filter, a finite box whose
// extents are too (to quantize against), and where they will: a ray through the leaf meets an
// item's part in it with probability area(part) / area(leaf) (the SAH's argument), and the
// filter pays (its test costs about what the primitive's own box test does, which it repeats
// for the rays that pass) only where the mean of those is below kKeepBoxesBelow. Measured
// (256x256, balanced, frames 0-1, 1 thread, trace time, medians of 3 alternating runs against
// the walk without boxes): Forest --size 4, whose thin branches cross many leaves, 0.91x (its
// shadow rays' patch box tests 46.8M -> 6.8M); Courtyard --size 8, whose grids fill their
// leaves, 1.005x. Boxes in every leaf: Forest 0.94x, Courtyard 1.03x (the filter culled 10%
// of its box tests and cost more than they did). Forest, 5 alternating runs against 0.5: 0.3
// 1.04x (median; min 1.01x), 0.7 1.01x (min 1.02x).
constexpr float kKeepBoxesBelow = 0.5f;
bool keepsBoxes(const Bounds3f& leaf, const std::vector<BuildItem>& items) {
  if (!(isFinite(leaf.lower) && isFinite(leaf.upper) && isFinite(leaf.upper - leaf.lower) && !leaf.empty())) return false;
  const float area = leaf.surfaceArea();
  if (!(area > 0)) return false;
  float pass = 0;
  for (const BuildItem& item : items) pass += clippedArea(item.box, leaf) / area;
  return pass < kKeepBoxesBelow * float(items.size());
}

// Subtrees with more items than this expand their two children in parallel (eager builds).
constexpr size_t kParallelExpandThreshold = 4096;
// Hierarchical: a proxy whose box (clipped to the node) has this share of the node's surface
// area or more is opened before any split is chosen.
constexpr float kBigProxy = 0.5f;

}  // namespace

// Leaves' primitive lists: a per-thread bump allocator of 64 KB blocks, freed with the frame.
struct PrimitiveArena {
  static constexpr size_t kBlock = 16384;  // uint32s
  std::vector<std::unique_ptr<uint32_t[]>> blocks;
  uint32_t* next = nullptr;
  size_t left = 0, used = 0;
  uint32_t* allocate(size_t n) {
    if (n > left) {
      const size_t size = std::max(kBlock, n);
      blocks.push_back(std::make_unique<uint32_t[]>(size));
      next = blocks.back().get();
      left = size;
    }
    uint32_t* p = next;
    next += n;
    left -= n;
    used += n * sizeof(uint32_t);
    return p;
  }
  void clear() {
    blocks.clear();
    next = nullptr;
    left = used = 0;
  }
};

struct LazyKdTree::Items {
  std::vector<BuildItem> items;
  kd::Events events;  // sort builds: per axis, sorted
};

// A pending node's build record: what its expansion needs, kept compact (a frame's pending
// nodes are a large share of its memory, a third of Courtyard's: 45K of them, most with 0-4
// items and a third of them finer levels' subtree roots with none). The builder works on an
// Items taken from it.
struct LazyKdTree::LazyNode {
  Bounds3f box;
  std::vector<BuildItem> items;
  std::unique_ptr<kd::Events> events;  // sort builds: the items' events (scan builds: none)
  // Multi-scale trees: the base primitives that may have geometry in its box at some level.
  const uint32_t* candidates = nullptr;
  size_t countedBytes = 0;  // what newRecord added to Counters::recordBytes for this record
  uint32_t candidateCount = 0;
  int16_t depth = 0;
  int16_t depthLimit = 0;  // leaves from this depth on (below kMaxTraversalDepth)
  // Multi-scale trees: the level this node's subtree is built for (-1: the base tree), and
  // whether its items are still to be made by the refiner (a finer level's subtree root).
  int16_t level = -1;
  uint8_t badRefines = 0;
  bool levelRoot = false;

  Items takeItems() {
    Items I;
    I.items = std::move(items);
    if (events) I.events = std::move(*events);
    events.reset();
    return I;
  }
  void keep(Items&& I) {
    items = std::move(I.items);
    if (!I.events[0].empty() || !I.events[1].empty() || !I.events[2].empty())
      events = std::make_unique<kd::Events>(std::move(I.events));
  }
  // The record with its item list and events (the memory a pending node holds).
  size_t bytes() const {
    size_t b = sizeof(LazyNode) + items.capacity() * sizeof(BuildItem);
    if (events) {
      b += sizeof(kd::Events);
      for (const std::vector<kd::Event>& axis : *events) b += axis.capacity() * sizeof(kd::Event);
    }
    return b;
  }
};

struct LazyKdTree::Counters {
  std::atomic<uint64_t> leaves{0}, emptyLeaves{0}, expanded{0}, proxiesOpened{0}, candidates{0}, references{0};
  std::atomic<uint64_t> multiScaleLeaves{0}, levelRoots{0}, levelRootsExpanded{0}, levelItems{0};
  std::atomic<uint32_t> maxDepth{0};
  std::atomic<uint64_t> records{0};      // lazy node records alive
  std::atomic<uint64_t> recordBytes{0};  // and their bytes, item lists and events included
  void reset() {
    records.store(0);
    recordBytes.store(0);
    for (auto* a : {&leaves, &emptyLeaves, &expanded, &proxiesOpened, &candidates, &references, &multiScaleLeaves,
                    &levelRoots, &levelRootsExpanded, &levelItems})
      a->store(0);
    maxDepth.store(0);
  }
};

// ---------------------------------------------------------------------------------------------
// The builder: one node's expansion

struct LazyKdTree::Builder {
  LazyKdTree& tree;
  tbb::enumerable_thread_specific<PrimitiveArena> arenas;  // leaves' primitive lists

  explicit Builder(LazyKdTree& t) : tree(t) {}
  const KdBuildOptions& opt() const { return tree.options_; }

  // Replaces the proxies marked in `open` by their children that overlap `box`.
  void openProxies(Items* I, const Bounds3f& box, const std::vector<char>& open) const {
    const bool sort = !opt().scan;
    std::vector<BuildItem> next;
    next.reserve(I->items.size());
    std::vector<uint32_t> remap(I->items.size(), ~0u);
    for (size_t i = 0; i < I->items.size(); ++i)
      if (!open[i]) {
        remap[i] = uint32_t(next.size());
        next.push_back(I->items[i]);
      }
    const size_t kept = next.size();
    uint64_t opened = 0;
    for (size_t i = 0; i < I->items.size(); ++i) {
      if (!open[i]) continue;
      ++opened;
      for (const BuildItem& c : tree.hierarchy_->open(I->items[i]))
        if (usable(c.box) && overlaps(c.box, box)) next.push_back(c);
    }
    tree.counters_->proxiesOpened.fetch_add(opened, std::memory_order_relaxed);
    if (sort) {
      kd::Events fresh;
      makeEvents(next, kept, &fresh, false);
      for (int a = 0; a < 3; ++a) {
        std::vector<Event> old;
        old.reserve(I->events[a].size());
        for (const Event& e : I->events[a])
          if (remap[e.item()] != ~0u) old.push_back({e.pos, (remap[e.item()] << 2) | e.type()});
        I->events[a].resize(old.size() + fresh[a].size());
        std::merge(old.begin(), old.end(), fresh[a].begin(), fresh[a].end(), I->events[a].begin());
      }
    }
    I->items = std::move(next);
  }

  void openAll(Items* I, const Bounds3f& box) const {
    std::vector<char> open(I->items.size());
    for (size_t i = 0; i < open.size(); ++i) open[i] = I->items[i].proxy;
    openProxies(I, box, open);
  }

  // Hierarchical: open the proxies that fill half the node or more (no plane separates them
  // from the rest) or hold a large share of its primitives (the split's resolution), then
  // proxies, largest first, until the node has enough candidates.
  void openForCandidates(Items* I, const Bounds3f& box) const {
    const float nodeArea = box.surfaceArea();
    for (;;) {
      uint64_t total = 0;
      for (const BuildItem& it : I->items) total += it.primitives;
      const float heavy = float(total) * opt().proxyShare;
      std::vector<char> open(I->items.size(), 0);
      bool any = false;
      for (size_t i = 0; i < I->items.size(); ++i)
        if (I->items[i].proxy && (clippedArea(I->items[i].box, box) >= kBigProxy * nodeArea ||
                                  (I->items[i].primitives > 1 && float(I->items[i].primitives) > heavy)))
          open[i] = any = true;
      if (!any) break;
      openProxies(I, box, open);
    }
    while (I->items.size() < size_t(opt().minCandidates)) {
      int pick = -1;
      float area = -1;
      for (size_t i = 0; i < I->items.size(); ++i)
        if (I->items[i].proxy) {
          const float a = clippedArea(I->items[i].box, box);
          if (a > area) { area = a; pick = int(i); }
        }
      if (pick < 0) return;
      std::vector<char> open(I->items.size(), 0);
      open[pick] = 1;
      openProxies(I, box, open);
    }
  }

  // Decides node `n`: a split (children's items in `below`, `above`) or a leaf (n's items).
  Split decide(LazyNode* n, Items* items, Items* below, Items* above) const {
    Items& I = *items;
    const Bounds3f& box = n->box;
    if (opt().hierarchical) openForCandidates(&I, box);
    for (int round = 0;; ++round) {
      if (I.items.empty()) return {};
      float total = 0;
      bool hasProxy = false;
      for (const BuildItem& it : I.items) {
        total += float(it.primitives);
        hasProxy |= it.proxy;
      }
      const bool forcedLeaf = opt().singleLeaf || n->depth >= n->depthLimit || (!hasProxy && I.items.size() <= 1);
      if (forcedLeaf) {
        if (hasProxy) { openAll(&I, box); continue; }
        return {};
      }
      tree.counters_->candidates.fetch_add(I.items.size(), std::memory_order_relaxed);
      const Split s = !opt().scan ? kd::sortedSplit(opt(), I.items, I.events, box, total)
                      : I.items.size() < size_t(opt().scanExactBelow) ? kd::exactSplit(opt(), I.items, box, total)
                                                                      : kd::scanSplit(opt(), I.items, box);
      const float leafCost = opt().intersectionCost * total;
      // A proxy is no primitive: a plane through it costs it on both sides until it opens, so a
      // split over proxies is never counted as a bad refinement.
      const int bad = int(n->badRefines) + (s.cost > leafCost && !hasProxy ? 1 : 0);
      const bool wantLeaf = s.axis < 0 || (s.cost > 4 * leafCost && total < 16) || bad >= 3;
      if (wantLeaf) {
        if (hasProxy) { openAll(&I, box); continue; }
        return {};
      }
      if (hasProxy && round < opt().refineRounds) {
        // Proxies the plane cuts through would go to both sides whole: open them and choose
        // again from their children.
        std::vector<char> open(I.items.size(), 0);
        bool any = false;
        for (size_t i = 0; i < I.items.size(); ++i) {
          const BuildItem& it = I.items[i];
          if (it.proxy && it.box.lower[s.axis] < s.position && it.box.upper[s.axis] > s.position) open[i] = any = true;
        }
        if (any) { openProxies(&I, box, open); continue; }
      }
      partition(I, s, below, above);
      n->badRefines = uint8_t(bad);  // below 3 here
      return s;
    }
  }

  void partition(const Items& I, const Split& s, Items* below, Items* above) const {
    const int a = s.axis;
    const float p = s.position;
    const size_t n = I.items.size();
    // Each child's index of item i (~0: not in that child), counted before anything is copied:
    // a child's lists are its record's memory until a ray expands it (or for the whole frame),
    // so they are made at their exact size, not at a growing vector's up to twice it.
    std::vector<uint32_t> toBelow(n, ~0u), toAbove(n, ~0u);
    uint32_t belowCount = 0, aboveCount = 0;
    for (size_t i = 0; i < n; ++i) {
      const Bounds3f& b = I.items[i].box;
      // A box flat in the plane goes below (it is hit from either side at the plane).
      if (b.lower[a] < p || (b.lower[a] == p && b.upper[a] == p)) toBelow[i] = belowCount++;
      if (b.upper[a] > p) toAbove[i] = aboveCount++;
    }
    below->items.reserve(belowCount);
    above->items.reserve(aboveCount);
    for (size_t i = 0; i < n; ++i) {
      if (toBelow[i] != ~0u) below->items.push_back(I.items[i]);
      if (toAbove[i] != ~0u) above->items.push_back(I.items[i]);
    }
    if (opt().scan) return;
    for (int k = 0; k < 3; ++k) {
      size_t belowEvents = 0, aboveEvents = 0;
      for (const Event& e : I.events[k]) belowEvents += toBelow[e.item()] != ~0u, aboveEvents += toAbove[e.item()] != ~0u;
      below->events[k].reserve(belowEvents);
      above->events[k].reserve(aboveEvents);
      for (const Event& e : I.events[k]) {
        const uint32_t i = e.item();
        if (toBelow[i] != ~0u) below->events[k].push_back({e.pos, (toBelow[i] << 2) | e.type()});
        if (toAbove[i] != ~0u) above->events[k].push_back({e.pos, (toAbove[i] << 2) | e.type()});
      }
    }
  }

  // A finer level's subtree root: its items (the level's geometry in its box) from the refiner,
  // and its own depth budget.
  void startLevel(LazyNode* n, Items* I) {
    Counters& c = *tree.counters_;
    std::vector<uint32_t> kept;
    tree.refiner_->refine(n->candidates, n->candidateCount, n->level, n->box, &I->items, &kept);
    n->candidateCount = uint32_t(kept.size());
    uint32_t* list = kept.empty() ? nullptr : arenas.local().allocate(kept.size());
    std::copy(kept.begin(), kept.end(), list);
    n->candidates = list;
    if (!opt().scan) makeEvents(I->items, 0, &I->events, false);
    const int budget = int(8 + 1.3f * std::log2(float(std::max<size_t>(I->items.size(), 1))));
    n->depthLimit = int16_t(std::min(n->depth + budget, kMaxTraversalDepth - 2));
    n->badRefines = 0;
    c.levelRootsExpanded.fetch_add(1, std::memory_order_relaxed);
    c.levelItems.fetch_add(I->items.size(), std::memory_order_relaxed);
  }

  // A lazy node for the subtree of level `level` below the leaf `n` (whose leaf primitives, if
  // base ones, are the candidates).
  uint32_t levelRoot(const LazyNode* n, int level, const uint32_t* candidates, uint32_t count) {
    auto* root = new LazyNode();
    root->box = n->box;
    root->depth = int16_t(n->depth + 1);
    root->level = int16_t(level);
    root->levelRoot = true;
    root->candidates = candidates;
    root->candidateCount = count;
    const uint32_t index = tree.nodes_->allocate(2);  // pairs only (see build)
    const uint32_t record = tree.newRecord(root);
    tree.counters_->levelRoots.fetch_add(1, std::memory_order_relaxed);
    (*tree.nodes_)[index].store((uint64_t(record) << 32) | 7, std::memory_order_relaxed);
    return index;
  }

  // The word of a leaf holding n's items: a plain leaf, or (multi-scale trees) a leaf final for
  // its levels and the root of the next finer level's subtree.
  uint64_t leafWord(LazyNode* n, const std::vector<BuildItem>& items) {
    Counters& c = *tree.counters_;
    const uint32_t count = uint32_t(items.size());
    uint32_t* prims = nullptr;
    LeafBoxes* boxes = nullptr;
    if (count > 0) {
      PrimitiveArena& arena = arenas.local();
      prims = arena.allocate(count);
      for (uint32_t i = 0; i < count; ++i) prims[i] = items[i].id;
      if (!opt().singleLeaf && keepsBoxes(n->box, items)) {  // the brute-force oracle tests everything
        static_assert(alignof(LeafBoxes) <= alignof(uint32_t));
        boxes = new (arena.allocate((LeafBoxes::bytes(count) + 3) / 4)) LeafBoxes;  // trivial: freed with the arena
        boxes->fill(n->box, count, [&](uint32_t k) { return items[k].box; });
      }
    }
    c.leaves.fetch_add(1, std::memory_order_relaxed);
    c.references.fetch_add(count, std::memory_order_relaxed);
    // Base primitives are candidates for every finer level; a finer level's leaf passes its
    // subtree's candidates on (an empty one too: finer levels may bulge into its box).
    const bool base = n->level < 0;
    const uint32_t* candidates = base ? prims : n->candidates;
    const uint32_t candidateCount = base ? count : n->candidateCount;
    if (!tree.refiner_ || candidateCount == 0) {
      if (count == 0) c.emptyLeaves.fetch_add(1, std::memory_order_relaxed);
      const uint32_t record = tree.leaves_->allocate(1);
      (*tree.leaves_)[record] = PlainLeaf{prims, boxes};
      return (uint64_t(record) << 32) | (uint64_t(count) << 4) | 3;
    }
    MultiScaleLeaf leaf;
    leaf.primitives = prims;
    leaf.boxes = boxes;
    leaf.count = count;
    leaf.grids = !base;
    leaf.first = int16_t(base ? 0 : n->level);
    leaf.last = int16_t(base ? tree.refiner_->baseLeafLevel(prims, count) : n->level);
    if (leaf.last + 1 < tree.refiner_->levelCount()) leaf.finer = levelRoot(n, leaf.last + 1, candidates, candidateCount);
    const uint32_t record = tree.multiScale_->allocate(1);
    (*tree.multiScale_)[record] = leaf;
    c.multiScaleLeaves.fetch_add(1, std::memory_order_relaxed);
    if (count == 0) c.emptyLeaves.fetch_add(1, std::memory_order_relaxed);
    return (uint64_t(record) << 32) | (uint64_t(count) << 4) | 8 | 3;
  }

  // Expands lazy node `index` (whose record is `n`, claimed by this thread) and publishes it.
  void expand(uint32_t index, LazyNode* n) {
    Counters& c = *tree.counters_;
    Items items = n->takeItems();
    if (n->levelRoot) startLevel(n, &items);
    Items below, above;
    const Split s = decide(n, &items, &below, &above);
    uint64_t w;
    if (s.axis < 0) {
      w = leafWord(n, items.items);
    } else {
      const uint32_t pair = tree.nodes_->allocate(2);
      Bounds3f boxes[2] = {n->box, n->box};
      boxes[0].upper[s.axis] = s.position;
      boxes[1].lower[s.axis] = s.position;
      Items* sides[2] = {&below, &above};
      for (int k = 0; k < 2; ++k) {
        auto* child = new LazyNode();
        child->box = boxes[k];
        child->depth = int16_t(n->depth + 1);
        child->depthLimit = n->depthLimit;
        child->badRefines = n->badRefines;
        child->level = n->level;
        child->candidates = n->candidates;
        child->candidateCount = n->candidateCount;
        child->keep(std::move(*sides[k]));
        const uint32_t record = tree.newRecord(child);
        (*tree.nodes_)[pair + k].store((uint64_t(record) << 32) | 7, std::memory_order_relaxed);
      }
      w = (uint64_t(std::bit_cast<uint32_t>(s.position)) << 32) | (uint64_t(pair) << 2) | uint64_t(s.axis);
      uint32_t depth = c.maxDepth.load(std::memory_order_relaxed);
      while (uint32_t(n->depth + 1) > depth && !c.maxDepth.compare_exchange_weak(depth, uint32_t(n->depth + 1))) {}
    }
    (*tree.nodes_)[index].store(w, std::memory_order_release);
    c.expanded.fetch_add(1, std::memory_order_relaxed);
  }

  // Eager: expands node `index` and everything below it (built or lazy; no rays meanwhile).
  void expandAll(uint32_t index) {
    const uint64_t w = tree.word(index);
    size_t size = 0;
    if (isLazy(w)) {
      LazyRecord& record = (*tree.lazy_)[payloadOf(w)];
      const uintptr_t r = record.word.load(std::memory_order_acquire);
      if (!LazyRecord::pending(r) || LazyRecord::nodeOf(r)->levelRoot) return;  // finer levels: only rays know which they need
      LazyNode* n = record.claim();
      if (!n) return;
      size = n->items.size();
      expand(index, n);
      tree.finishRecord(&record, n);
    }
    const uint64_t e = tree.word(index);
    if (isLeaf(e)) return;
    const uint32_t ch = childrenOf(e);
    if (size > kParallelExpandThreshold) {
      tbb::task_group group;
      group.run([&] { expandAll(ch); });
      expandAll(ch + 1);
      group.wait();
    } else {
      expandAll(ch);
      expandAll(ch + 1);
    }
  }

  // Without hierarchy: every primitive below `root`, in the hierarchy's order (breadth first,
  // each level's proxies opened in parallel).
  std::vector<BuildItem> flatten(const BuildItem& root) {
    std::vector<BuildItem> prims, frontier;
    if (root.proxy) frontier.push_back(root);
    else prims.push_back(root);
    uint64_t opened = 0;
    while (!frontier.empty()) {
      std::vector<const std::vector<BuildItem>*> children(frontier.size());
      tbb::parallel_for(size_t(0), frontier.size(), [&](size_t i) { children[i] = &tree.hierarchy_->open(frontier[i]); });
      opened += frontier.size();
      std::vector<BuildItem> next;
      for (const auto* list : children)
        for (const BuildItem& c : *list) {
          if (!usable(c.box)) continue;
          (c.proxy ? next : prims).push_back(c);
        }
      frontier = std::move(next);
    }
    tree.counters_->proxiesOpened.fetch_add(opened, std::memory_order_relaxed);
    return prims;
  }
};

// ---------------------------------------------------------------------------------------------
// The tree

LazyKdTree::LazyKdTree()
    : nodes_(std::make_unique<Chunked<std::atomic<uint64_t>>>()),
      lazy_(std::make_unique<Chunked<LazyRecord>>()),
      leaves_(std::make_unique<Chunked<PlainLeaf>>()),
      multiScale_(std::make_unique<Chunked<MultiScaleLeaf>>()),
      builder_(std::make_unique<Builder>(*this)),
      counters_(std::make_unique<Counters>()) {}

LazyKdTree::~LazyKdTree() { clear(); }

void LazyKdTree::clear() {
  for (uint32_t i = 0; i < lazy_->size(); ++i) {
    const uintptr_t r = (*lazy_)[i].word.exchange(0);
    if (LazyRecord::pending(r)) delete LazyRecord::nodeOf(r);  // expanded: freed then
  }
  nodes_->reset();
  lazy_->reset();
  leaves_->reset();
  multiScale_->reset();
  for (PrimitiveArena& a : builder_->arenas) a.clear();
  counters_->reset();
  root_ = kNone;
  hierarchy_ = nullptr;
  refiner_ = nullptr;
  bounds_ = Bounds3f();
}

void LazyKdTree::build(const BuildHierarchy& hierarchy, const KdBuildOptions& options, const LevelRefiner* refiner) {
  clear();
  hierarchy_ = &hierarchy;
  refiner_ = refiner;
  if (refiner && refiner->levelCount() > kMaxTreeLevels)
    throw std::invalid_argument("LazyKdTree: more levels than kMaxTreeLevels");
  options_ = options;
  const BuildItem root = hierarchy.root();
  const uint64_t n = hierarchy.primitiveCount();
  if (n == 0 || !usable(root.box)) return;
  maxDepth_ = std::min(int(8 + 1.3f * std::log2(float(n))), kMaxTraversalDepth - 2);
  auto* node = new LazyNode();
  node->depthLimit = int16_t(maxDepth_);
  if (options.hierarchical) {
    node->items.push_back(root);
    node->box = root.box;
  } else {
    node->items = builder_->flatten(root);
    for (const BuildItem& it : node->items) node->box.extend(it.box);
  }
  if (node->items.empty()) {
    delete node;
    return;
  }
  node->box = node->box.conservative();
  bounds_ = node->box;
  if (!options.scan) {
    node->events = std::make_unique<kd::Events>();
    makeEvents(node->items, 0, node->events.get(), true);
  }
  root_ = nodes_->allocate(2);  // pairs only, so that pairs never straddle a chunk
  const uint32_t record = newRecord(node);
  (*nodes_)[root_].store((uint64_t(record) << 32) | 7, std::memory_order_release);
  if (!options.lazy) builder_->expandAll(root_);
}

void LazyKdTree::expandAll() {
  if (root_ != kNone) builder_->expandAll(root_);
}

uint64_t LazyKdTree::expand(uint32_t index) const {
  const uint64_t w = word(index);
  if (!isLazy(w)) return w;
  const LazyBuildClock clock;  // expanding, or waiting for the thread that does
  LazyRecord& record = (*lazy_)[payloadOf(w)];
  if (LazyNode* n = record.claim()) {
    builder_->expand(index, n);
    finishRecord(&record, n);
    return word(index);
  }
  // Another thread is expanding it: wait (an expansion is one split over a short list).
  record.waitExpanded();
  return word(index);
}

uint32_t LazyKdTree::newRecord(LazyNode* node) const {
  const uint32_t record = lazy_->allocate(1);
  static_assert(alignof(LazyNode) > LazyRecord::kStateBits, "the state lives in the address's low bits");
  // Reused chunks keep the last frame's values; published by the release store of the node's word.
  (*lazy_)[record].word.store(reinterpret_cast<uintptr_t>(node), std::memory_order_relaxed);
  node->countedBytes = node->bytes();  // a level root's items come at its expansion, and go with it
  counters_->records.fetch_add(1, std::memory_order_relaxed);
  counters_->recordBytes.fetch_add(node->countedBytes, std::memory_order_relaxed);
  return record;
}

void LazyKdTree::finishRecord(LazyRecord* record, LazyNode* node) const {
  // The node's word is published: only the claiming thread ever read the build record.
  counters_->recordBytes.fetch_sub(node->countedBytes, std::memory_order_relaxed);
  delete node;
  counters_->records.fetch_sub(1, std::memory_order_relaxed);
  record->word.store(LazyRecord::kExpanded, std::memory_order_release);
  record->word.notify_all();
}

LazyKdStats LazyKdTree::stats() const {
  LazyKdStats s;
  const Counters& c = *counters_;
  s.nodes = root_ == kNone ? 0 : nodes_->size() - 1;  // the root's pair has one unused slot
  s.leaves = c.leaves.load();
  s.emptyLeaves = c.emptyLeaves.load();
  s.expanded = c.expanded.load();
  // Finer levels' subtree roots no ray reached are not pending work: no ray needed the level.
  s.levelSubtrees = c.levelRootsExpanded.load();
  s.pending = lazy_->size() - s.expanded - (c.levelRoots.load() - s.levelSubtrees);
  s.multiScaleLeaves = c.multiScaleLeaves.load();
  s.levelItems = c.levelItems.load();
  s.proxiesOpened = c.proxiesOpened.load();
  s.candidates = c.candidates.load();
  s.primitiveReferences = c.references.load();
  s.maxDepth = c.maxDepth.load();
  return s;
}

double LazyKdTree::sahCost() const {
  if (root_ == kNone) return 0;
  const double rootArea = bounds_.surfaceArea();
  if (!(rootArea > 0)) return 0;
  std::vector<std::pair<uint32_t, Bounds3f>> stack{{root_, bounds_}};
  double cost = 0;
  while (!stack.empty()) {
    auto [index, box] = stack.back();
    stack.pop_back();
    const uint64_t w = word(index);
    const double p = box.surfaceArea() / rootArea;
    if (isLazy(w)) {
      const uintptr_t r = (*lazy_)[payloadOf(w)].word.load(std::memory_order_acquire);
      if (LazyRecord::pending(r)) {
        double prims = 0;
        for (const BuildItem& it : LazyRecord::nodeOf(r)->items) prims += it.primitives;
        cost += p * options_.intersectionCost * prims;
      }
      continue;
    }
    if (isLeaf(w)) {
      cost += p * options_.intersectionCost * countOf(w);
      continue;
    }
    cost += p * options_.traversalCost;
    Bounds3f below = box, above = box;
    below.upper[axisOf(w)] = splitOf(w);
    above.lower[axisOf(w)] = splitOf(w);
    stack.push_back({childrenOf(w), below});
    stack.push_back({childrenOf(w) + 1, above});
  }
  return cost;
}

size_t LazyKdTree::memoryBytes() const {
  size_t bytes = nodes_->bytes() + lazy_->bytes() + leaves_->bytes() + multiScale_->bytes();
  for (const PrimitiveArena& a : builder_->arenas) bytes += a.used;
  bytes += size_t(counters_->recordBytes.load());  // pending nodes, with their item lists
  return bytes;
}

}  // namespace razor
