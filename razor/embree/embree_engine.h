// The comparison tracer's visibility engine (issue 6): Embree 3 in place of Razor's kD-tree and
// multiresolution grids, behind the same FrameEngine interface, so the camera, sampling, lights,
// BRDFs and effects are Razor's own code and a comparison measures only the architecture.
//
// Geometry two ways (EmbreeGeometry):
//  - Tessellated: every base patch tessellated uniformly at the rate primary rays need (Razor's
//    own GridStore tessellation, FrameContext::edgeTarget, watertight), each grid one primitive
//    of an RTC_GEOMETRY_TYPE_GRID: Embree's own form for pre-tessellated patches, which stores no
//    index per quad and builds its BVH over 3x3-vertex sub-grids (about a third of the memory of
//    one quad primitive per cell, measured in reserveMemory's constant). Embree splits a cell
//    along (x+1, y)-(x, y+1); each grid's rows are stored bottom row first, so that diagonal is
//    the grid's own 00-11 and Embree and the tests' oracle (razor/testing/uniform_grid_engine.h)
//    intersect the very same triangles.
//  - Subdivision: each Catmull-Clark mesh instance is an RTC_GEOMETRY_TYPE_SUBDIVISION in world
//    space (creases, corners, holes, boundary mode from the mesh's tags; face-varying uvs), its
//    edge levels from camera distance (cage edge length over the edge target near it, rounded up
//    to a power of two like Razor's rates); procedural displacement through Embree's
//    displacement function. Bilinear meshes are pre-tessellated as above.
//
// Dynamic scenes (EmbreeUpdate): Rebuild makes a new scene and BVH every frame from the animated
// scene graph at the frame's rates (RTC_SCENE_FLAG_DYNAMIC, build quality from the settings);
// Refit keeps the first frame's topology (tessellation rates, edge levels) and only moves the
// vertices (RTC_BUILD_QUALITY_REFIT), so its rates go stale as the camera moves. Either way the
// time is the frame's build time. RTC_SCENE_FLAG_ROBUST (watertight traversal and triangle tests)
// is on by default: rays leave Razor's grids through shared edges, where Embree's fast test may
// let them through.
#pragma once

#include <embree3/rtcore.h>

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "razor/accel/frame_engine.h"
#include "razor/geometry/grid.h"
#include "razor/geometry/planar.h"
#include "razor/geometry/scene_patches.h"

namespace razor {

class CatmullClarkMesh;

enum class EmbreeGeometry { Tessellated, Subdivision };
enum class EmbreeUpdate { Rebuild, Refit };

// How intersectPacket traces a packet (up to 16 rays, e.g. a 4x4 block of camera rays).
enum class EmbreePackets {
  Off,       // one rtcIntersect1 per ray (Accelerator's loop)
  // rtcIntersect16, incoherent: Embree's hybrid walk, packets that thin out go on ray by ray.
  // The hits equal rtcIntersect1's bit for bit (tested), as Accelerator::intersectPacket asks.
  Hybrid,
  // rtcIntersect16, coherent: the whole packet walks one frustum (faster on camera rays). Embree's
  // packet kernels round differently: t, u and v may differ from rtcIntersect1's by a few ulps
  // (the same primitive is hit), so images differ in the last bits from single rays.
  Coherent,
};

struct EmbreeSettings {
  EmbreeGeometry geometry = EmbreeGeometry::Tessellated;
  EmbreeUpdate update = EmbreeUpdate::Rebuild;
  RTCBuildQuality quality = RTC_BUILD_QUALITY_LOW;  // what Embree advises for per-frame rebuilds
  bool robust = true;
  bool compact = false;  // RTC_SCENE_FLAG_COMPACT (less memory, slower rays)
  EmbreePackets packets = EmbreePackets::Off;  // Hybrid where the variant traces ray packets
};

// The instruction set Embree dispatches its kernels to on this machine ("avx512", "avx2", "avx",
// "sse4.2" or "sse2"): the widest of its compiled ISAs that the CPU has, which Embree's native
// packet widths (RTC_DEVICE_PROPERTY_NATIVE_RAY16/8/4_SUPPORTED) report; for comparisons at one
// instruction set (issue 16), beside Razor's compile-time config::simdLevel().
const char* embreeIsa();

class EmbreeEngine final : public FrameEngine {
 public:
  explicit EmbreeEngine(const EmbreeSettings& settings = {});
  ~EmbreeEngine() override;
  EmbreeEngine(const EmbreeEngine&) = delete;
  EmbreeEngine& operator=(const EmbreeEngine&) = delete;

