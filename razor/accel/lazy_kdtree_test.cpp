#include "razor/accel/lazy_kdtree.h"

#include <gtest/gtest.h>

#include <mutex>
#include <numeric>
#include <set>
#include <tuple>
#include <random>
#include <thread>

#include "razor/accel/multires_engine.h"
#include "razor/intersect/box.h"
#include "razor/render/camera.h"
#include "razor/scene/generators.h"

namespace razor {

namespace {

// Every combination of lazy, hierarchical and scan.
std::vector<KdBuildOptions> allBuilds() {
  std::vector<KdBuildOptions> out;
  for (int k = 0; k < 8; ++k) {
    KdBuildOptions o;
    o.lazy = k & 1;
    o.hierarchical = k & 2;
    o.scan = k & 4;
    out.push_back(o);
  }
  return out;
}

// ---------------------------------------------------------------------------------------------
// The tree alone: random boxes under a random hierarchy

class TestHierarchy final : public BuildHierarchy {
 public:
  TestHierarchy(std::vector<Bounds3f> boxes, std::mt19937_64& rng) : boxes_(std::move(boxes)) {
    order_.resize(boxes_.size());
    std::iota(order_.begin(), order_.end(), 0u);
    root_ = make(0, uint32_t(boxes_.size()), rng);
  }
  BuildItem root() const override { return root_; }
  const std::vector<BuildItem>& open(const BuildItem& proxy) const override {
    opened_.fetch_add(1);
    return children_[proxy.id];
  }
  uint64_t primitiveCount() const override { return boxes_.size(); }
  const Bounds3f& box(uint32_t p) const { return boxes_[p]; }
  uint64_t opened() const { return opened_.load(); }

