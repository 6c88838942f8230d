// kD-tree build throughput (primitives/s): the scan SAH (Hunt, Mark and Stoll 2006) against the
// exact sorting SAH (Wald and Havran 2006), eager, over all geometry and through a hierarchy;
// and the lazy build of a Courtyard frame from a camera's rays. One thread (the caller's).
#include <benchmark/benchmark.h>

#include <tbb/global_control.h>

#include <numeric>
#include <random>

#include "razor/accel/lazy_kdtree.h"
#include "razor/accel/multires_engine.h"
#include "razor/render/camera.h"
#include "razor/scene/generators.h"

namespace razor {
namespace {

// Clustered random boxes and a spatial hierarchy over them (median splits, fan-out 4, runs of
// up to 4 boxes), as a scene graph of objects made of patches.
class BenchHierarchy final : public BuildHierarchy {
 public:
  explicit BenchHierarchy(int n) {
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<float> u(0, 1);
    Vec3f centre(0.f);
    for (int i = 0; i < n; ++i) {
      if (i % 64 == 0) centre = Vec3f(u(rng), u(rng), u(rng)) * 1000.f;
      const Vec3f c = centre + Vec3f(u(rng), u(rng), u(rng)) * 20.f, h = Vec3f(u(rng), u(rng), u(rng));
      boxes_.push_back({c - h, c + h});
    }
    order_.resize(n);
    std::iota(order_.begin(), order_.end(), 0u);
    root_ = make(0, uint32_t(n));
  }
  BuildItem root() const override { return root_; }
  const std::vector<BuildItem>& open(const BuildItem& p) const override { return children_[p.id]; }
  uint64_t primitiveCount() const override { return boxes_.size(); }

 private:
  BuildItem make(uint32_t a, uint32_t b) {
    BuildItem item;
    item.proxy = true;
    item.id = uint32_t(children_.size());
    item.primitives = b - a;
    children_.emplace_back();
    std::vector<BuildItem> kids;
    if (b - a <= 4) {
      for (uint32_t p = a; p < b; ++p) {
        BuildItem leaf;
        leaf.id = order_[p];
        leaf.box = boxes_[order_[p]];
        kids.push_back(leaf);
      }
    } else {
      Bounds3f c;
      for (uint32_t p = a; p < b; ++p) c.extend(boxes_[order_[p]].center());
      const int axis = maxDimension(c.diagonal());
      std::sort(order_.begin() + a, order_.begin() + b,
                [&](uint32_t x, uint32_t y) { return boxes_[x].center()[axis] < boxes_[y].center()[axis]; });
      for (uint32_t k = 0; k < 4; ++k) {
        const uint32_t s = a + (b - a) * k / 4, e = a + (b - a) * (k + 1) / 4;
        if (e > s) kids.push_back(make(s, e));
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
};

// Args: primitives, scan (0/1), hierarchical (0/1).
void BM_KdBuildThroughput(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  const BenchHierarchy h(int(state.range(0)));
  KdBuildOptions o;
  o.lazy = false;
  o.scan = state.range(1) != 0;
  o.hierarchical = state.range(2) != 0;
  LazyKdTree tree;
  for (auto _ : state) {
    tree.build(h, o);
    benchmark::DoNotOptimize(tree.stats().nodes);
  }
  state.SetItemsProcessed(state.iterations() * state.range(0));  // primitives/s
  state.SetLabel(o.name());
  state.counters["sah"] = tree.sahCost();
  state.counters["nodes"] = double(tree.stats().nodes);
}
BENCHMARK(BM_KdBuildThroughput)
    ->ArgsProduct({{10000, 100000, 1000000}, {0, 1}, {0, 1}})
    ->Unit(benchmark::kMillisecond);

// A Courtyard frame's engine build plus its camera rays (1 ray per pixel, 128x128, tessellation
// nearly off): the whole per-frame cost of each build combination. Args: size, lazy,
// hierarchical, scan, frame.
void BM_CourtyardFrameBuild(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  Scene scene = generateScene("courtyard", {int(state.range(0)), 1});
  scene.animate(float(state.range(4)));
  const int w = 128, hgt = 128;
  const PinholeCamera camera(scene.camera, w, hgt);
  MultiresSettings settings;
  settings.micropolygonPixels = 1000;
  settings.build.lazy = state.range(1) != 0;
  settings.build.hierarchical = state.range(2) != 0;
  settings.build.scan = state.range(3) != 0;
  MultiresEngine engine;
  for (auto _ : state) {
    engine.build(scene, settings);
    for (int y = 0; y < hgt; ++y)
      for (int x = 0; x < w; ++x) {
        Ray ray;
        RayDifferential diff;
        camera.generate(x + 0.5f, y + 0.5f, &ray, &diff);
        SurfaceHit hit;
        benchmark::DoNotOptimize(engine.intersect(ray, diff, &hit));
      }
    engine.endFrame();
  }
  state.SetLabel(settings.build.name());
}
BENCHMARK(BM_CourtyardFrameBuild)
    ->ArgsProduct({{16}, {0, 1}, {0, 1}, {0, 1}, {0}})
    ->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace razor
