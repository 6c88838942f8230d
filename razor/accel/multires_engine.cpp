#include "razor/accel/multires_engine.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <bit>
#include <cmath>

#include "razor/core/stats.h"

namespace razor {

// ---------------------------------------------------------------------------------------------
// Lazy slots and counters

// One patch at one level, made once by the first thread that needs it; the others wait.
struct MultiresEngine::Slot {
  std::atomic<uint8_t> state{0};  // 0: not made, 1: being made, 2: ready
  bool identity = false;          // intersect the vertices themselves (no coarser level)
  const LevelLattice* lattice = nullptr;
};

struct MultiresEngine::PatchSlots {
  Slot level[kMaxLevels];
};

struct MultiresEngine::Counters {
  std::atomic<uint64_t> touched{0}, lattices{0}, shared{0}, cells{0}, vertices{0}, bytes{0};
  std::array<std::atomic<uint64_t>, kMaxLevels> perLevel{};
};

MultiresEngine::MultiresEngine() : counters_(std::make_unique<Counters>()) {}
MultiresEngine::~MultiresEngine() { endFrame(); }

const MultiresEngine::PatchSlots& MultiresEngine::slotsOf(uint32_t patch) const {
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

const MultiresEngine::Slot& MultiresEngine::slot(uint32_t patch, int level) const {
  Slot& s = const_cast<PatchSlots&>(slotsOf(patch)).level[level];
  for (;;) {
    uint8_t state = s.state.load(std::memory_order_acquire);
    if (state == 2) return s;
    if (state == 0) {
      if (!s.state.compare_exchange_strong(state, 1, std::memory_order_acq_rel)) continue;
      try {
        makeSlot(patch, level, &s);
      } catch (...) {
        s.state.store(0, std::memory_order_release);
        s.state.notify_all();
        throw;
      }
      s.state.store(2, std::memory_order_release);
      s.state.notify_all();
      return s;
    }
    s.state.wait(1, std::memory_order_acquire);  // another thread is making it
  }
}

void MultiresEngine::makeSlot(uint32_t patch, int level, Slot* s) const {
  source_->visit(patch, [&](const LevelPatch& p) {
    const PatchRates rates = p.rates(levels_.threshold(level));
    const PatchRates coarseRates = level > 0 ? p.rates(levels_.threshold(level - 1)) : rates;
    if (level > 0 && rates == coarseRates) {
      // The same lattice as the coarser level: share it, and with it the coarser level's own
      // slot (made now if needed: levels below never wait on levels above, so no deadlock).
      const Slot& coarser = slot(patch, level - 1);
      s->lattice = coarser.lattice;
      s->identity = true;
      counters_->shared.fetch_add(1, std::memory_order_relaxed);
      return;
    }
    const LevelLattice* L = makeLevelLattice(p, rates, coarseRates, level, &threads_.local().arena);
    s->lattice = L;
    s->identity = level == 0;
    counters_->lattices.fetch_add(1, std::memory_order_relaxed);
    counters_->perLevel[level].fetch_add(1, std::memory_order_relaxed);
    counters_->cells.fetch_add(L->cellCount(), std::memory_order_relaxed);
    counters_->vertices.fetch_add(L->vertexCount(), std::memory_order_relaxed);
    counters_->bytes.fetch_add(L->bytes, std::memory_order_relaxed);
  });
}

bool MultiresEngine::hasLattice(uint32_t patch, int level) const {
  const PatchSlots* s = slots_[patch].load(std::memory_order_acquire);
  return s && s->level[level].state.load(std::memory_order_acquire) == 2;
}

const LevelLattice& MultiresEngine::lattice(uint32_t patch, int level) const {
  return *slot(patch, level).lattice;
}

MultiresStats MultiresEngine::stats() const {
  MultiresStats st;
  st.basePatches = patchCount_;
  st.secondsBuild = secondsBuild_;
  st.tree = tree_.stats();
  if (hierarchy_) st.hierarchy = hierarchy_->stats();
  st.patchesTouched = counters_->touched.load();
  st.lattices = counters_->lattices.load();
  st.sharedLattices = counters_->shared.load();
  for (int l = 0; l < kMaxLevels; ++l) st.latticesPerLevel[l] = counters_->perLevel[l].load();
  st.micropolygons = counters_->cells.load();
  st.vertices = counters_->vertices.load();
  st.latticeBytes = counters_->bytes.load() + st.patchesTouched * sizeof(PatchSlots);
  st.packetWidth = settings_.packetWidth;
  for (const ThreadData& t : threads_) {
    st.packets += t.packets.packets;
    st.packetNodes += t.packets.nodes;
    st.packetActiveLanes += t.packets.activeLanes;
  }
  return st;
}

size_t MultiresEngine::memoryBytes() const {
  return tree_.memoryBytes() + (hierarchy_ ? hierarchy_->memoryBytes() : 0) +
         patchCount_ * sizeof(std::atomic<PatchSlots*>) + stats().latticeBytes;
}

void MultiresEngine::endFrame() {
  tree_.clear();  // before the hierarchy it reads
  hierarchy_.reset();
  if (slots_)
    for (size_t p = 0; p < patchCount_; ++p) delete slots_[p].exchange(nullptr);
  threads_.clear();  // the arenas, with every lattice
  Counters& c = *counters_;
  for (auto* a : {&c.touched, &c.lattices, &c.shared, &c.cells, &c.vertices, &c.bytes}) a->store(0);
  for (auto& a : c.perLevel) a.store(0);
}

// ---------------------------------------------------------------------------------------------
// Build

void MultiresEngine::build(const Scene& scene, const MultiresSettings& settings) {
  // Catmull-Clark surfaces persist across frames (their topology does); the frame's cage moves
  // their points.
  std::vector<const CatmullClarkMesh*> surfaces(scene.meshes.size(), nullptr);
  if (catmullClark_.size() < scene.meshes.size()) catmullClark_.resize(scene.meshes.size());
  for (size_t m = 0; m < scene.meshes.size(); ++m) {
    if (scene.meshes[m].scheme != SubdivisionScheme::CatmullClark) continue;
    if (!catmullClark_[m]) catmullClark_[m] = std::make_unique<CatmullClarkMesh>(scene.meshes[m]);
    else catmullClark_[m]->setPositions(scene.meshes[m].positions);
    surfaces[m] = catmullClark_[m].get();
  }
  const Vec3f d = scene.bounds().diagonal();
  start(std::make_shared<ScenePatchSource>(scene, settings.displacement, surfaces), settings,
        scene.bounds().empty() ? 0.f : length(d), &scene, surfaces);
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
  for (int l = 0; l < kMaxLevels; ++l) {
    // The scale s at which lambda = l: E_0 / (m 2^l).
    levelScale_[l] = std::ldexp(double(levels_.e0) / settings_.micropolygonPixels, -l);
    levelScale2_[l] = float(levelScale_[l] * levelScale_[l]);
  }
  source_ = std::move(source);
  patchCount_ = source_->size();
  slots_ = std::make_unique<std::atomic<PatchSlots*>[]>(patchCount_);
  // The hierarchy: the scene graph with per-mesh patch clusters, or (any other patch source)
  // one proxy over every patch. A lazy tree starts from its root alone.
  hierarchy_ = scene ? std::make_unique<PatchHierarchy>(*scene, *source_, surfaces, settings_.displacement, &clusters_)
                     : std::make_unique<PatchHierarchy>(*source_);
  tree_.build(*hierarchy_, settings_.build);
  secondsBuild_ = clock.seconds();
}

// ---------------------------------------------------------------------------------------------
// The continuous level along a ray

// lambda(t) = log2(E_0 / m) - log2(s(t)), with s(t) as RayScale computes it: the smaller of the
// two differential widths perpendicular to the ray, never below the origin's scale. Each width
// is |a + b t| for the perpendicular parts a, b of the differential's origin and direction.
struct MultiresEngine::RayLod {
  Vec3f origin, direction;
  float invDirectionLength2;
  Vec3f ax, bx, ay, by;
  float originScale2;
  float logE0m;
  float maxLevel;

  RayLod(const Ray& ray, const RayDifferential& d, const LevelSet& levels, float m)
      : origin(ray.origin), direction(ray.direction) {
    invDirectionLength2 = 1 / dot(ray.direction, ray.direction);
    const Vec3f u = normalize(ray.direction);
    auto perp = [&](Vec3f v) { return v - u * dot(v, u); };
    ax = perp(d.dOriginX); bx = perp(d.dDirectionX);
    ay = perp(d.dOriginY); by = perp(d.dDirectionY);
    originScale2 = d.originScale * d.originScale;
    logE0m = std::log2(levels.e0 / m);
    maxLevel = float(levels.count - 1);
  }
  float scale2(float t) const {
    const Vec3f x = ax + bx * t, y = ay + by * t;
    float w2 = std::min(dot(x, x), dot(y, y));
    if (std::isnan(w2)) w2 = originScale2;
    return std::max(w2, originScale2);
  }
  float lambda(float t) const {
    const float l = logE0m - 0.5f * std::log2(scale2(t));
    if (std::isnan(l)) return maxLevel;  // no usable scale: full detail
    return std::clamp(l, 0.f, maxLevel);
  }
  // The geomorph weight clamp(lambda(t) - c, 0, 1) of the pair (c, c + 1), given the inverse
  // square of the coarse level's scale; the logarithm only where it is strictly inside (0, 1).
  // lambda - c = -log2(s / coarseScale) = -0.5 log2(s2 / coarseScale2): the ratio form makes
  // the ends exact (w = 0 at the ratio 1, w = 1 at 1/4), so the fast logarithm keeps the weight
  // continuous where the pair starts and ends.
  float weight(float t, float invCoarseScale2) const {
    const float r = scale2(t) * invCoarseScale2;
    if (r >= 1) return 0;         // lambda <= c
    if (r <= 0.25f) return 1;     // lambda >= c + 1
    const float w = -0.5f * fastLog2(r);
    return std::isnan(w) ? 1.f : std::clamp(w, 0.f, 1.f);
  }
  // Where point p projects onto the ray (never behind the origin).
  float project(Vec3f p) const { return std::max(0.f, dot(p - origin, direction) * invDirectionLength2); }
};

float MultiresEngine::lambda(const Ray& ray, const RayDifferential& diff, float t) const {
  return RayLod(ray, diff, levels_, settings_.micropolygonPixels).lambda(t);
}

int MultiresEngine::levelForScale(float scale) const {
  const float l = std::log2(levels_.e0 / (settings_.micropolygonPixels * scale));
  if (std::isnan(l)) return levels_.count - 1;
  return int(std::clamp(std::ceil(l), 0.f, float(levels_.count - 1)));
}

int MultiresEngine::segments(const Ray& ray, const RayDifferential& diff, LodSegment* out) const {
  return segmentsFor(ray, RayLod(ray, diff, levels_, settings_.micropolygonPixels), settings_.fixedLevel, out);
}

int MultiresEngine::segmentsFor(const Ray& ray, const RayLod& lod, int fixedLevel, LodSegment* out) const {
  if (!(ray.tMax > ray.tMin)) return 0;
  if (fixedLevel >= 0 || levels_.count == 1) {
    out[0] = {ray.tMin, ray.tMax, std::max(fixedLevel, 0)};
    return 1;
  }
  if (lod.ax == Vec3f(0.f) && lod.ay == Vec3f(0.f) && ray.tMin >= 0) {
    // Camera and light rays: the neighbours leave from the same origin, so the scale
    // s(t) = max(s_0, k t) grows with t and lambda falls: level l is crossed at S_l / k.
    const double k = std::sqrt(std::min(double(dot(lod.bx, lod.bx)), double(dot(lod.by, lod.by))));
    const double s0 = std::sqrt(double(lod.originScale2));
    int count = 0;
    double start = ray.tMin;
    for (int l = levels_.count - 2; l >= 0; --l) {
      const double S = levelScale_[l];
      if (!(S > s0) || !(k > 0)) continue;  // lambda <= l all along: never crossed
      const double t = S / k;
      if (!(t > start && t < double(ray.tMax))) continue;
      // Before the crossing lambda lies in (l, l + 1]: the pair (l, l + 1).
      out[count++] = {float(start), float(t), l + 1};
      start = t;
    }
    const int last = count > 0 ? out[count - 1].fine - 1
                               : int(std::ceil(lod.lambda(float(std::isfinite(ray.tMax) ? 0.5 * (start + ray.tMax)
                                                                                       : start + std::max(1.0, start)))));
    out[count++] = {float(start), ray.tMax, last};
    return count;
  }
  // In general ceil(lambda) changes only where one of the widths crosses a level's scale
  // S_l = E_0 / (m 2^l), l = 0 .. L - 2: |a + b t|^2 = S_l^2, a quadratic in t.
  double roots[2 * 2 * (kMaxLevels - 1)];
  int n = 0;
  const double tMin = ray.tMin, tMax = ray.tMax;
  for (int d = 0; d < 2; ++d) {
    const Vec3f a = d == 0 ? lod.ax : lod.ay, b = d == 0 ? lod.bx : lod.by;
    const double A = double(b.x) * b.x + double(b.y) * b.y + double(b.z) * b.z;
    const double B = double(a.x) * b.x + double(a.y) * b.y + double(a.z) * b.z;
    const double C0 = double(a.x) * a.x + double(a.y) * a.y + double(a.z) * a.z;
    if (!(A > 0) || !std::isfinite(A) || !std::isfinite(B) || !std::isfinite(C0)) continue;
    for (int l = 0; l + 1 < levels_.count; ++l) {
      const double S = levelScale_[l];
      const double C = C0 - S * S;
      const double disc = B * B - A * C;
      if (!(disc >= 0)) continue;
      const double q = -(B + std::copysign(std::sqrt(disc), B));
      for (double t : {q / A, q != 0 ? C / q : q / A})
        if (t > tMin && t < tMax) roots[n++] = t;
    }
  }
  std::sort(roots, roots + n);
  n = int(std::unique(roots, roots + n) - roots);
  auto fineLevel = [&](float lambda) { return int(std::ceil(lambda)); };  // lambda is clamped
  auto inside = [](double a, double b) {
    if (std::isfinite(a) && std::isfinite(b)) return 0.5 * (a + b);
    if (std::isfinite(a)) return a + std::max(1.0, std::abs(a));
    if (std::isfinite(b)) return b - std::max(1.0, std::abs(b));
    return 0.0;
  };
  int count = 0;
  double start = tMin;
  for (int k = 0; k <= n; ++k) {
    const double end = k < n ? roots[k] : tMax;
    const int fine = fineLevel(lod.lambda(float(inside(start, end))));
    if (count > 0 && out[count - 1].fine == fine) {
      out[count - 1].t1 = float(end);
    } else {
      out[count++] = {float(start), float(end), fine};
    }
    start = end;
  }
  return count;
}

// ---------------------------------------------------------------------------------------------
// Geomorphing intersection

struct MultiresEngine::Hit {
  float t = kInfinity;
  float b0 = 0, b1 = 0, b2 = 0;
  const LevelLattice* lattice = nullptr;
  uint16_t cellU = 0, cellV = 0;
  uint8_t triangle = 0;  // 0: (00,10,11); 1: (00,11,01)
  float weight[3] = {1, 1, 1};  // of the triangle's vertices: 1 is the fine vertex
  Vec3f vertex[3];              // the customised triangle that was hit
};

namespace {

// The customised vertex: P + w (V - P). Exactly V at w = 1 and exactly P at w = 0, and a pure
// function of (V, P, w), so every triangle that shares V moves it to the same bits.
inline Vec3f blendVertex(Vec3f v, Vec3f p, float w) {
  if (w >= 1 || v == p) return v;
  if (w <= 0) return p;
  return p + (v - p) * w;
}

}  // namespace

// One ray's query: its level-of-detail segments, their widened windows and its mailbox, set up
// once; then every patch the kD walk meets is tested through testPatch. A scalar walk and a
// packet walk (one query per lane) run the same tests.
template <bool kAnyHit>
struct MultiresEngine::Query {
  const MultiresEngine& engine;
  Ray ray;
  Vec3f invDir;
  WatertightRay wray;
  RayLod lod;
  bool geomorph = false;
  int n = 0;  // segments
  LodSegment segs[kMaxLodSegments];
  float lo[kMaxLodSegments], hi[kMaxLodSegments];  // the segments' windows, widened
  // Mailbox: a patch referenced by several kD leaves is tested once per ray. Its first test
  // covered the whole ray up to the closest hit of the time (not only the leaf's part), and
  // the closest hit only shrinks, so a second test cannot find anything new. Direct mapped:
  // a collision only costs a repeated test.
  static constexpr uint32_t kMailboxSize = 32;
  uint32_t mailbox[kMailboxSize];
  Hit* best;

  // False when the ray cannot hit anything (degenerate, empty interval, empty scene).
  static bool usable(const Ray& r) {
    return isFinite(r.origin) && isFinite(r.direction) && dot(r.direction, r.direction) > 0 && !std::isnan(r.tMin) &&
           !std::isnan(r.tMax) && r.tMax > r.tMin;
  }

  Query(const MultiresEngine& e, const Ray& r, const RayDifferential& diff, int fixedLevel, Hit* hit)
      : engine(e), ray(r), invDir(reciprocal(r.direction)), wray(r),
        lod(r, diff, e.levels_, e.settings_.micropolygonPixels), best(hit) {
    n = e.segmentsFor(ray, lod, fixedLevel, segs);
    const bool adaptive = fixedLevel < 0 && e.levels_.count > 1;
    geomorph = adaptive && e.settings_.mode == LodMode::Geomorph;
    // Overlap: see MultiresSettings::segmentOverlap. Hits are accepted anywhere within the
    // widened window and the closest one wins, so the overlap cannot add a wrong hit in front
    // of a right one by more than the window's width; it only closes the seam between pairs.
    const float overlap = geomorph ? e.settings_.segmentOverlap : 0.f;
    for (int k = 0; k < n; ++k) {
      lo[k] = k > 0 ? segs[k].t0 - overlap * std::abs(segs[k].t0) : segs[k].t0;
      hi[k] = k + 1 < n ? segs[k].t1 + overlap * std::abs(segs[k].t1) : segs[k].t1;
      lo[k] = std::max(lo[k], ray.tMin);
      hi[k] = std::min(hi[k], ray.tMax);
    }
    std::fill(mailbox, mailbox + kMailboxSize, ~0u);
    best->t = ray.tMax;
  }

  // One patch met by the kD walk: intersected in every segment whose window overlaps the part
  // of the ray inside the patch's box, each with that segment's level pair. (One walk for all
  // segments: the same (patch, segment) pairs as a walk per segment, front to back.)
  bool testPatch(uint32_t patch, float tMax) {
    uint32_t& seen = mailbox[patch & (kMailboxSize - 1)];
    if (seen == patch) return false;
    seen = patch;
    float e0, e1;
    if (!intersectBox(engine.hierarchy_->patchBounds(patch), ray, invDir, tMax, &e0, &e1)) return false;
    bool hitHere = false;
    for (int k = 0; k < n; ++k) {
      if (hi[k] < e0) continue;
      if (lo[k] > e1) break;
      Ray window = ray;
      window.tMin = lo[k];
      window.tMax = std::min(hi[k], kAnyHit ? tMax : best->t);
      if (!(window.tMax > window.tMin)) continue;
      if (testLattice(engine.slot(patch, segs[k].fine), window, segs[k].fine - 1)) {
        if (kAnyHit) return true;
        hitHere = true;
      }
    }
    return hitHere;
  }

  // One lattice within one window: its BVH front to back, each leaf's customised vertices
  // made once.
  bool testLattice(const Slot& s, const Ray& window, int coarseLevel) {
    const LevelLattice& L = *s.lattice;
    const bool blend = geomorph && !s.identity;  // level 0 (coarseLevel -1) is always identity
    const float invCoarseScale2 = blend ? 1 / engine.levelScale2_[coarseLevel] : 0.f;
    const int row = L.row();
    float limit = window.tMax;
    bool hitHere = false;
    float e0, e1;
    if (!intersectBox(L.nodes[0].box, window, invDir, limit, &e0, &e1)) return false;
    // Both children are tested at their parent and pushed far first, so boxes are tested once
    // and the nearer child is walked first; an entry behind the closest hit is skipped.
    struct Entry {
      int node;
      float tEnter;
    };
    Entry stack[64];
    int top = 0;
    stack[top++] = {0, e0};
    while (top > 0) {
      const Entry entry = stack[--top];
      if (entry.tEnter > limit) continue;
      const LatticeNode& node = L.nodes[entry.node];
      if (node.right >= 0) {
        const int left = entry.node + 1;
        float l0, l1, r0, r1;
        const bool hitLeft = intersectBox(L.nodes[left].box, window, invDir, limit, &l0, &l1);
        const bool hitRight = intersectBox(L.nodes[node.right].box, window, invDir, limit, &r0, &r1);
        if (hitLeft && hitRight) {
          if (l0 <= r0) { stack[top++] = {node.right, r0}; stack[top++] = {left, l0}; }
          else { stack[top++] = {left, l0}; stack[top++] = {node.right, r0}; }
        } else if (hitLeft) {
          stack[top++] = {left, l0};
        } else if (hitRight) {
          stack[top++] = {node.right, r0};
        }
        continue;
      }
      // The leaf's vertices (at most 3 x 3), customised for this ray.
      Vec3f v[9];
      float w[9];
      const int du = node.u1 - node.u0 + 1;
      for (int j = node.v0; j <= node.v1; ++j)
        for (int i = node.u0; i <= node.u1; ++i) {
          const int src = j * row + i, dst = (j - node.v0) * du + (i - node.u0);
          const Vec3f fineV = L.position[src];
          if (!blend) {
            v[dst] = fineV;
            w[dst] = 1;
            continue;
          }
          w[dst] = lod.weight(lod.project(fineV), invCoarseScale2);
          v[dst] = blendVertex(fineV, L.coarsePosition[src], w[dst]);
        }
      for (int cv = node.v0; cv < node.v1; ++cv)
        for (int cu = node.u0; cu < node.u1; ++cu) {
          const int i00 = (cv - node.v0) * du + (cu - node.u0);
          const int corner[2][3] = {{i00, i00 + 1, i00 + du + 1}, {i00, i00 + du + 1, i00 + du}};
          for (int tri = 0; tri < 2; ++tri) {
            const int* c = corner[tri];
            TriangleHit th;
            if (!intersectTriangle(wray, v[c[0]], v[c[1]], v[c[2]], window.tMin, limit, &th)) continue;
            hitHere = true;
            if (kAnyHit) return true;
            limit = th.t;
            best->t = th.t;
            best->b0 = th.b0; best->b1 = th.b1; best->b2 = th.b2;
            best->lattice = &L;
            best->cellU = uint16_t(cu);
            best->cellV = uint16_t(cv);
            best->triangle = uint8_t(tri);
            for (int a = 0; a < 3; ++a) {
              best->weight[a] = w[c[a]];
              best->vertex[a] = v[c[a]];
            }
          }
        }
    }
    return hitHere;
  }
};

template <bool kAnyHit>
bool MultiresEngine::trace(const Ray& ray, const RayDifferential& diff, int fixedLevel, Hit* best) const {
  if (!Query<kAnyHit>::usable(ray) || tree_.empty()) return false;
  Query<kAnyHit> q(*this, ray, diff, fixedLevel, best);
  if (kAnyHit) return tree_.occluded(ray, q.invDir, [&](uint32_t patch) { return q.testPatch(patch, ray.tMax); });
  bool found = false;
  tree_.intersect(ray, q.invDir, [&](uint32_t patch, float tMax) {
    if (!q.testPatch(patch, tMax)) return kInfinity;
    found = true;
    return best->t;
  });
  return found;
}

bool MultiresEngine::intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* out) const {
  Hit h;
  if (!trace<false>(ray, diff, settings_.fixedLevel, &h)) return false;
  *out = surfaceHit(ray, h);
  return true;
}

bool MultiresEngine::occluded(const Ray& ray, const RayDifferential& diff) const {
  Hit h;
  return trace<true>(ray, diff, settings_.fixedLevel, &h);
}

void MultiresEngine::occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const {
  switch (settings_.packetWidth) {
    case 4: return occludedPackets<4>(rays, diffs, count, blocked);
    case 8: return occludedPackets<8>(rays, diffs, count, blocked);
    case 16: return occludedPackets<16>(rays, diffs, count, blocked);
    default: Accelerator::occludedPacket(rays, diffs, count, blocked);
  }
}

template <int W>
void MultiresEngine::occludedPackets(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const {
  using Q = Query<true>;
  LazyKdTree::PacketCounters& counters = threads_.local().packets;
  for (int start = 0; start < count; start += W) {
    const int n = std::min(W, count - start);
    // One query per usable lane (placement: a query is large and trivially destructible).
    alignas(Q) unsigned char storage[W][sizeof(Q)];
    Q* query[W];
    Hit hits[W];
    int lane[W];  // packet lane -> ray
    LazyKdTree::Packet<W> packet;
    for (int k = 0; k < n; ++k) {
      const Ray& r = rays[start + k];
      blocked[start + k] = false;
      if (!Q::usable(r) || tree_.empty()) continue;
      const int i = packet.count++;
      lane[i] = start + k;
      query[i] = new (storage[i]) Q(*this, r, diffs[start + k], settings_.fixedLevel, &hits[i]);
      for (int a = 0; a < 3; ++a) {
        packet.origin[a][i] = r.origin[a];
        packet.inverse[a][i] = query[i]->invDir[a];
        packet.direction[a][i] = r.direction[a];
      }
      packet.tMin[i] = r.tMin;
      packet.tMax[i] = packet.limit[i] = r.tMax;
    }
    tree_.walkPacket<W>(packet, [&](const uint32_t* prims, uint32_t primCount, uint32_t mask) {
      for (uint32_t m = mask; m; m &= m - 1) {
        const int i = std::countr_zero(m);
        for (uint32_t k = 0; k < primCount; ++k)
          if (query[i]->testPatch(prims[k], query[i]->ray.tMax)) {
            blocked[lane[i]] = true;
            packet.limit[i] = -kInfinity;  // the lane is done
            break;
          }
      }
    }, &counters);
  }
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
  const Vec3f p0 = h.vertex[0], p1 = h.vertex[1], p2 = h.vertex[2];
  s.position = p0 * h.b0 + p1 * h.b1 + p2 * h.b2;
  // Error of the barycentric interpolation (pbrt-v4, 6.8.5), as GridKdTree::surfaceHit.
  s.positionError = (abs(p0 * h.b0) + abs(p1 * h.b1) + abs(p2 * h.b2)) * gamma(7);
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
    const Vec3f n = w >= 1 ? L.normal[v[a]] : L.coarseNormal[v[a]] + (L.normal[v[a]] - L.coarseNormal[v[a]]) * w;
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