 private:
  // Spatial groups, as a scene graph's: the range sorted on its widest axis and cut into 2..5
  // runs; runs of up to 3 boxes hold boxes.
  BuildItem make(uint32_t a, uint32_t b, std::mt19937_64& rng) {
    if (b - a > 3) {
      Bounds3f c;
      for (uint32_t p = a; p < b; ++p) c.extend(order_.empty() ? Vec3f(0.f) : boxes_[order_[p]].center());
      const int axis = maxDimension(c.diagonal());
      std::sort(order_.begin() + a, order_.begin() + b,
                [&](uint32_t x, uint32_t y) { return boxes_[x].center()[axis] < boxes_[y].center()[axis]; });
    }
    BuildItem item;
    item.proxy = true;
    item.id = uint32_t(children_.size());
    item.primitives = b - a;
    children_.emplace_back();
    std::vector<BuildItem> kids;
    if (b - a <= 3) {
      for (uint32_t p = a; p < b; ++p) {
        BuildItem leaf;
        leaf.id = order_[p];
        leaf.box = boxes_[order_[p]];
        kids.push_back(leaf);
      }
    } else {
      const uint32_t fan = 2 + uint32_t(rng() % 4);
      uint32_t start = a;
      for (uint32_t k = 0; k < fan && start < b; ++k) {
        const uint32_t end = k + 1 == fan ? b : std::min(b, start + std::max(1u, (b - a) / fan));
        kids.push_back(make(start, end, rng));
        start = end;
      }
    }
    for (const BuildItem& k : kids) item.box.extend(k.box);
    children_[item.id] = std::move(kids);
    return item;
  }
  std::vector<Bounds3f> boxes_;
  std::vector<uint32_t> order_;
  std::vector<std::vector<BuildItem>> children_;
  BuildItem root_;
  mutable std::atomic<uint64_t> opened_{0};
};

// Clustered random boxes (so the hierarchy means something), some flat, some tiny.
std::vector<Bounds3f> randomBoxes(int n, std::mt19937_64& rng) {
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Bounds3f> boxes;
  Vec3f centre(0.f);
  for (int i = 0; i < n; ++i) {
    if (i % 37 == 0) centre = Vec3f(u(rng), u(rng), u(rng)) * 100.f;
    const Vec3f c = centre + Vec3f(u(rng), u(rng), u(rng)) * 8.f;
    Vec3f half = Vec3f(u(rng), u(rng), u(rng)) * 1.5f;
    if (i % 11 == 0) half[i % 3] = 0;  // flat
    boxes.push_back({c - half, c + half});
  }
  return boxes;
}

TEST(LazyKdTree, EveryBuildFindsTheBruteForceClosestBoxAndAnyHit) {
  std::mt19937_64 rng(3);
  const TestHierarchy h(randomBoxes(1500, rng), rng);
  std::uniform_real_distribution<float> u(0, 1);
  std::vector<Ray> rays;
  for (int r = 0; r < 3000; ++r) {
    Ray ray;
    ray.origin = Vec3f(u(rng), u(rng), u(rng)) * 120.f - Vec3f(10.f);
    ray.direction = Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f);
    if (r % 5 == 0) ray.direction = Vec3f(0, 0, 1);  // axis-parallel rays: planes and flat boxes
    if (r % 7 == 0) ray.tMax = 30;
    rays.push_back(ray);
  }
  auto boxTest = [&](const Ray& ray, const Vec3f& invDir) {
    return [&h, &ray, invDir](uint32_t p, float tMax) {
      float t0, t1;
      return intersectBox(h.box(p), ray, invDir, tMax, &t0, &t1) ? t0 : kInfinity;
    };
  };
  for (const KdBuildOptions& o : allBuilds()) {
    LazyKdTree tree;
    tree.build(h, o);
    int hits = 0;
    for (const Ray& ray : rays) {
      const Vec3f invDir = reciprocal(ray.direction);
      float brute = kInfinity;
      for (uint32_t p = 0; p < h.primitiveCount(); ++p) {
        float t0, t1;
        if (intersectBox(h.box(p), ray, invDir, ray.tMax, &t0, &t1)) brute = std::min(brute, t0);
      }
      const float t = tree.intersect(ray, invDir, boxTest(ray, invDir));
      ASSERT_EQ(t, brute) << o.name();
      const bool blocked = tree.occluded(ray, invDir, [&](uint32_t p) {
        float t0, t1;
        return intersectBox(h.box(p), ray, invDir, ray.tMax, &t0, &t1);
      });
      ASSERT_EQ(blocked, brute < kInfinity) << o.name();
      hits += brute < kInfinity;
    }
    EXPECT_GT(hits, 150);
    const LazyKdStats s = tree.stats();
    EXPECT_GT(s.leaves, 10u) << o.name();
    if (!o.lazy) EXPECT_EQ(s.pending, 0u) << o.name();
    EXPECT_GT(tree.sahCost(), 0) << o.name();
  }
}

// ---------------------------------------------------------------------------------------------
// Multi-scale trees: a toy level system over the random boxes

// Level l of base box p is 2^l pieces: slabs along x, each shrunk in y and z by a share that
// falls with the level (so a finer level's pieces stick out of the coarser level's, as a
// subdivision surface's finer levels do), all inside the base box. The base box is final while
// it has at most `maxPieces` pieces.
class TestRefiner final : public LevelRefiner {
 public:
  struct Piece {
    uint32_t base;
    int level, index;
  };
  TestRefiner(const TestHierarchy& h, int levels, int maxPieces) : h_(h), levels_(levels), maxPieces_(maxPieces) {}
  int levelCount() const override { return levels_; }
  int baseLeafLevel(const uint32_t*, uint32_t) const override {
    int last = 0;
    while (last + 1 < levels_ && (2 << last) <= maxPieces_) ++last;
    return last;
  }
  void refine(const uint32_t* candidates, uint32_t count, int level, const Bounds3f& box,
              std::vector<BuildItem>* items, std::vector<uint32_t>* kept) const override {
    for (uint32_t k = 0; k < count; ++k) {
      if (!h_.box(candidates[k]).overlaps(box)) continue;
      kept->push_back(candidates[k]);
      for (int i = 0; i < (1 << level); ++i) {
        const Bounds3f b = piece(candidates[k], level, i);
        if (!b.overlaps(box)) continue;
        std::lock_guard<std::mutex> lock(mutex_);
        BuildItem item;
        item.box = b;
        item.id = uint32_t(pieces_.size());
        pieces_.push_back({candidates[k], level, i});
        items->push_back(item);
      }
    }
  }
  Bounds3f piece(uint32_t base, int level, int i) const {
    const Bounds3f& b = h_.box(base);
    const Vec3f d = b.diagonal();
    const float n = float(1 << level), shrink = 0.25f * std::ldexp(1.f, -level);
    Bounds3f out;
    out.lower = {b.lower.x + d.x * float(i) / n, b.lower.y + d.y * shrink, b.lower.z + d.z * shrink};
    out.upper = {b.lower.x + d.x * float(i + 1) / n, b.upper.y - d.y * shrink, b.upper.z - d.z * shrink};
    return out;
  }
  Piece pieceOf(uint32_t id) const {
    std::lock_guard<std::mutex> lock(mutex_);
    return pieces_[id];
  }

