#include "razor/verify/cases.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <tuple>
#include <unordered_map>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "razor/accel/engine_factory.h"
#include "razor/core/error.h"
#include "razor/core/stats.h"
#include "razor/verify/case_tools.h"
#include "razor/render/camera.h"
#include "razor/render/renderer.h"
#include "razor/scene/obj_reader.h"
#include "razor/scene/scene_file.h"
#include "razor/shade/integrator.h"
#include "razor/verify/shapes.h"

namespace razor::verify {

namespace {

Scene litSphereScene(float scale, int segments) {
  Scene scene = singleMeshScene(uvSphere(segments, segments / 2, 1), Transform::scale(Vec3f(scale)));
  scene.materials[0].albedo = Vec3f(0.5f);
  // A large light above, facing down (cross(edge0, edge1) = -y).
  scene.quadLights.push_back({Vec3f(-2, 3, -2) * scale, Vec3f(4, 0, 0) * scale, Vec3f(0, 0, 4) * scale, Vec3f(4.f)});
  scene.camera.eye = Vec3f(0, 1.5f, 4) * scale;
  scene.camera.target = Vec3f(0.f);
  scene.camera.fovYDegrees = 40;
  scene.film = {48, 48, 4};
  scene.settings.shadowRays = 16;
  scene.settings.aoRays = 4;
  scene.settings.background = Vec3f(0.2f);  // a sky: ambient occlusion rays too
  scene.updateWorld();
  return scene;
}

// Counts occluded() answers; optionally answers "free" always (the unoccluded estimate).
class CountingAccelerator final : public Accelerator {
 public:
  CountingAccelerator(const Accelerator& inner, bool neverOccluded) : inner_(inner), never_(neverOccluded) {}
  bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const override {
    return inner_.intersect(ray, diff, hit);
  }
  bool occluded(const Ray& ray, const RayDifferential& diff) const override {
    calls_.fetch_add(1, std::memory_order_relaxed);
    if (never_) return false;
    const bool blocked = inner_.occluded(ray, diff);
    if (blocked) {
      blocked_.fetch_add(1, std::memory_order_relaxed);
      ++threadBlocked;
    }
    return blocked;
  }
  uint64_t calls() const { return calls_; }
  uint64_t blocked() const { return blocked_; }
  static thread_local uint64_t threadBlocked;