  void beginFrame(const Scene& scene, const FrameContext& context) override;
  void endFrame(EngineStats* stats) override;
  size_t memoryBytes() const override;
  const char* name() const override;
  bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const override;
  bool occluded(const Ray& ray, const RayDifferential& diff) const override;
  void intersectPacket(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                       bool* found) const override;
  // Shadow and AO rays as the integrator groups them (two neighbouring points' rays to the
  // same strata of one light, or to the sky, per 8 rays): rtcOccluded8, Embree's hybrid walk
  // (packets that thin out go on ray by ray), whose answers equal rtcOccluded1's (tested). Measured
  // on those groups (courtyard --size 8, 256x256, balanced, frame 0, 1 thread, AVX2, two runs each):
  // trace 0.44-0.47 s against rtcOccluded1's 0.56-0.57 s; coherent rtcOccluded8 0.65-0.71 s (AO
  // rays spread over the hemisphere do not share a frustum). With packets Off: rtcOccluded1 each.
  void occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const override;

  // Every primitive hit along the ray (a context filter that records and rejects each hit);
  // needs FrameContext::enumerateCrossings at beginFrame.
  bool crossings(const Ray& ray, const RayDifferential& diff, std::vector<SurfaceCrossing>* out) const override;

  // For benchmarks and tests: the committed Embree scene of the frame, the tessellation behind
  // its grid geometry (each grid's rows bottom first: gridVertex), and what the last beginFrame did.
  RTCScene rtcScene() const { return scene_; }
  const GridStore& grids() const { return store_; }
  struct BuildStats {
    uint64_t basePatches = 0, grids = 0, quads = 0, vertices = 0;
    uint64_t subdivisionFaces = 0, subdivisionMicropolygons = 0;  // estimated from edge levels
    double secondsTessellate = 0, secondsCommit = 0;
    bool refitted = false;
  };
  const BuildStats& buildStats() const { return stats_; }
  // Turns an Embree hit (geometry, primitive, u, v, t, Ng) into what shading needs.
  SurfaceHit surfaceHit(const RTCRayHit& rh) const;

 private:
  struct SubdivisionGeometry;
  void tessellate(const Scene& scene, const FrameContext& context, bool keepRates);
  void reserveMemory(const GridLayoutSize& size);
  void buildSubdivision(const Scene& scene, const FrameContext& context, bool update);
  void check(const char* what) const;
  // The triangle of grid `g` that Embree's (u, v) on it lies in (u, v over the whole grid): its
  // vertex indices in the store, in the grid's winding order ((00,10,11) or (00,11,01)), the
  // hit's weights on them, and its number among the frame's triangles.
  void gridTriangle(uint32_t g, float u, float v, uint32_t idx[3], float w[3], uint64_t* triangle) const;
  struct CrossingContext;
  static void recordCrossings(const RTCFilterFunctionNArguments* args);

  EmbreeSettings settings_;
  RTCDevice device_ = nullptr;
  RTCScene scene_ = nullptr;
  RTCGeometry grids_ = nullptr;
  unsigned gridsId_ = RTC_INVALID_GEOMETRY_ID;
  // What Embree's device holds (its memory monitor), the most it held this frame, and the most
  // it may hold: an allocation beyond the limit cancels Embree's build with an out-of-memory
  // error rather than letting the kernel kill the process.
  struct DeviceMemory {
    std::atomic<int64_t> bytes{0}, peak{0};
    std::atomic<int64_t> limit{0};  // 0: none
  };
  DeviceMemory deviceMemory_;
  std::string lastError_;  // the device's last error message

  // The pre-tessellated geometry: grids of Razor's tessellation (rows bottom first), each one
  // Embree grid primitive.
  GridStore store_;
  std::vector<RTCGrid> rtcGrids_;
  std::vector<uint64_t> firstCell_;  // per grid, and the total at the end
  std::vector<ScenePatch> refs_;   // geometry/scene_patches.h
  std::vector<PatchRates> rates_;  // per ref (kept for refits)
  std::vector<uint32_t> firstGrid_;
  CatmullClarkCache catmullClark_;

  std::vector<std::unique_ptr<SubdivisionGeometry>> subdivision_;  // per geometry id, or null
  BuildStats stats_;
  bool built_ = false;
  bool enumerable_ = false;  // the scene invokes context filters (FrameContext::enumerateCrossings)
  size_t sceneSignature_ = 0;  // base patches and meshes: a refit needs the same topology
};

std::unique_ptr<FrameEngine> makeEmbreeFrameEngine(const EmbreeSettings& settings);

}  // namespace razor