 private:
  const TestHierarchy& h_;
  int levels_, maxPieces_;
  mutable std::mutex mutex_;
  mutable std::vector<Piece> pieces_;
};

// For random rays cut into random level segments, every build's multi-scale walk reaches every
// piece the ray meets in a segment of the piece's level (through a base leaf serving the level,
// which stands for all of its box's pieces, or a leaf of that level holding the piece), and
// visits leaves only for levels some segment of the ray asks for. Eager builds leave the finer
// levels' subtrees to the rays.
TEST(LazyKdTree, MultiScaleWalksReachEveryPieceOfEverySegmentsLevel) {
  std::mt19937_64 rng(8);
  const TestHierarchy h(randomBoxes(600, rng), rng);
  constexpr int kLevels = 6;
  std::uniform_real_distribution<float> u(0, 1);
  for (const KdBuildOptions& o : allBuilds()) {
    const TestRefiner refiner(h, kLevels, 2);  // base leaves serve levels 0 and 1
    LazyKdTree tree;
    tree.build(h, o, &refiner);
    if (!o.lazy) {
      EXPECT_EQ(tree.stats().pending, 0u) << o.name();
      EXPECT_EQ(tree.stats().levelSubtrees, 0u) << o.name();
      EXPECT_GT(tree.stats().multiScaleLeaves, 0u) << o.name();
    }
    uint64_t wanted = 0;
    for (int r = 0; r < 400; ++r) {
      Ray ray;
      ray.origin = Vec3f(u(rng), u(rng), u(rng)) * 120.f - Vec3f(10.f);
      ray.direction = normalize(Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f));
      if (r % 2) ray.direction = normalize(h.box(uint32_t(rng() % h.primitiveCount())).center() - ray.origin);
      // Segments: [0, 200] cut at random points, each piece at a random level.
      struct Segment {
        float lo, hi;
        int level;
      };
      std::vector<Segment> segs;
      float start = 0;
      while (start < 200) {
        const float end = std::min(200.f, start + 5 + 60 * u(rng));
        segs.push_back({start, end, int(rng() % kLevels)});
        start = end;
      }
      ray.tMax = 200;
      std::vector<int> levels;
      std::vector<float> los, his;
      for (const Segment& sg : segs) levels.push_back(sg.level), los.push_back(sg.lo), his.push_back(sg.hi);
      const LevelWindows windows{int(segs.size()), levels.data(), los.data(), his.data()};
      std::set<std::pair<uint32_t, int>> baseServed;       // (base box, level) served by a base leaf
      std::set<std::tuple<uint32_t, int, int>> piecesSeen;  // pieces reached in a leaf of their level
      float limit = ray.tMax;
      const Vec3f invDir = reciprocal(ray.direction);
      tree.walk(ray, invDir, &limit, &windows,
                [&](const uint32_t* prims, uint32_t n, float*, const LeafLevels& levels) {
                  bool asked = false;
                  for (const Segment& sg : segs) asked |= sg.level >= levels.first && sg.level <= levels.last;
                  ASSERT_TRUE(asked) << o.name() << ": a leaf for levels no segment asks for";
                  for (uint32_t k = 0; k < n; ++k) {
                    if (!levels.grids) {
                      for (int l = levels.first; l <= levels.last; ++l) baseServed.insert({prims[k], l});
                      continue;
                    }
                    const TestRefiner::Piece pc = refiner.pieceOf(prims[k]);
                    ASSERT_EQ(pc.level, levels.first);
                    piecesSeen.insert({pc.base, pc.level, pc.index});
                  }
                });
      for (const Segment& sg : segs)
        for (uint32_t p = 0; p < h.primitiveCount(); ++p)
          for (int i = 0; i < (1 << sg.level); ++i) {
            Ray window = ray;
            window.tMin = sg.lo;
            float t0, t1;
            if (!intersectBox(refiner.piece(p, sg.level, i), window, invDir, sg.hi, &t0, &t1)) continue;
            ++wanted;
            ASSERT_TRUE(baseServed.count({p, sg.level}) || piecesSeen.count({p, sg.level, i}))
                << o.name() << ": ray " << r << " missed piece " << i << " of box " << p << " at level " << sg.level;
          }
    }
    EXPECT_GT(wanted, 1000u) << o.name();
    const LazyKdStats st = tree.stats();
    EXPECT_GT(st.levelSubtrees, 0u) << o.name();
    EXPECT_GT(st.levelItems, st.levelSubtrees) << o.name();
    EXPECT_GT(tree.sahCost(), 0) << o.name();
  }
}

