// The Embree comparison tracer's own measurements (issue 6), all on one thread:
//  - BM_EmbreeFrameUpdate: the per-frame cost of keeping Embree's BVH in step with the animated
//    scene graph: rebuild (LOW and MEDIUM quality) against refit, tessellation included, and the
//    trace speed of the tree each leaves (a refit tree is the first frame's tree stretched).
//  - BM_EmbreeRays: rtcIntersect1 / rtcIntersect8 / rtcIntersect16 (and rtcOccluded1 / 16) on the
//    very same rays and triangles, beside the engines' Accelerator::intersect and intersectPacket
//    (Embree's, with the SurfaceHit it makes, and Razor's multiresolution engine) on those rays,
//    and Razor's occluded / occludedPacket on the same shadow rays (BM_RazorRaysShadow).
// Run: build/razor_bench --benchmark_filter='Embree|Engine|Razor' --benchmark_min_time=1
#include <benchmark/benchmark.h>

#include <tbb/global_control.h>

#include <algorithm>
#include <memory>
#include <random>
#include <vector>

#include "razor/accel/engine_factory.h"
#include "razor/core/config.h"
#include "razor/embree/embree_engine.h"
#include "razor/render/camera.h"
#include "razor/scene/generators.h"
#include "razor/shade/secondary_rays.h"

