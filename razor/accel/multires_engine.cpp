#include "razor/accel/multires_engine.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>

#include "razor/accel/multires_query.h"
#include "razor/core/stats.h"

namespace razor {

// ---------------------------------------------------------------------------------------------
// Lazy slots and counters

struct MultiresEngine::Counters {
  std::atomic<uint64_t> touched{0}, lattices{0}, shared{0}, cells{0}, vertices{0}, bytes{0};
  std::array<std::atomic<uint64_t>, kMaxLevels> perLevel{};
};

MultiresEngine::MultiresEngine() : counters_(std::make_unique<Counters>()) {}
MultiresEngine::~MultiresEngine() { endFrame(); }

MultiresEngine::PatchSlots& MultiresEngine::slotsOf(uint32_t patch) const {
  std::atomic<PatchSlots*>& entry = slots_[patch];
  PatchSlots* s = entry.load(std::memory_order_acquire);
  if (s) return *s;
  auto* fresh = new PatchSlots();
  if (entry.compare_exchange_strong(s, fresh, std::memory_order_acq_rel)) {
    counters_->touched.fetch_add(1, std::memory_order_relaxed);
    return *fresh;
  }
  delete fresh;  // another thread was first; `s` holds its slots
  return *s;
}

MultiresEngine::Slot MultiresEngine::makeOrAwaitSlot(uint32_t patch, int level) const {
  const LazyBuildClock clock;  // making the lattice, or waiting for the thread that does
  std::atomic<uintptr_t>& word = slotsOf(patch).word[level];
  for (;;) {
    uintptr_t w = word.load(std::memory_order_acquire);
    if (w & kSlotReady) return slotOfWord(w);
    if (w == 0) {
      if (!word.compare_exchange_strong(w, kSlotMaking, std::memory_order_acq_rel)) continue;
      Slot made;
      try {
        made = makeSlot(patch, level);
      } catch (...) {
        word.store(0, std::memory_order_release);
        word.notify_all();
        throw;
      }
      word.store(wordOfSlot(made), std::memory_order_release);
      word.notify_all();
      return made;
    }
    word.wait(kSlotMaking, std::memory_order_acquire);  // another thread is making it
  }
}

MultiresEngine::Slot MultiresEngine::makeSlot(uint32_t patch, int level) const {
  Slot s;
  source_->visit(patch, [&](const LevelPatch& p) {
    const PatchRates rates = p.rates(levels_.threshold(level));
    const PatchRates coarseRates = level > 0 ? p.rates(levels_.threshold(level - 1)) : rates;
    if (level > 0 && rates == coarseRates) {
      // The same lattice as the coarser level: share it, and with it the coarser level's own
      // slot (made now if needed: levels below never wait on levels above, so no deadlock).
      s = {slot(patch, level - 1).lattice, true};
      counters_->shared.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    const LevelLattice* L = makeLevelLattice(p, rates, coarseRates, level, &threads_.local().arena);
    s = {L, level == 0};
    counters_->lattices.fetch_add(1, std::memory_order_relaxed);
    counters_->perLevel[level].fetch_add(1, std::memory_order_relaxed);
    counters_->cells.fetch_add(L->cellCount(), std::memory_order_relaxed);
    counters_->vertices.fetch_add(L->vertexCount(), std::memory_order_relaxed);
    counters_->bytes.fetch_add(L->bytes, std::memory_order_relaxed);
  });
  return s;
}

bool MultiresEngine::hasLattice(uint32_t patch, int level) const { return readySlot(patch, level).lattice != nullptr; }

const LevelLattice& MultiresEngine::lattice(uint32_t patch, int level) const {
  return *slot(patch, level).lattice;
}

MultiresStats MultiresEngine::stats() const {
  MultiresStats st;
  st.basePatches = patchCount_;
  st.secondsBuild = secondsBuild_;
  st.tree = tree_.stats();
  if (perThreadTrees()) {
    st.tree = {};
    st.trees = 0;
    for (const ThreadData& t : threads_) {
      if (!t.tree) continue;
      const LazyKdStats s = t.tree->stats();
      st.tree.nodes += s.nodes, st.tree.leaves += s.leaves, st.tree.emptyLeaves += s.emptyLeaves;
      st.tree.expanded += s.expanded, st.tree.pending += s.pending, st.tree.proxiesOpened += s.proxiesOpened;
      st.tree.candidates += s.candidates, st.tree.primitiveReferences += s.primitiveReferences;
      st.tree.maxDepth = std::max(st.tree.maxDepth, s.maxDepth);
      st.tree.multiScaleLeaves += s.multiScaleLeaves, st.tree.levelSubtrees += s.levelSubtrees;
      st.tree.levelItems += s.levelItems;
      ++st.trees;
    }
  }
  if (hierarchy_) st.hierarchy = hierarchy_->stats();
  st.patchesTouched = counters_->touched.load();
  st.lattices = counters_->lattices.load();
  st.sharedLattices = counters_->shared.load();
  for (int l = 0; l < kMaxLevels; ++l) st.latticesPerLevel[l] = counters_->perLevel[l].load();
  st.micropolygons = counters_->cells.load();
  st.vertices = counters_->vertices.load();
  st.levelGrids = grids_.size();
  st.latticeBytes = counters_->bytes.load() + st.patchesTouched * sizeof(PatchSlots) + grids_.bytes();
  st.packetWidth = settings_.packetWidth;
  st.traversalCounted = settings_.countTraversal;
  for (const ThreadData& t : threads_) {
    st.packets += t.packets.packets;
    st.packetNodes += t.packets.nodes;
    st.packetActiveLanes += t.packets.activeLanes;
    st.packetSingleLaneNodes += t.packets.singleLaneNodes;
    for (size_t type = 0; type < st.traversal.size(); ++type) st.traversal[type].add(t.traversal[type]);
  }
  return st;
}

size_t MultiresEngine::memoryBytes() const {
  size_t trees = tree_.memoryBytes();
  for (const ThreadData& t : threads_)
    if (t.tree) trees += t.tree->memoryBytes();
  return trees + (hierarchy_ ? hierarchy_->memoryBytes() : 0) + patchCount_ * sizeof(std::atomic<PatchSlots*>) +
         stats().latticeBytes;
}

double MultiresEngine::sahCost() const {
  if (!perThreadTrees()) return tree_.sahCost();
  double sum = 0;
  int trees = 0;
  for (const ThreadData& t : threads_)
    if (t.tree) sum += t.tree->sahCost(), ++trees;
  return trees > 0 ? sum / trees : 0.0;
}

const LazyKdTree& MultiresEngine::treeForThisThread() const {
  if (!perThreadTrees()) return tree_;
  ThreadData& t = threads_.local();
  if (!t.tree) {
    t.tree = std::make_unique<LazyKdTree>();
    t.tree->build(*hierarchy_, settings_.build, refiner());  // lazy: its root alone
  }
  return *t.tree;
}

void MultiresEngine::endFrame() {
  tree_.clear();  // before the hierarchy it reads
  for (ThreadData& t : threads_) t.tree.reset();
  hierarchy_.reset();
  if (slots_)
    for (size_t p = 0; p < patchCount_; ++p) delete slots_[p].exchange(nullptr);
  threads_.clear();  // the arenas, with every lattice
  grids_.reset();
  Counters& c = *counters_;
  for (auto* a : {&c.touched, &c.lattices, &c.shared, &c.cells, &c.vertices, &c.bytes}) a->store(0);
  for (auto& a : c.perLevel) a.store(0);
}

// ---------------------------------------------------------------------------------------------
// Build

void MultiresEngine::build(const Scene& scene, const MultiresSettings& settings) {
  // Catmull-Clark surfaces persist across frames (their topology does); the frame's cage moves
  // their points.
  const std::vector<const CatmullClarkMesh*> surfaces = catmullClark_.surfaces(scene);
  const Vec3f d = scene.bounds().diagonal();
  const float diagonal = scene.bounds().empty() ? 0.f : length(d);
  // Local origins (ScenePatchSource): a node gets its own where float world coordinates would
  // be coarser than 1/256 of the finest level's edge E_0 2^-(L-1), i.e. beyond E_0 2^(16-L)
  // (spacing |x| 2^-23). A scene at the origin with E_0 its diagonal never gets there (4 E_0 at
  // 14 levels), so its lattices, hits and images keep their world-space bits.
  const float e0 = settings.e0 > 0 ? settings.e0 : (diagonal > 0 && std::isfinite(diagonal)) ? diagonal : 1.f;
  const int levels = std::clamp(settings.levels, 1, kMaxLevels);
  const float rebaseBeyond = std::ldexp(e0, 16 - levels);
  start(std::make_shared<ScenePatchSource>(scene, settings.displacement, surfaces, rebaseBeyond), settings, diagonal,
        &scene, surfaces);
}

void MultiresEngine::build(std::shared_ptr<const PatchSource> source, const MultiresSettings& settings,
                           float sceneDiagonal) {
  start(std::move(source), settings, sceneDiagonal, nullptr, {});
}

void MultiresEngine::start(std::shared_ptr<const PatchSource> source, const MultiresSettings& settings,
                           float sceneDiagonal, const Scene* scene,
                           const std::vector<const CatmullClarkMesh*>& surfaces) {
  endFrame();
  Stopwatch clock;
  settings_ = settings;
  levels_.count = std::clamp(settings.levels, 1, kMaxLevels);
  levels_.e0 = settings.e0 > 0 ? settings.e0
               : (sceneDiagonal > 0 && std::isfinite(sceneDiagonal)) ? sceneDiagonal : 1.f;
  if (settings_.fixedLevel >= levels_.count) settings_.fixedLevel = levels_.count - 1;
  if (!(settings_.micropolygonPixels > 0)) settings_.micropolygonPixels = 1;
  if (!(settings_.segmentOverlap >= 0)) settings_.segmentOverlap = 0;
  scales_ = LevelScales(levels_, settings_.micropolygonPixels);
  source_ = std::move(source);
  patchCount_ = source_->size();
  slots_ = std::make_unique<std::atomic<PatchSlots*>[]>(patchCount_);
  wholeLevel_ = std::make_unique<std::atomic<int8_t>[]>(patchCount_);
  for (size_t p = 0; p < patchCount_; ++p) wholeLevel_[p].store(-2, std::memory_order_relaxed);
  // The hierarchy: the scene graph with per-mesh patch clusters, or (any other patch source)
  // one proxy over every patch. A lazy tree starts from its root alone.
  hierarchy_ = scene ? std::make_unique<PatchHierarchy>(*scene, *source_, surfaces, settings_.displacement, &clusters_)
                     : std::make_unique<PatchHierarchy>(*source_);
  tree_.build(*hierarchy_, settings_.build, refiner());
  secondsBuild_ = clock.seconds();
}

// ---------------------------------------------------------------------------------------------
// The multi-scale tree's levels (LevelRefiner)

int MultiresEngine::finestWholeLevel(uint32_t patch) const {
  if (!multiScale()) return levels_.count - 1;
  std::atomic<int8_t>& cached = wholeLevel_[patch];
  int8_t level = cached.load(std::memory_order_relaxed);
  if (level >= -1) return level;
  // Cells only grow with the level: a binary search. A race computes the same value twice.
  int last = -1;
  source_->visit(patch, [&](const LevelPatch& p) {
    int lo = 0, hi = levels_.count - 1;  // the answer lies in [lo - 1, hi]
    while (lo <= hi) {
      const int mid = (lo + hi) / 2;
      const PatchRates r = p.rates(levels_.threshold(mid));
      if (int64_t(r.nu) * int64_t(r.nv) <= settings_.gridCells) last = mid, lo = mid + 1;
      else hi = mid - 1;
    }
  });
  cached.store(int8_t(last), std::memory_order_relaxed);
  return last;
}

int MultiresEngine::baseLeafLevel(const uint32_t* patches, uint32_t count) const {
  int last = levels_.count - 1;
  for (uint32_t k = 0; k < count && last >= 0; ++k) last = std::min(last, finestWholeLevel(patches[k]));
  return last;
}

void MultiresEngine::refine(const uint32_t* patches, uint32_t count, int level, const Bounds3f& box,
                            std::vector<BuildItem>* items, std::vector<uint32_t>* kept) const {
  for (uint32_t k = 0; k < count; ++k) {
    const uint32_t patch = patches[k];
    if (!hierarchy_->patchBounds(patch).overlaps(box)) continue;
    kept->push_back(patch);
    // The grids: the largest subtrees of the lattice's BVH with at most gridCells cells whose
    // boxes (which hold every blend of the level pair) overlap the node's.
    const LevelLattice& L = *slot(patch, level).lattice;
    uint32_t stack[64];
    int top = 0;
    stack[top++] = 0;
    while (top > 0) {
      const uint32_t i = stack[--top];
      const LatticeNode& node = L.nodes[i];
      if (!(L.origin == Vec3f(0.f) ? node.box : boundsInWorld(node.box, L.origin).conservative()).overlaps(box)) continue;
      const int64_t cells = int64_t(node.u1 - node.u0) * int64_t(node.v1 - node.v0);
      if (node.right >= 0 && cells > settings_.gridCells) {
        stack[top++] = uint32_t(node.right);
        stack[top++] = i + 1;
        continue;
      }
      if (i >= (1u << 27)) throw std::length_error("MultiresEngine: a lattice with more than 2^27 BVH nodes");
      const uint32_t id = grids_.allocate(1);
      grids_[id] = Grid{patch, i, level};
      BuildItem item;
      // The kD-tree is world space; the lattice's boxes are in its frame (the conservative
      // margin at world scale as ScenePatchSource::bounds gives patch boxes).
      item.box = L.origin == Vec3f(0.f) ? node.box : boundsInWorld(node.box, L.origin).conservative();
      item.id = id;
      items->push_back(item);
    }
  }
}

// ---------------------------------------------------------------------------------------------
// The continuous level along a ray (geometry/lod.h)

float MultiresEngine::lambda(const Ray& ray, const RayDifferential& diff, float t) const {
  return RayLod(ray, diff, scales_).lambda(t);
}

int MultiresEngine::levelForScale(float scale) const {
  const float l = std::log2(levels_.e0 / (settings_.micropolygonPixels * scale));
  if (std::isnan(l)) return levels_.count - 1;
  return int(std::clamp(std::ceil(l), 0.f, float(levels_.count - 1)));
}

int MultiresEngine::segments(const Ray& ray, const RayDifferential& diff, LodSegment* out) const {
  return lodSegments(ray, RayLod(ray, diff, scales_), scales_, settings_.fixedLevel, out);
}


// ---------------------------------------------------------------------------------------------
// Geomorphing intersection (the per-ray query: multires_query.h)

void MultiresEngine::crossings(const Ray& ray, const RayDifferential& diff, std::vector<SurfaceCrossing>* out) const {
  out->clear();
  if (!Query<false, true>::usable(ray) || tree_.empty()) return;
  Hit unused;
  Query<false, true> q(*this, ray, diff, settings_.fixedLevel, &unused);
  q.record = out;
  float limit = ray.tMax;
  treeForThisThread().walk(ray, q.invDir, &limit, q.windows(),
                           [&](const uint32_t* prims, uint32_t count, float* lim, const LeafLevels& levels) {
                             q.testLeaf(prims, count, *lim, levels);
                           });
}

// Where the frame counts, the counting twins (multires_counting.cpp): one branch per query.
bool MultiresEngine::intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* out) const {
  if (settings_.countTraversal) return intersectCounted(ray, diff, out);
  Hit h;
  if (!trace<false>(ray, diff, settings_.fixedLevel, &h)) return false;
  *out = surfaceHit(ray, h);
  return true;
}

bool MultiresEngine::occluded(const Ray& ray, const RayDifferential& diff) const {
  if (settings_.countTraversal) return occludedCounted(ray, diff);
  Hit h;
  return trace<true>(ray, diff, settings_.fixedLevel, &h);
}

bool MultiresEngine::intersectAtLevel(const Ray& ray, int level, SurfaceHit* out) const {
  Hit h;
  if (!trace<false>(ray, RayDifferential{}, std::clamp(level, 0, levels_.count - 1), &h)) return false;
  *out = surfaceHit(ray, h);
  return true;
}

void MultiresEngine::setFixedLevel(int level) {
  settings_.fixedLevel = level < 0 ? -1 : std::min(level, levels_.count - 1);
}

SurfaceHit MultiresEngine::surfaceHit(const Ray&, const Hit& h) const {
  const LevelLattice& L = *h.lattice;
  const uint32_t row = uint32_t(L.row());
  const uint32_t v00 = h.cellV * row + h.cellU, v10 = v00 + 1, v01 = v00 + row, v11 = v01 + 1;
  uint32_t v[3];
  if (h.triangle == 0) { v[0] = v00; v[1] = v10; v[2] = v11; }
  else { v[0] = v00; v[1] = v11; v[2] = v01; }
  SurfaceHit s;
  s.t = h.t;
  // The triangle in the lattice's frame: interpolated there, then moved to world space.
  const Vec3f p0 = h.vertex[0], p1 = h.vertex[1], p2 = h.vertex[2];
  s.position = p0 * h.b0 + p1 * h.b1 + p2 * h.b2;
  // Error of the barycentric interpolation (pbrt-v4, 6.8.5), as every engine computes it.
  s.positionError = (abs(p0 * h.b0) + abs(p1 * h.b1) + abs(p2 * h.b2)) * gamma(7);
  if (!(L.origin == Vec3f(0.f))) {
    // Adding the origin rounds once more (half an ulp of the world position).
    s.position = s.position + L.origin;
    s.positionError = s.positionError * (1 + gamma(1)) + abs(s.position) * gamma(1);
  }
  const Vec3f ng = cross(p1 - p0, p2 - p0);
  const float len = length(ng);
  s.geometricNormal = len > 0 ? ng / len : Vec3f(0, 0, 1);
  // Shading normal and uv blend like the positions: per vertex, by the same weights.
  const float b[3] = {h.b0, h.b1, h.b2};
  Vec3f ns(0.f);
  Vec2f uv{0, 0};
  float slack = 0;
  for (int a = 0; a < 3; ++a) {
    const float w = h.weight[a];
    // Any blend of the pair lies between the fine vertex and its coarse point.
    if (L.coarsePosition) slack = std::max(slack, length(L.position[v[a]] - L.coarsePosition[v[a]]));
    const Vec3f fine = L.normal[v[a]].unpack();
    Vec3f n = fine;
    if (w < 1) {
      const Vec3f coarse = L.coarseNormal[v[a]].unpack();
      n = coarse + (fine - coarse) * w;
    }
    const Vec2f t = w >= 1 ? L.uv[v[a]] : L.coarseUv[v[a]] + (L.uv[v[a]] - L.coarseUv[v[a]]) * w;
    ns += n * b[a];
    uv = uv + t * b[a];
  }
  const float lns = length(ns);
  s.shadingNormal = lns > 0 ? ns / lns : s.geometricNormal;
  s.uv = uv;
  s.material = L.material;
  s.lodSlack = slack;
  // Where phase-one shading interpolates from (split-phase shading).
  s.lattice = &L;
  for (int a = 0; a < 3; ++a) {
    s.vertex[a] = v[a];
    s.barycentric[a] = b[a];
    s.blend[a] = h.weight[a];
  }
  return s;
}

// ---------------------------------------------------------------------------------------------
// Uniform LOD

int MultiresEngine::uniformLevel(int width, int height,
                                 const std::function<void(float, float, Ray*, RayDifferential*)>& generate,
                                 int probesPerSide) const {
  int finest = 0;
  const int n = std::max(probesPerSide, 1);
  for (int y = 0; y < n; ++y)
    for (int x = 0; x < n; ++x) {
      Ray ray;
      RayDifferential diff;
      generate((x + 0.5f) * float(width) / n, (y + 0.5f) * float(height) / n, &ray, &diff);
      SurfaceHit hit;
      if (!intersectAtLevel(ray, 0, &hit)) continue;
      finest = std::max(finest, int(std::ceil(lambda(ray, diff, hit.t))));
    }
  return finest;
}

}  // namespace razor