TEST(LazyKdTree, LazyAndEagerBuildTheSameTree) {
  std::mt19937_64 rng(5);
  const TestHierarchy h(randomBoxes(800, rng), rng);
  for (bool hier : {false, true})
    for (bool scan : {false, true}) {
      KdBuildOptions o;
      o.hierarchical = hier;
      o.scan = scan;
      o.lazy = false;
      LazyKdTree eager;
      eager.build(h, o);
      o.lazy = true;
      LazyKdTree lazy;
      lazy.build(h, o);
      // Its memory counts what its pending nodes hold, their item lists too: before any ray, a
      // flat build's root holds every box.
      if (!hier) EXPECT_GE(lazy.memoryBytes(), 800 * sizeof(BuildItem)) << o.name();
      // Rays expand a part of the lazy tree.
      std::uniform_real_distribution<float> u(0, 1);
      for (int r = 0; r < 200; ++r) {
        Ray ray{Vec3f(u(rng), u(rng), u(rng)) * 110.f - Vec3f(5.f),
                Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f)};
        lazy.intersect(ray, reciprocal(ray.direction), [](uint32_t, float) { return kInfinity; });
      }
      EXPECT_GT(lazy.stats().pending, 0u) << o.name();
      EXPECT_LT(lazy.stats().nodes, eager.stats().nodes) << o.name();
      // Then the rest: expanded in another order, the same tree.
      lazy.expandAll();
      const LazyKdStats a = eager.stats(), b = lazy.stats();
      EXPECT_EQ(a.nodes, b.nodes) << o.name();
      EXPECT_EQ(a.leaves, b.leaves) << o.name();
      EXPECT_EQ(a.primitiveReferences, b.primitiveReferences) << o.name();
      EXPECT_EQ(b.pending, 0u) << o.name();
      EXPECT_EQ(lazy.memoryBytes(), eager.memoryBytes()) << o.name();  // no record left pending
      EXPECT_DOUBLE_EQ(eager.sahCost(), lazy.sahCost()) << o.name();
    }
}