namespace razor {
namespace {

constexpr int kBenchWidth = 256;

struct BenchScene {
  Scene scene;
  PinholeCamera camera;
  explicit BenchScene(const char* name, int size)
      : scene(generateScene(name, {size, 1})), camera(scene.camera, kBenchWidth, kBenchWidth) {}
  FrameContext context() const {
    FrameContext c;
    c.width = c.height = kBenchWidth;
    c.micropolygonPixels = 4;
    c.threads = 1;
    const PinholeCamera* cam = &camera;
    c.edgeTarget = [cam](const Bounds3f& region) { return 4 * cam->pixelWidthNear(region); };
    c.cameraRay = [cam](float px, float py, Ray* ray, RayDifferential* diff) { cam->generate(px, py, ray, diff); };
    return c;
  }
};

// Camera rays in 4x4 pixel blocks (a 16-wide packet is one block, an 8-wide one half of it),
// and one shadow ray from each camera hit to a random point of the first quad light, with the
// differential the integrator gives such a ray (for Razor's level of detail).
constexpr int kBlockRays = 16;
struct RaySet {
  std::vector<Ray> camera, shadow;
  std::vector<RayDifferential> diffs, shadowDiffs;
};

RaySet makeRays(const BenchScene& b, const EmbreeEngine& engine) {
  RaySet set;
  std::mt19937 rng(5);
  std::uniform_real_distribution<float> U(0.f, 1.f);
  for (int by = 0; by < kBenchWidth; by += 4)
    for (int bx = 0; bx < kBenchWidth; bx += 4)
      for (int y = by; y < by + 4; ++y)
        for (int x = bx; x < bx + 4; ++x) {
          Ray ray;
          RayDifferential diff;
          b.camera.generate(x + 0.5f, y + 0.5f, &ray, &diff);
          set.camera.push_back(ray);
          set.diffs.push_back(diff);
          SurfaceHit hit;
          if (!b.scene.quadLights.empty() && engine.intersect(ray, diff, &hit)) {
            const QuadLight& light = b.scene.quadLights[0];
            const Vec3f target = light.corner + light.edge0 * U(rng) + light.edge1 * U(rng);
            Ray s;
            const Vec3f n = dot(hit.geometricNormal, target - hit.position) < 0 ? -hit.geometricNormal : hit.geometricNormal;
            s.origin = hit.position + n * (maxComponent(hit.positionError) * 2);
            s.direction = target - s.origin;
            s.tMin = 0;
            s.tMax = 1 - 1e-4f;
            set.shadow.push_back(s);
            set.shadowDiffs.push_back(areaLightDifferential(BeamWidth(ray, diff).at(hit.t), light.edge0, light.edge1));
          }
        }
  return set;
}

void toRtc(const Ray& r, RTCRay* out) {
  *out = {};
  out->org_x = r.origin.x, out->org_y = r.origin.y, out->org_z = r.origin.z;
  out->dir_x = r.direction.x, out->dir_y = r.direction.y, out->dir_z = r.direction.z;
  out->tnear = r.tMin, out->tfar = r.tMax, out->mask = ~0u;
}

template <int N, typename Packet>
void fillPacket(const Ray* rays, Packet* p, int* valid) {
  for (int k = 0; k < N; ++k) {
    const Ray& r = rays[k];
    p->ray.org_x[k] = r.origin.x, p->ray.org_y[k] = r.origin.y, p->ray.org_z[k] = r.origin.z;
    p->ray.dir_x[k] = r.direction.x, p->ray.dir_y[k] = r.direction.y, p->ray.dir_z[k] = r.direction.z;
    p->ray.tnear[k] = r.tMin, p->ray.tfar[k] = r.tMax, p->ray.time[k] = 0, p->ray.mask[k] = ~0u;
    p->ray.id[k] = k, p->ray.flags[k] = 0;
    p->hit.geomID[k] = RTC_INVALID_GEOMETRY_ID;
    p->hit.instID[0][k] = RTC_INVALID_GEOMETRY_ID;
    valid[k] = -1;
  }
}

struct Fixture {
  std::unique_ptr<BenchScene> scene;
  std::unique_ptr<EmbreeEngine> engine;
  RaySet rays;
  static Fixture& get() {
    static Fixture f = [] {
      Fixture x;
      x.scene = std::make_unique<BenchScene>("courtyard", 2);
      x.engine = std::make_unique<EmbreeEngine>();
      x.engine->beginFrame(x.scene->scene, x.scene->context());
      x.rays = makeRays(*x.scene, *x.engine);
      return x;
    }();
    return f;
  }
};

// Argument: 0 rtcIntersect1, 8 rtcIntersect8, 16 rtcIntersect16 (coherent context for packets).
void BM_EmbreeRaysCamera(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  Fixture& f = Fixture::get();
  const RTCScene scene = f.engine->rtcScene();
  const std::vector<Ray>& rays = f.rays.camera;
  const int width = int(state.range(0));
  uint64_t hits = 0;
  for (auto _ : state) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (width == 0) {
      for (const Ray& r : rays) {
        RTCRayHit rh;
        toRtc(r, &rh.ray);
        rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
        rtcIntersect1(scene, &context, &rh);
        hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
      }
    } else {
      context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
      alignas(64) int valid[16];  // Embree loads the 16-wide mask as one aligned vector
      if (width == 8) {
        for (size_t i = 0; i + 8 <= rays.size(); i += 8) {
          RTCRayHit8 p;
          fillPacket<8>(&rays[i], &p, valid);
          rtcIntersect8(valid, scene, &context, &p);
          for (int k = 0; k < 8; ++k) hits += p.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
        }
      } else {
        for (size_t i = 0; i + 16 <= rays.size(); i += 16) {
          RTCRayHit16 p;
          fillPacket<16>(&rays[i], &p, valid);
          rtcIntersect16(valid, scene, &context, &p);
          for (int k = 0; k < 16; ++k) hits += p.hit.geomID[k] != RTC_INVALID_GEOMETRY_ID;
        }
      }
    }
  }
  benchmark::DoNotOptimize(hits);
  state.counters["rays/s"] = benchmark::Counter(double(state.iterations() * rays.size()), benchmark::Counter::kIsRate);
  state.counters["quads"] = double(f.engine->buildStats().quads);
}
BENCHMARK(BM_EmbreeRaysCamera)->Arg(0)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond);