 private:
  const Accelerator& inner_;
  bool never_;
  mutable std::atomic<uint64_t> calls_{0}, blocked_{0};
};
thread_local uint64_t CountingAccelerator::threadBlocked = 0;

// The frame as razor::Renderer renders it (the same sample keys, strata and shading), over any
// accelerator; `blockedPixels` counts pixels with a blocked occlusion query.
Image renderWith(const Scene& scene, const Accelerator& accel, const ResolvedSettings& s, uint64_t seed, int frame,
                 uint64_t* blockedPixels) {
  const PinholeCamera camera(scene.camera, s.width, s.height);
  ShadingSettings shading;
  shading.shadowRaysPerLight = s.shadowRays;
  shading.aoRays = s.aoRays;
  shading.maxDepth = scene.settings.maxDepth;
  const Integrator integrator(scene, accel, s.effects, shading);
  Image image(s.width, s.height);
  const int spp = s.samplesPerPixel;
  int strataX = int(std::sqrt(float(spp)));
  while (spp % strataX) --strataX;
  const int strataY = spp / strataX;
  const uint64_t frameSeed = mix64(seed * 0x9e3779b97f4a7c15ULL + uint64_t(frame));
  std::atomic<uint64_t> blocked{0};
  tbb::parallel_for(0, s.height, [&](int y) {
    FlushToZeroScope ftz;
    ThreadCounters counters;
    for (int x = 0; x < s.width; ++x) {
      const uint64_t before = CountingAccelerator::threadBlocked;
      Vec3f sum(0.f);
      const uint32_t pixelIndex = uint32_t(y) * uint32_t(s.width) + uint32_t(x);
      for (int k = 0; k < spp; ++k) {
        SampleStream stream(pixelIndex, uint32_t(k), frameSeed);
        const float jx = stream.next(), jy = stream.next();
        float fx, fy;
        Stratified2D::sample(k, strataX, strataY, jx, jy, &fx, &fy);
        Ray ray;
        RayDifferential diff;
        camera.generate(x + fx, y + fy, &ray, &diff);
        sum += integrator.radiance(ray, diff, stream, counters);
      }
      image.at(x, y) = sum / float(spp);
      if (CountingAccelerator::threadBlocked != before) ++blocked;
    }
  });
  if (blockedPixels) *blockedPixels = blocked;
  return image;
}

// The binary's engine begun on the frame as razor::Renderer begins it (the same camera, level of
// detail and effects), for tracing the frame's rays through a counting accelerator.
struct FrameEngineFor {
  PinholeCamera camera;
  std::unique_ptr<FrameEngine> engine;
  FrameEngineFor(const Scene& scene, const ResolvedSettings& s)
      : camera(scene.camera, s.width, s.height), engine(makeFrameEngine()) {
    engine->beginFrame(scene, cameraFrameContext(camera, s));
  }
  ~FrameEngineFor() {
    EngineStats discarded;
    engine->endFrame(&discarded);
  }
  FrameEngineFor(const FrameEngineFor&) = delete;
  FrameEngineFor& operator=(const FrameEngineFor&) = delete;
};

}  // namespace

CaseResult caseShadowAcne(float scale) {
  CaseResult r;
  r.name = fmt::format("shadow_acne_scale_{}", scale);
  r.description = fmt::format("a convex UV sphere (48 x 24 quads) under a large quad light and a sky at scale {}: no "
                              "shadow or ambient-occlusion ray may be blocked, and razor::Renderer's image must equal the "
                              "unoccluded estimate with the same samples",
                              scale);
  try {
    Scene scene = litSphereScene(scale, 48);
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult frame = renderer.render(0);  // animates the scene to frame 0
    const ResolvedSettings& s = renderer.settings();
    const FrameEngineFor frameEngine(scene, s);
    const FrameEngine& engine = *frameEngine.engine;
    CountingAccelerator counting(engine, false), unoccluded(engine, true);
    uint64_t blockedPixels = 0;
    const Image traced = renderWith(scene, counting, s, options.seed, 0, &blockedPixels);
    const Image unblocked = renderWith(scene, unoccluded, s, options.seed, 0, nullptr);
    uint64_t differing = 0, rendererDiffering = 0, lit = 0;
    for (size_t i = 0; i < unblocked.pixels.size(); ++i) {
      if (maxComponent(unblocked.pixels[i]) > 0) ++lit;
      if (traced.pixels[i] != unblocked.pixels[i]) ++differing;
      const Vec3f d = abs(frame.image.pixels[i] - unblocked.pixels[i]);
      if (maxComponent(d) > 1e-5f * std::max(1e-30f, maxComponent(unblocked.pixels[i]))) ++rendererDiffering;
    }
    r.nanPixels = frame.stats.nanPixels;
    r.counts.rays = counting.calls();
    r.details["occlusion_rays"] = counting.calls();
    r.details["occlusion_rays_blocked"] = counting.blocked();
    r.details["pixels"] = unblocked.pixels.size();
    r.details["lit_pixels"] = lit;
    r.details["self_shadowed_pixels"] = blockedPixels;
    r.details["pixels_differing_from_unoccluded"] = differing;
    r.details["renderer_pixels_differing_from_unoccluded"] = rendererDiffering;
    r.details["engine"] = engine.name();
    r.details["memory_bytes"] = engine.memoryBytes();
    if (counting.blocked() > 0)
      r.fail(fmt::format("{} occlusion rays blocked by the convex sphere itself ({} pixels)", counting.blocked(), blockedPixels));
    if (rendererDiffering > 0)
      r.fail(fmt::format("razor::Renderer differs from the unoccluded estimate in {} pixels", rendererDiffering));
    if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels", r.nanPixels));
  } catch (const std::exception& e) {
    r.crashed(e);
  }
  return r;
}

CaseResult caseLightLeak(float scale) {
  CaseResult r;
  r.name = fmt::format("light_leak_scale_{}", scale);
  r.description = fmt::format("a plane under a 1 x 1 quad light with a 4 x 4 blocker between them, at scale {}: every "
                              "shadow ray from the viewed plane must be blocked and the image black",
                              scale);
  try {
    Scene scene;
    scene.addMaterial(Material{});
    auto quad = [&](const char* name, float half, float z) {
      Mesh m;
      m.name = name;
      m.restPositions = {Vec3f(-half, -half, z) * scale, Vec3f(half, -half, z) * scale, Vec3f(half, half, z) * scale,
                         Vec3f(-half, half, z) * scale};
      m.faceVertexCounts = {4};
      m.faceVertexIndices = {0, 1, 2, 3};
      scene.addNode(Scene::kRoot, name, {}, scene.addMesh(std::move(m)));
    };
    quad("plane", 20, 0);
    quad("blocker", 2, 0.5f);
    scene.quadLights.push_back({Vec3f(-0.5f, -0.5f, 1) * scale, Vec3f(0, 1, 0) * scale, Vec3f(1, 0, 0) * scale, Vec3f(10.f)});
    scene.camera.eye = Vec3f(0, 0, 0.25f) * scale;
    scene.camera.target = Vec3f(0.f);
    scene.camera.up = {0, 1, 0};
    scene.camera.fovYDegrees = 30;
    scene.film = {32, 32, 4};
    scene.settings.shadowRays = 16;
    scene.updateWorld();
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult frame = renderer.render(0);
    const FrameEngineFor frameEngine(scene, renderer.settings());
    CountingAccelerator counting(*frameEngine.engine, false);
    uint64_t pixelsWithBlocked = 0;
    const Image traced = renderWith(scene, counting, renderer.settings(), options.seed, 0, &pixelsWithBlocked);
    uint64_t litPixels = 0, rendererLit = 0;
    for (size_t i = 0; i < traced.pixels.size(); ++i) {
      litPixels += maxComponent(traced.pixels[i]) > 0;
      rendererLit += maxComponent(frame.image.pixels[i]) > 0;
    }
    const uint64_t leaks = counting.calls() - counting.blocked();
    r.counts.rays = counting.calls();
    r.counts.occludedMisses = leaks;
    r.nanPixels = frame.stats.nanPixels;
    r.details["shadow_rays"] = counting.calls();
    r.details["shadow_rays_leaked"] = leaks;
    r.details["lit_pixels"] = litPixels;
    r.details["renderer_lit_pixels"] = rendererLit;
    r.details["pixels"] = traced.pixels.size();
    if (leaks > 0 || rendererLit > 0)
      r.fail(fmt::format("{} of {} shadow rays passed the blocker; {} lit pixels ({} in razor::Renderer)", leaks,
                         counting.calls(), litPixels, rendererLit));
  } catch (const std::exception& e) {
    r.crashed(e);
  }
  return r;
}

CaseResult caseNanInfGeometry() {
  CaseResult r;
  r.name = "nan_inf_geometry";
  r.description = "a NaN or overflowing vertex in an OBJ is refused by the loader; a node whose transform overflows "
                  "(scale 1e30 under scale 1e30) builds, renders without a NaN pixel or a change to the rest of the "
                  "image, and is reported by geometryWarnings()";
  // The loader.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() / fmt::format("razor-verify-{}", ::getpid());
  std::filesystem::create_directories(dir);
  int refused = 0;
  const char* objs[] = {"v nan 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "v 1e39 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
                        "v inf 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", "v 0 0 0\nv 1 0 -nan\nv 0 1 0\nf 1 2 3\n"};
  for (size_t k = 0; k < std::size(objs); ++k) {
    const std::string path = (dir / fmt::format("bad{}.obj", k)).string();
    std::ofstream(path) << objs[k];
    try {
      readObj(path, SubdivisionScheme::Bilinear, "bad");
    } catch (const Error& e) {
      if (std::string(e.what()).find(path) != std::string::npos) ++refused;
    } catch (const std::exception&) {
      ++r.crashes;
    }
  }
  std::filesystem::remove_all(dir);
  r.details["bad_objs"] = std::size(objs);
  r.details["bad_objs_refused_with_path"] = refused;
  if (refused != int(std::size(objs))) r.fail("the OBJ reader accepted a non-finite vertex (or its message lacks the path)");
  // The same through the scene file: nested scales of 1e30 are each finite, so the loader takes
  // them; the warning must then come from geometryWarnings().
  try {
    const std::filesystem::path sceneDir = std::filesystem::temp_directory_path() / fmt::format("razor-verify-scene-{}", ::getpid());
    std::filesystem::create_directories(sceneDir);
    std::ofstream(sceneDir / "box.obj") << "v -1 -1 -1\nv 1 -1 -1\nv 1 1 -1\nv -1 1 -1\nf 1 2 3 4\n";
    std::ofstream(sceneDir / "scene.json")
        << R"({"materials": {"m": {"type": "diffuse"}}, "nodes": [{"name": "a", "transform": {"scale": 1e30}, )"
        << R"("children": [{"name": "b", "transform": {"scale": 1e30}, "mesh": {"file": "box.obj", "material": "m"}}]}]})";
    try {
      const Scene loaded = loadSceneFile((sceneDir / "scene.json").string());
      const std::vector<std::string> warnings = geometryWarnings(loaded);
      r.details["scene_file_overflow"] = warnings.empty() ? "loaded, no warning" : "loaded, warned";
      if (warnings.empty()) r.fail("a scene file with scale 1e30 under 1e30 loaded without a geometry warning");
    } catch (const Error& e) {
      r.details["scene_file_overflow"] = std::string("refused: ") + e.what();
    }
    std::filesystem::remove_all(sceneDir);
  } catch (const std::exception& e) {
    r.crashed(e, "the scene file check");
  }
  // The overflowing transform.
  try {
    Scene clean = litSphereScene(1, 24);
    Scene scene = litSphereScene(1, 24);
    const int big = scene.addNode(Scene::kRoot, "scale_1e30", Transform::scale(Vec3f(1e30f)));
    const int bigger = scene.addNode(big, "scale_1e30_again", Transform::scale(Vec3f(1e30f)));
    scene.addNode(bigger, "overflowing_box", Transform::translate({0.5f, 0, 0}), scene.addMesh(boxMesh({-1, -1, -1}, {1, 1, 1})));
    scene.updateWorld();
    const std::vector<std::string> warnings = geometryWarnings(scene);
    r.details["warnings"] = warnings;
    if (warnings.empty()) r.fail("geometryWarnings() did not report the overflowing node");
    if (!geometryWarnings(clean).empty()) r.fail("geometryWarnings() warned about a clean scene");
    RenderOptions options;
    options.threads = 2;
    const FrameResult a = Renderer(clean, options).render(0);
    FrameResult b;
    watchdog(120, "rendering a scene with an overflowing transform", [&] { b = Renderer(scene, options).render(0); });
    r.nanPixels = b.stats.nanPixels;
    uint64_t changed = 0;
    for (size_t i = 0; i < a.image.pixels.size(); ++i)
      if (a.image.pixels[i] != b.image.pixels[i]) ++changed;
    r.details["pixels_changed_by_the_overflowing_node"] = changed;
    r.details["pixels"] = a.image.pixels.size();
    if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels (zeroed by the renderer)", r.nanPixels));
    if (changed > 0) r.fail(fmt::format("the overflowing node changed {} pixels of the rest of the image", changed));
  } catch (const std::exception& e) {
    r.crashed(e);
  }
  return r;
}

CaseResult caseTemporalStability() {
  CaseResult r;
  r.name = "temporal_stability";
  constexpr float kDolly = 0.02f;
  r.description = "a displaced sphere; the camera dollies 2% closer between frames 0 and 1: the per-pixel change "
                  "between the frames (motion and level of detail), and the change the level of detail alone makes "
                  "(frame 1 at the micropolygon size frame 0's distance asks for against its own, same samples), bounded";
  try {
    Scene scene = litSphereScene(1, 32);
    Material& m = scene.materials[0];
    m.displacement.kind = Displacement::Kind::Waves;
    m.displacement.amplitude = 0.08f;
    m.displacement.frequency = 1.5f;
    scene.settings.background = Vec3f(0.f);
    scene.settings.micropolygonPixels = 2;
    scene.film = {96, 96, 4};
    scene.frameCount = 2;
    CameraKey k0{0, scene.camera}, k1{1, scene.camera};
    k1.camera.eye = scene.camera.eye * (1 - kDolly);  // a dolly toward the sphere
    scene.cameraKeys = {k0, k1};
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult f0 = renderer.render(0);
    const FrameResult f1 = renderer.render(1);
    // Frame 0 saw every point 1 / (1 - dolly) times as far: micropolygons that much larger.
    RenderOptions coarser = options;
    coarser.micropolygonPixels = scene.settings.micropolygonPixels / (1 - kDolly);
    Renderer frame0Lod(scene, coarser);
    const FrameResult f1AtFrame0Lod = frame0Lod.render(1);
    auto compare = [](const Image& a, const Image& b, const char* prefix, nlohmann::json& out) {
      double sum = 0, mean = 0, worst = 0;
      uint64_t over1 = 0, over10 = 0;
      for (size_t i = 0; i < a.pixels.size(); ++i) {
        const double va = (a.pixels[i].x + a.pixels[i].y + a.pixels[i].z) / 3, vb = (b.pixels[i].x + b.pixels[i].y + b.pixels[i].z) / 3;
        mean += va;
        sum += std::abs(va - vb);
        worst = std::max(worst, std::abs(va - vb));
      }
      mean /= double(a.pixels.size());
      for (size_t i = 0; i < a.pixels.size(); ++i) {
        const double d = std::abs((a.pixels[i].x + a.pixels[i].y + a.pixels[i].z - b.pixels[i].x - b.pixels[i].y - b.pixels[i].z) / 3);
        if (d > 0.01 * mean) ++over1;
        if (d > 0.10 * mean) ++over10;
      }
      const double relative = mean > 0 ? sum / double(a.pixels.size()) / mean : 0;
      out[std::string(prefix) + "_mean_abs_change_relative_to_mean"] = relative;
      out[std::string(prefix) + "_max_abs_change_relative_to_mean"] = mean > 0 ? worst / mean : 0;
      out[std::string(prefix) + "_pixels_changed_over_1pct_of_mean"] = over1;
      out[std::string(prefix) + "_pixels_changed_over_10pct_of_mean"] = over10;
      return relative;
    };
    compare(f0.image, f1.image, "consecutive_frames", r.details);  // measured: motion and level of detail
    const double popping = compare(f1AtFrame0Lod.image, f1.image, "lod_popping", r.details);
    r.details["micropolygons_frame1"] = f1.stats.engine.micropolygons;
    r.details["micropolygons_frame1_at_frame0_lod"] = f1AtFrame0Lod.stats.engine.micropolygons;
    r.details["pixels"] = f1.image.pixels.size();
    r.nanPixels = f0.stats.nanPixels + f1.stats.nanPixels + f1AtFrame0Lod.stats.nanPixels;
    // Bound: measured values with margin (a regression bound, not a perceptual threshold).
    constexpr double kPoppingBound = 0.01;
    r.details["lod_popping_bound"] = kPoppingBound;
    if (popping > kPoppingBound) r.fail(fmt::format("LOD popping {:.4f} of the mean exceeds {}", popping, kPoppingBound));
    if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels", r.nanPixels));
  } catch (const std::exception& e) {
    r.crashed(e);
  }
  return r;
}

}  // namespace razor::verify