TEST(LazyKdTree, HierarchyGivesATreeCloseToTheTreeOverAllGeometry) {
  std::mt19937_64 rng(9);
  const TestHierarchy h(randomBoxes(4000, rng), rng);
  for (bool scan : {false, true}) {
    KdBuildOptions o;
    o.lazy = false;
    o.scan = scan;
    o.hierarchical = false;
    LazyKdTree flat;
    flat.build(h, o);
    o.hierarchical = true;
    LazyKdTree hier;
    hier.build(h, o);
    // The paper: "extremely close" to the tree built from all geometry, from fewer candidates.
    EXPECT_LT(hier.sahCost(), 1.2 * flat.sahCost()) << o.name();
    if (false) std::printf("%s: SAH flat %.1f hier %.1f, candidates flat %llu hier %llu\n", o.name().c_str(), flat.sahCost(), hier.sahCost(), (unsigned long long)flat.stats().candidates, (unsigned long long)hier.stats().candidates);
    EXPECT_LT(hier.stats().candidates, flat.stats().candidates) << o.name();
  }
}

TEST(LazyKdTree, EmptyAndSingleLeafTrees) {
  std::mt19937_64 rng(1);
  const TestHierarchy none({}, rng);
  LazyKdTree tree;
  tree.build(none, {});
  EXPECT_TRUE(tree.empty());
  Ray ray{{0, 0, -5}, {0, 0, 1}};
  EXPECT_EQ(tree.intersect(ray, reciprocal(ray.direction), [](uint32_t, float) { return 1.f; }), kInfinity);
  const TestHierarchy some(randomBoxes(50, rng), rng);
  KdBuildOptions o;
  o.singleLeaf = true;
  tree.build(some, o);
  ray = {{50, 50, -100}, {0, 0, 1}};
  int visited = 0;
  tree.intersect(ray, reciprocal(ray.direction), [&](uint32_t, float) { ++visited; return kInfinity; });
  EXPECT_EQ(visited, 50);
  tree.clear();
  EXPECT_TRUE(tree.empty());
}

// ---------------------------------------------------------------------------------------------
// The engine: random scene graphs of patches

// Scattered quads (none share an edge, so no two patches tie) in a few meshes, instanced by
// nested nodes with random transforms.
Scene randomScene(uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  Scene scene;
  const int material = scene.addMaterial(Material{});
  std::vector<int> meshes;
  for (int m = 0; m < 3; ++m) {
    Mesh mesh;
    mesh.name = "quads";
    mesh.material = material;
    for (int q = 0; q < 40 + 30 * m; ++q) {
      const Vec3f c = Vec3f(u(rng), u(rng), u(rng)) * 6.f;
      const Vec3f e1 = Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f) * 0.8f;
      const Vec3f e2 = Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f) * 0.8f;
      const Vec3f bend = Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f) * 0.2f;
      const int b = int(mesh.restPositions.size());
      mesh.restPositions.insert(mesh.restPositions.end(), {c, c + e1, c + e1 + e2 + bend, c + e2});
      mesh.faceVertexCounts.push_back(4);
      mesh.faceVertexIndices.insert(mesh.faceVertexIndices.end(), {b, b + 1, b + 2, b + 3});
    }
    meshes.push_back(scene.addMesh(std::move(mesh)));
  }
  std::vector<int> groups{Scene::kRoot};
  for (int g = 0; g < 5; ++g) {
    const int parent = groups[rng() % groups.size()];
    const Vec3f t = Vec3f(u(rng), u(rng), u(rng)) * 12.f;
    groups.push_back(scene.addNode(parent, "group", Transform::translate(t) * Transform::rotate(u(rng) * 360, {0, 1, 0})));
  }
  for (int i = 0; i < 9; ++i) {
    const int parent = groups[rng() % groups.size()];
    const Vec3f t = Vec3f(u(rng), u(rng), u(rng)) * 8.f;
    scene.addNode(parent, "instance",
                  Transform::translate(t) * Transform::rotate(u(rng) * 360, normalize(Vec3f(u(rng), 1, u(rng)))) *
                      Transform::scale(Vec3f(0.5f + u(rng))),
                  meshes[rng() % meshes.size()]);
  }
  scene.updateWorld();
  return scene;
}