// Shadow rays, any hit: rtcOccluded1 (0) against rtcOccluded16 (16, incoherent as they are).
void BM_EmbreeRaysShadow(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  Fixture& f = Fixture::get();
  const RTCScene scene = f.engine->rtcScene();
  const std::vector<Ray>& rays = f.rays.shadow;
  uint64_t blocked = 0;
  for (auto _ : state) {
    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    if (state.range(0) == 0) {
      for (const Ray& r : rays) {
        RTCRay ray;
        toRtc(r, &ray);
        rtcOccluded1(scene, &context, &ray);
        blocked += ray.tfar < 0;
      }
    } else {
      alignas(64) int valid[16];  // Embree loads the 16-wide mask as one aligned vector
      for (size_t i = 0; i + 16 <= rays.size(); i += 16) {
        RTCRayHit16 p;
        fillPacket<16>(&rays[i], &p, valid);
        rtcOccluded16(valid, scene, &context, &p.ray);
        for (int k = 0; k < 16; ++k) blocked += p.ray.tfar[k] < 0;
      }
    }
  }
  benchmark::DoNotOptimize(blocked);
  state.counters["rays/s"] = benchmark::Counter(double(state.iterations() * rays.size()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_EmbreeRaysShadow)->Arg(0)->Arg(16)->Unit(benchmark::kMillisecond);

// Razor's multiresolution engine (adaptive LOD) on the fixture's frame, its packets `packetWidth`
// lanes wide (FrameContext::packetWidth; 1: every ray alone). The
// lazy engine builds what the rays need in a first pass here, so the timed passes trace only.
std::unique_ptr<FrameEngine> warmRazorEngine(const Fixture& f, int packetWidth) {
  FrameContext context = f.scene->context();
  context.packetWidth = packetWidth;
  std::unique_ptr<FrameEngine> razor = makeMultiresFrameEngine(true);
  razor->beginFrame(f.scene->scene, context);
  SurfaceHit hit;
  for (size_t i = 0; i < f.rays.camera.size(); ++i) razor->intersect(f.rays.camera[i], f.rays.diffs[i], &hit);
  for (size_t i = 0; i < f.rays.shadow.size(); ++i) razor->occluded(f.rays.shadow[i], f.rays.shadowDiffs[i]);
  return razor;
}

// Embree's engine on the fixture's frame, tracing intersectPacket as `packets` says.
std::unique_ptr<FrameEngine> embreeEngine(const Fixture& f, EmbreePackets packets) {
  EmbreeSettings settings;
  settings.packets = packets;
  auto embree = std::make_unique<EmbreeEngine>(settings);
  embree->beginFrame(f.scene->scene, f.scene->context());
  return embree;
}

// BM_EngineRaysCamera's argument: the engine and the call that traces the camera rays.
enum CameraCall : int {
  kEmbreeSingle = 0,    // Embree's engine, intersect(): rtcIntersect1 plus the SurfaceHit
  kRazorSingle = 1,     // Razor's engine, intersect()
  kRazorPacket = 2,     // Razor's engine, intersectPacket() per 4x4 block, packets of config::kPacketWidth
  kEmbreeHybrid = 3,    // Embree's engine, intersectPacket() per block: rtcIntersect16, hybrid walk
  kEmbreeCoherent = 4,  // the same, coherent (a few ulps off rtcIntersect1, see EmbreePackets)
};

// The same camera rays through the renderer's interface, one ray at a time or one 4x4 block of
// pixels (16 rays) at a time, as the renderer's camera packets trace them.
void BM_EngineRaysCamera(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  Fixture& f = Fixture::get();
  const auto call = CameraCall(state.range(0));
  std::unique_ptr<FrameEngine> own;
  if (call == kRazorSingle) own = warmRazorEngine(f, 1);
  if (call == kRazorPacket) own = warmRazorEngine(f, config::kPacketWidth);
  if (call == kEmbreeHybrid) own = embreeEngine(f, EmbreePackets::Hybrid);
  if (call == kEmbreeCoherent) own = embreeEngine(f, EmbreePackets::Coherent);
  const Accelerator* engine = own ? own.get() : f.engine.get();
  const bool packets = call == kRazorPacket || call == kEmbreeHybrid || call == kEmbreeCoherent;
  const std::vector<Ray>& rays = f.rays.camera;
  uint64_t hits = 0;
  for (auto _ : state) {
    if (packets) {
      for (size_t i = 0; i < rays.size(); i += kBlockRays) {  // whole blocks: the film is 4-aligned
        SurfaceHit blockHits[kBlockRays];
        bool found[kBlockRays];
        engine->intersectPacket(&rays[i], &f.rays.diffs[i], kBlockRays, blockHits, found);
        for (bool h : found) hits += h;
      }
    } else {
      SurfaceHit hit;
      for (size_t i = 0; i < rays.size(); ++i) hits += engine->intersect(rays[i], f.rays.diffs[i], &hit);
    }
  }
  benchmark::DoNotOptimize(hits);
  state.counters["rays/s"] = benchmark::Counter(double(state.iterations() * rays.size()), benchmark::Counter::kIsRate);
  if (call == kRazorSingle || call == kRazorPacket) {
    EngineStats stats;
    own->endFrame(&stats);
  }
}
BENCHMARK(BM_EngineRaysCamera)
    ->Arg(kEmbreeSingle)
    ->Arg(kRazorSingle)
    ->Arg(kRazorPacket)
    ->Arg(kEmbreeHybrid)
    ->Arg(kEmbreeCoherent)
    ->Unit(benchmark::kMillisecond);

// Razor's engine on BM_EmbreeRaysShadow's shadow rays, any hit. Argument: 0, occluded() one ray
// at a time; 4, 8 or 16, occludedPacket() on groups of 16 rays with the engine's packets that
// many lanes wide. `blocked`: the share of the rays found blocked (the same for every argument).
void BM_RazorRaysShadow(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  Fixture& f = Fixture::get();
  const int packetWidth = int(state.range(0));
  const std::unique_ptr<FrameEngine> razor = warmRazorEngine(f, packetWidth == 0 ? 1 : packetWidth);
  const std::vector<Ray>& rays = f.rays.shadow;
  const std::vector<RayDifferential>& diffs = f.rays.shadowDiffs;
  uint64_t blocked = 0;
  for (auto _ : state) {
    if (packetWidth == 0) {
      for (size_t i = 0; i < rays.size(); ++i) blocked += razor->occluded(rays[i], diffs[i]);
    } else {
      for (size_t i = 0; i < rays.size(); i += kBlockRays) {
        const int count = int(std::min(rays.size() - i, size_t(kBlockRays)));
        bool groupBlocked[kBlockRays];
        razor->occludedPacket(&rays[i], &diffs[i], count, groupBlocked);
        for (int k = 0; k < count; ++k) blocked += groupBlocked[k];
      }
    }
  }
  state.counters["rays/s"] = benchmark::Counter(double(state.iterations() * rays.size()), benchmark::Counter::kIsRate);
  state.counters["blocked"] = double(blocked) / double(std::max<uint64_t>(1, state.iterations() * rays.size()));
  EngineStats stats;
  razor->endFrame(&stats);
}
BENCHMARK(BM_RazorRaysShadow)->Arg(0)->Arg(4)->Arg(8)->Arg(16)->Unit(benchmark::kMillisecond);

// One frame's update of the animated Courtyard: 0 rebuild at LOW, 1 rebuild at MEDIUM, 2 refit
// (the first frame built outside the loop). Each iteration moves to the next frame (animate
// counts as the scene graph's work, not the engine's, and is outside the timing), then
// updates the engine; `trace Mrays/s` is the camera rays' speed on the tree of the last frame.
void BM_EmbreeFrameUpdate(benchmark::State& state) {
  tbb::global_control one(tbb::global_control::max_allowed_parallelism, 1);
  BenchScene b("courtyard", 2);
  EmbreeSettings settings;
  settings.quality = state.range(0) == 1 ? RTC_BUILD_QUALITY_MEDIUM : RTC_BUILD_QUALITY_LOW;
  settings.update = state.range(0) == 2 ? EmbreeUpdate::Refit : EmbreeUpdate::Rebuild;
  EmbreeEngine engine(settings);
  b.scene.animate(0);
  engine.beginFrame(b.scene, b.context());
  int frame = 0;
  double tessellate = 0, commit = 0;
  for (auto _ : state) {
    state.PauseTiming();
    b.scene.animate(float(++frame % 24));
    state.ResumeTiming();
    engine.beginFrame(b.scene, b.context());
    tessellate += engine.buildStats().secondsTessellate;
    commit += engine.buildStats().secondsCommit;
  }
  state.counters["tessellate_ms"] = 1e3 * tessellate / double(state.iterations());
  state.counters["commit_ms"] = 1e3 * commit / double(state.iterations());
  state.counters["quads"] = double(engine.buildStats().quads);
  // Trace speed of the resulting tree (camera rays of this frame).
  uint64_t rays = 0, hits = 0;
  Stopwatch clock;
  for (int pass = 0; pass < 3; ++pass)
    for (int y = 0; y < kBenchWidth; ++y)
      for (int x = 0; x < kBenchWidth; ++x) {
        Ray ray;
        RayDifferential diff;
        b.camera.generate(x + 0.5f, y + 0.5f, &ray, &diff);
        SurfaceHit hit;
        hits += engine.intersect(ray, diff, &hit);
        ++rays;
      }
  benchmark::DoNotOptimize(hits);
  state.counters["trace_Mrays/s"] = double(rays) / clock.seconds() * 1e-6;
}
BENCHMARK(BM_EmbreeFrameUpdate)->Arg(0)->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond);

}  // namespace
}  // namespace razor