struct RaySet {
  std::vector<Ray> rays;
  std::vector<RayDifferential> diffs;
};

// Rays from around the scene into it, with differentials that ask for levels 0..3.
RaySet raysInto(const Scene& scene, int n, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<float> u(0, 1);
  const Bounds3f b = scene.bounds();
  RaySet s;
  for (int r = 0; r < n; ++r) {
    const Vec3f from = b.lower + (b.upper - b.lower) * Vec3f(u(rng) * 1.4f - 0.2f, u(rng) * 1.4f - 0.2f, u(rng) * 1.4f - 0.2f);
    const Vec3f to = b.lower + (b.upper - b.lower) * Vec3f(u(rng), u(rng), u(rng));
    Ray ray{from, to - from};
    RayDifferential d;
    const float spread = 0.002f * float(1 + r % 8);
    d.dDirectionX = Vec3f(spread, 0, 0);
    d.dDirectionY = Vec3f(0, spread, 0);
    s.rays.push_back(ray);
    s.diffs.push_back(d);
  }
  return s;
}

MultiresSettings engineSettings(const KdBuildOptions& build) {
  MultiresSettings s;
  s.levels = 4;
  s.micropolygonPixels = 1;
  s.build = build;
  return s;
}

TEST(LazyKdTreeEngine, EveryBuildHitsWhatBruteForceHitsOnRandomScenes) {
  for (uint64_t seed : {1u, 2u}) {
    const Scene scene = randomScene(seed);
    const RaySet rs = raysInto(scene, 1500, seed + 10);
    KdBuildOptions brute;
    brute.singleLeaf = true;
    brute.hierarchical = false;
    MultiresEngine reference;
    reference.build(scene, engineSettings(brute));
    std::vector<SurfaceHit> want(rs.rays.size());
    std::vector<char> found(rs.rays.size());
    int hits = 0;
    for (size_t r = 0; r < rs.rays.size(); ++r) {
      found[r] = reference.intersect(rs.rays[r], rs.diffs[r], &want[r]);
      hits += found[r];
    }
    EXPECT_GT(hits, 80);
    for (const KdBuildOptions& o : allBuilds()) {
      MultiresEngine engine;
      engine.build(scene, engineSettings(o));
      for (size_t r = 0; r < rs.rays.size(); ++r) {
        SurfaceHit hit;
        const bool f = engine.intersect(rs.rays[r], rs.diffs[r], &hit);
        ASSERT_EQ(f, bool(found[r])) << o.name() << " ray " << r;
        ASSERT_EQ(engine.occluded(rs.rays[r], rs.diffs[r]), bool(found[r])) << o.name() << " ray " << r;
        if (!f) continue;
        ASSERT_EQ(hit.t, want[r].t) << o.name() << " ray " << r;
        EXPECT_EQ(hit.position, want[r].position) << o.name();
        EXPECT_EQ(hit.geometricNormal, want[r].geometricNormal) << o.name();
      }
      const MultiresStats st = engine.stats();
      EXPECT_EQ(st.hierarchy.patches, engine.patchCount());
      if (o.hierarchical) EXPECT_GT(st.tree.proxiesOpened, 1u) << o.name();
    }
  }
}

// Packets (issue 4 item 5): every width gives each lane the scalar answer, for every build, on
// divergent rays (random origins and directions, some lanes dead or degenerate) and on coherent
// bundles (one origin towards a small area, as one point's shadow rays); and packets visit
// kD nodes with several lanes active.
TEST(LazyKdTreeEngine, PacketsOfEveryWidthGiveTheScalarAnyHit) {
  const Scene scene = randomScene(5);
  RaySet rs = raysInto(scene, 1200, 17);
  std::mt19937_64 rng(8);
  std::uniform_real_distribution<float> u(0, 1);
  const Bounds3f b = scene.bounds();
  for (int bundle = 0; bundle < 40; ++bundle) {
    const Vec3f from = b.lower + (b.upper - b.lower) * Vec3f(u(rng), u(rng), u(rng));
    const Vec3f to = b.lower + (b.upper - b.lower) * Vec3f(u(rng), u(rng), u(rng));
    for (int k = 0; k < 24; ++k) {
      const Vec3f jitter = Vec3f(u(rng) - 0.5f, u(rng) - 0.5f, u(rng) - 0.5f) * 0.6f;
      Ray ray{from, to + jitter - from};
      ray.tMax = 1 - 1e-4f;  // a shadow ray: up to the light sample
      rs.rays.push_back(ray);
      RayDifferential d;
      d.dDirectionX = Vec3f(0.004f, 0, 0);
      d.dDirectionY = Vec3f(0, 0.004f, 0);
      rs.diffs.push_back(d);
    }
  }
  rs.rays[3].direction = Vec3f(0.f);  // degenerate lanes are answered "not blocked"
  rs.rays[7].tMax = rs.rays[7].tMin;
  for (const KdBuildOptions& o : allBuilds()) {
    std::vector<char> want(rs.rays.size());
    int blockedCount = 0;
    {
      MultiresEngine scalar;
      MultiresSettings st = engineSettings(o);
      st.packetWidth = 1;
      scalar.build(scene, st);
      for (size_t r = 0; r < rs.rays.size(); ++r) blockedCount += want[r] = scalar.occluded(rs.rays[r], rs.diffs[r]);
    }
    EXPECT_GT(blockedCount, 100) << o.name();  // the scene is sparse: most rays pass
    EXPECT_LT(blockedCount, int(rs.rays.size()) - 200) << o.name();
    for (int width : {4, 8, 16}) {
      MultiresEngine engine;
      MultiresSettings st = engineSettings(o);
      st.packetWidth = width;
      engine.build(scene, st);
      // Batches of uneven sizes, so that packets end part full.
      std::vector<char> got(rs.rays.size());
      for (size_t first = 0; first < rs.rays.size();) {
        const int n = std::min<int>(int(1 + (first * 7) % 23), int(rs.rays.size() - first));
        bool blocked[23];
        engine.occludedPacket(&rs.rays[first], &rs.diffs[first], n, blocked);
        for (int k = 0; k < n; ++k) got[first + k] = blocked[k];
        first += size_t(n);
      }
      for (size_t r = 0; r < rs.rays.size(); ++r) ASSERT_EQ(got[r], want[r]) << o.name() << " width " << width << " ray " << r;
      const MultiresStats ms = engine.stats();
      EXPECT_EQ(ms.packetWidth, width);
      EXPECT_GT(ms.packets, rs.rays.size() / size_t(width) / 2) << o.name();
      const double occupancy = double(ms.packetActiveLanes) / (double(ms.packetNodes) * width);
      EXPECT_GT(occupancy, 1.0 / width) << o.name() << " width " << width;  // more than one lane per node
      EXPECT_LE(occupancy, 1.0);
    }
  }
}

TEST(LazyKdTreeEngine, LazyAndEagerBuildsGiveIdenticalImages) {
  // Courtyard frame 0 (looking along the rows): every pixel's hit, and a shadow ray from it.
  Scene scene = generateScene("courtyard", {1, 1});
  scene.animate(0);
  const int w = 48, h = 32;
  const PinholeCamera camera(scene.camera, w, h);
  for (bool hier : {false, true})
    for (bool scan : {false, true}) {
      KdBuildOptions o;
      o.hierarchical = hier;
      o.scan = scan;
      MultiresSettings settings;
      settings.micropolygonPixels = 64;  // tessellation nearly off, as the build ablation
      o.lazy = false;
      settings.build = o;
      MultiresEngine eager;
      eager.build(scene, settings);
      o.lazy = true;
      settings.build = o;
      MultiresEngine lazy;
      lazy.build(scene, settings);
      int hits = 0;
      for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x) {
          Ray ray;
          RayDifferential diff;
          camera.generate(x + 0.5f, y + 0.5f, &ray, &diff);
          SurfaceHit a, b;
          const bool fa = eager.intersect(ray, diff, &a), fb = lazy.intersect(ray, diff, &b);
          ASSERT_EQ(fa, fb) << o.name() << " pixel " << x << "," << y;
          if (!fa) continue;
          ++hits;
          ASSERT_EQ(a.t, b.t) << o.name();
          ASSERT_EQ(a.position, b.position) << o.name();
          ASSERT_EQ(a.shadingNormal, b.shadingNormal) << o.name();
          ASSERT_EQ(a.uv, b.uv) << o.name();
          ASSERT_EQ(a.material, b.material) << o.name();
          const Ray shadow{a.position + a.geometricNormal * (a.lodSlack + 1e-3f), normalize(Vec3f(0.4f, 1, 0.3f))};
          ASSERT_EQ(eager.occluded(shadow, diff), lazy.occluded(shadow, diff)) << o.name();
        }
      EXPECT_GT(hits, w * h / 2);
      // The lazy build made a part of the tree only, and opened a part of the scene graph.
      const MultiresStats se = eager.stats(), sl = lazy.stats();
      EXPECT_LT(sl.tree.nodes, se.tree.nodes) << o.name();
      EXPECT_GT(sl.tree.pending, 0u) << o.name();
      if (hier) {
        EXPECT_LT(sl.hierarchy.patchesBounded, sl.hierarchy.patches) << o.name();
        EXPECT_LT(sl.hierarchy.sceneNodesOpened, sl.hierarchy.sceneNodes) << o.name();
      } else {
        EXPECT_EQ(sl.hierarchy.patchesBounded, sl.hierarchy.patches) << o.name();
      }
    }
}

TEST(LazyKdTreeEngine, ThreadsRacingOnOneLazyTreeGetTheSingleThreadResult) {
  const Scene scene = randomScene(7);
  const RaySet rs = raysInto(scene, 3000, 17);
  const int rays = int(rs.rays.size());
  for (bool scan : {false, true}) {
    KdBuildOptions o;
    o.scan = scan;
    auto run = [&](MultiresEngine& engine, int threads) {
      std::vector<std::vector<float>> out(threads, std::vector<float>(rays));
      std::vector<std::thread> pool;
      for (int k = 0; k < threads; ++k)
        pool.emplace_back([&, k] {
          // Every thread traces every ray, each in its own order: all race for the same nodes,
          // the root first.
          for (int i = 0; i < rays; ++i) {
            const int r = int((uint64_t(i) * 7919 + uint64_t(k) * 4099) % rays);
            SurfaceHit hit;
            out[k][r] = engine.intersect(rs.rays[r], rs.diffs[r], &hit) ? hit.t : -1.f;
          }
        });
      for (auto& t : pool) t.join();
      return out;
    };
    MultiresEngine one, four;
    one.build(scene, engineSettings(o));
    four.build(scene, engineSettings(o));
    const auto a = run(one, 1);
    const auto b = run(four, 4);
    for (int k = 0; k < 4; ++k)
      for (int r = 0; r < rays; ++r) ASSERT_EQ(a[0][r], b[k][r]) << o.name() << " ray " << r;
    const MultiresStats s1 = one.stats(), s4 = four.stats();
    EXPECT_EQ(s1.tree.nodes, s4.tree.nodes);  // each node expanded once, never twice
    EXPECT_EQ(s1.tree.expanded, s4.tree.expanded);
    EXPECT_EQ(s1.tree.leaves, s4.tree.leaves);
    EXPECT_EQ(s1.hierarchy.sceneNodesOpened, s4.hierarchy.sceneNodesOpened);
    EXPECT_EQ(s1.hierarchy.patchesBounded, s4.hierarchy.patchesBounded);
  }
}

}  // namespace

}  // namespace razor
