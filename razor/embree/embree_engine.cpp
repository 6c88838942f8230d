#include "razor/embree/embree_engine.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>

#include "razor/core/error.h"
#include "razor/core/stats.h"
#include "razor/geometry/catmull_clark.h"

namespace razor {

static_assert(sizeof(Vec3f) == 12 && sizeof(Vec2f) == 8, "Embree buffers share Razor's vectors");

namespace {

// The inverse of an affine transform (for displacement, which Razor evaluates in object space).
Transform inverseOf(const Transform& t) {
  const auto& a = t.m;
  const float det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                    a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                    a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  Transform r;
  if (det == 0) return r;
  const float s = 1 / det;
  r.m[0][0] = (a[1][1] * a[2][2] - a[1][2] * a[2][1]) * s;
  r.m[0][1] = (a[0][2] * a[2][1] - a[0][1] * a[2][2]) * s;
  r.m[0][2] = (a[0][1] * a[1][2] - a[0][2] * a[1][1]) * s;
  r.m[1][0] = (a[1][2] * a[2][0] - a[1][0] * a[2][2]) * s;
  r.m[1][1] = (a[0][0] * a[2][2] - a[0][2] * a[2][0]) * s;
  r.m[1][2] = (a[0][2] * a[1][0] - a[0][0] * a[1][2]) * s;
  r.m[2][0] = (a[1][0] * a[2][1] - a[1][1] * a[2][0]) * s;
  r.m[2][1] = (a[0][1] * a[2][0] - a[0][0] * a[2][1]) * s;
  r.m[2][2] = (a[0][0] * a[1][1] - a[0][1] * a[1][0]) * s;
  for (int i = 0; i < 3; ++i)
    r.m[i][3] = -(r.m[i][0] * a[0][3] + r.m[i][1] * a[1][3] + r.m[i][2] * a[2][3]);
  return r;
}

float uniformScaleOf(const Transform& t) {
  const auto& a = t.m;
  const float det = a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1]) -
                    a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0]) +
                    a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0]);
  return std::cbrt(std::abs(det));
}

int powerOfTwoAtLeast(float x, int limit) {
  int r = 1;
  while (r < limit && float(r) < x) r *= 2;
  return r;
}

void errorCallback(void* user, RTCError code, const char* message) {
  *static_cast<std::string*>(user) = message ? message : "";
}

// Bytes Embree's device holds per grid cell at most while it builds its BVH over the grids: the
// memory monitor's peak was 28.2 (Courtyard --size 16, 512x512, high: 33.9M cells), 24.8 (Forest
// --size 4, 512x512, high: 4.7M) and 32.2 (displacement, 256x256, high: 0.2M); with a margin.
// (One RTC_GEOMETRY_TYPE_QUAD per cell held 117 on the Courtyard, and 20 more of our indices.)
constexpr double kEmbreeBuildBytesPerCell = 36;

// Grid g's vertices (positions, normals, uvs) with its rows in reverse order: Embree's grid
// triangles then are the grid's own (see the header).
void bottomRowFirst(GridStore& store, uint32_t g) {
  const Grid& grid = store.grids[g];
  const uint32_t row = grid.nu + 1;
  for (uint32_t j = 0, k = grid.nv; j < k; ++j, --k) {
    const size_t a = grid.firstVertex + size_t(j) * row, b = grid.firstVertex + size_t(k) * row;
    std::swap_ranges(store.positions.begin() + a, store.positions.begin() + a + row, store.positions.begin() + b);
    std::swap_ranges(store.normals.begin() + a, store.normals.begin() + a + row, store.normals.begin() + b);
    std::swap_ranges(store.uvs.begin() + a, store.uvs.begin() + a + row, store.uvs.begin() + b);
  }
}

template <class Memory>
bool memoryCallback(void* user, ssize_t bytes, bool post) {
  auto& m = *static_cast<Memory*>(user);
  const int64_t limit = m.limit.load(std::memory_order_relaxed);
  if (bytes > 0 && !post && limit > 0 && m.bytes.load(std::memory_order_relaxed) + bytes > limit)
    return false;  // cancelled before the allocation: nothing to count
  const int64_t now = m.bytes.fetch_add(bytes, std::memory_order_relaxed) + bytes;
  int64_t peak = m.peak.load(std::memory_order_relaxed);
  while (now > peak && !m.peak.compare_exchange_weak(peak, now, std::memory_order_relaxed)) {
  }
  return true;
}

}  // namespace

// One Catmull-Clark mesh instance as an Embree subdivision surface, in world space.
struct EmbreeEngine::SubdivisionGeometry {
  RTCGeometry geometry = nullptr;
  int node = -1, mesh = -1, material = 0;
  bool hasUvs = false;
  Transform toWorld, toObject;
  float scale = 1;  // of the node's transform (displacement heights are in object units)
  Displacement displacement;
  std::vector<Vec3f> positions;  // world space, one padding element (Embree reads 16 bytes)
  std::vector<float> levels;     // per face edge
  std::vector<uint32_t> faceCounts, indices, uvIndices;
  std::vector<Vec2f> uvs;        // and one padding element
  std::vector<uint32_t> creaseEdges, cornerVertices, holes;
  std::vector<float> creaseWeights, cornerWeights;
  uint64_t micropolygons = 0;

  ~SubdivisionGeometry() {
    if (geometry) rtcReleaseGeometry(geometry);
  }
  // Procedural displacement along the limit normal, evaluated where Razor evaluates it (object
  // space, patch parameter for uv when the mesh has none).
  static void displace(const RTCDisplacementFunctionNArguments* args) {
    const auto* self = static_cast<const SubdivisionGeometry*>(args->geometryUserPtr);
    for (unsigned i = 0; i < args->N; ++i) {
      Vec3f n(args->Ng_x[i], args->Ng_y[i], args->Ng_z[i]);
      const float len = length(n);
      if (!(len > 0)) continue;
      n = n / len;
      const Vec3f pw(args->P_x[i], args->P_y[i], args->P_z[i]);
      const Vec3f po = self->toObject.point(pw);
      Vec2f uv(args->u[i], args->v[i]);
      if (self->hasUvs) {
        float tc[2] = {uv.x, uv.y};
        rtcInterpolate1(args->geometry, args->primID, args->u[i], args->v[i],
                        RTC_BUFFER_TYPE_VERTEX_ATTRIBUTE, 0, tc, nullptr, nullptr, 2);
        uv = Vec2f(tc[0], tc[1]);
      }
      const float h = displacementHeight(self->displacement, po, uv) * self->scale;
      args->P_x[i] += n.x * h;
      args->P_y[i] += n.y * h;
      args->P_z[i] += n.z * h;
    }
  }
};

const char* embreeIsa() {
  static const char* const isa = [] {
    RTCDevice device = rtcNewDevice("verbose=0");
    if (!device) return "unknown";
    const bool ray16 = rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_NATIVE_RAY16_SUPPORTED) != 0;
    const bool ray8 = rtcGetDeviceProperty(device, RTC_DEVICE_PROPERTY_NATIVE_RAY8_SUPPORTED) != 0;
    rtcReleaseDevice(device);
    // 16 lanes natively: AVX-512; 8: AVX or AVX2 (Embree's AVX2 kernels need FMA and BMI2 too);
    // else the SSE kernels.
    if (ray16) return "avx512";
    if (ray8)
      return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") && __builtin_cpu_supports("bmi2") ? "avx2"
                                                                                                              : "avx";
    return __builtin_cpu_supports("sse4.2") ? "sse4.2" : "sse2";
  }();
  return isa;
}

EmbreeEngine::EmbreeEngine(const EmbreeSettings& settings) : settings_(settings) {
  device_ = rtcNewDevice("verbose=0");
  if (!device_) throw Error("Embree: cannot create a device (error {})", int(rtcGetDeviceError(nullptr)));
  rtcSetDeviceErrorFunction(device_, errorCallback, &lastError_);
  rtcSetDeviceMemoryMonitorFunction(device_, memoryCallback<DeviceMemory>, &deviceMemory_);
}

EmbreeEngine::~EmbreeEngine() {
  subdivision_.clear();
  if (grids_) rtcReleaseGeometry(grids_);
  if (scene_) rtcReleaseScene(scene_);
  rtcReleaseDevice(device_);
}

void EmbreeEngine::check(const char* what) const {
  const RTCError e = rtcGetDeviceError(device_);
  if (e != RTC_ERROR_NONE)
    throw Error("Embree failed in {} (error {}: {})", what, int(e), lastError_);
}

const char* EmbreeEngine::name() const {
  return settings_.geometry == EmbreeGeometry::Subdivision ? "embree_subdivision" : "embree_tessellated";
}

size_t EmbreeEngine::memoryBytes() const {
  // Embree's own allocations (BVH, its subdivision caches) plus the shared buffers we hold.
  size_t bytes = size_t(std::max<int64_t>(0, deviceMemory_.bytes.load()));
  bytes += store_.positions.capacity() * sizeof(Vec3f) + store_.normals.capacity() * sizeof(Vec3f) +
           store_.uvs.capacity() * sizeof(Vec2f) + store_.grids.capacity() * sizeof(Grid);
  bytes += rtcGrids_.capacity() * sizeof(RTCGrid) + firstCell_.capacity() * sizeof(uint64_t);
  for (const auto& s : subdivision_)
    if (s) bytes += s->positions.capacity() * sizeof(Vec3f) + s->levels.capacity() * sizeof(float) +
                    (s->indices.capacity() + s->faceCounts.capacity() + s->uvIndices.capacity()) * 4;
  return bytes;
}

// Beginning of a frame: tessellate (or re-evaluate at the kept rates), then build or refit.
void EmbreeEngine::beginFrame(const Scene& scene, const FrameContext& context) {
  Stopwatch clock;
  size_t signature = scene.nodes.size() * 1000003u + scene.meshes.size();
  for (const Mesh& m : scene.meshes) signature = signature * 31 + m.faceVertexIndices.size();
  const bool refit = settings_.update == EmbreeUpdate::Refit && built_ && signature == sceneSignature_;
  sceneSignature_ = signature;
  stats_ = {};
  stats_.refitted = refit;

  if (!refit) {
    subdivision_.clear();
    if (grids_) rtcReleaseGeometry(grids_);
    grids_ = nullptr;
    gridsId_ = RTC_INVALID_GEOMETRY_ID;
    if (scene_) rtcReleaseScene(scene_);
    scene_ = rtcNewScene(device_);
    int flags = RTC_SCENE_FLAG_DYNAMIC;
    if (settings_.robust) flags |= RTC_SCENE_FLAG_ROBUST;
    if (settings_.compact) flags |= RTC_SCENE_FLAG_COMPACT;
    enumerable_ = context.enumerateCrossings;
    if (enumerable_) flags |= RTC_SCENE_FLAG_CONTEXT_FILTER_FUNCTION;
    rtcSetSceneFlags(scene_, RTCSceneFlags(flags));
    rtcSetSceneBuildQuality(scene_, settings_.update == EmbreeUpdate::Refit ? RTC_BUILD_QUALITY_LOW : settings_.quality);
  }

  tessellate(scene, context, refit);
  if (!rtcGrids_.empty()) {
    if (!refit) {
      grids_ = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_GRID);
      rtcSetSharedGeometryBuffer(grids_, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, store_.positions.data(), 0,
                                 sizeof(Vec3f), store_.positions.size() - 1);
      rtcSetSharedGeometryBuffer(grids_, RTC_BUFFER_TYPE_GRID, 0, RTC_FORMAT_GRID, rtcGrids_.data(), 0, sizeof(RTCGrid),
                                 rtcGrids_.size());
      rtcSetGeometryBuildQuality(grids_, settings_.update == EmbreeUpdate::Refit ? RTC_BUILD_QUALITY_REFIT
                                                                                 : settings_.quality);
      rtcCommitGeometry(grids_);
      gridsId_ = rtcAttachGeometry(scene_, grids_);
    } else {
      rtcUpdateGeometryBuffer(grids_, RTC_BUFFER_TYPE_VERTEX, 0);
      rtcCommitGeometry(grids_);
    }
  }
  buildSubdivision(scene, context, refit);
  check("building the frame's geometry");
  stats_.secondsTessellate = clock.seconds();

  Stopwatch commit;
  rtcCommitScene(scene_);
  check("rtcCommitScene");
  stats_.secondsCommit = commit.seconds();
  built_ = true;
}

// The pre-tessellated part: Razor's own uniform tessellation at the camera's rate (the walk the
// tests' oracle makes, razor/testing/uniform_grid_engine.cpp), then one Embree grid per grid.
void EmbreeEngine::tessellate(const Scene& scene, const FrameContext& context, bool keepRates) {
  const bool subdivision = settings_.geometry == EmbreeGeometry::Subdivision;
  // With Embree's subdivision surfaces the Catmull-Clark meshes are Embree's (not tessellated here).
  const std::vector<const CatmullClarkMesh*> surfaces =
      subdivision ? std::vector<const CatmullClarkMesh*>(scene.meshes.size(), nullptr) : catmullClark_.surfaces(scene);
  if (!keepRates) {
    // The Catmull-Clark meshes left out are Embree subdivision surfaces instead.
    refs_ = scenePatches(scene, surfaces, [&](int mesh) {
      return subdivision && scene.meshes[mesh].scheme == SubdivisionScheme::CatmullClark;
    });
    rates_.assign(refs_.size(), PatchRates{});
    tbb::parallel_for(size_t(0), refs_.size(), [&](size_t i) {
      rates_[i] = uniformRates(scene, refs_[i], context.edgeTarget, context.displacement);
    });
    reserveMemory(gridLayoutSize(rates_));
    firstGrid_ = layoutGrids(rates_, &store_, /*gridBvhs=*/false);
    firstCell_.assign(store_.grids.size() + 1, 0);
    rtcGrids_.resize(store_.grids.size());
    for (size_t g = 0; g < store_.grids.size(); ++g) {
      const Grid& grid = store_.grids[g];
      firstCell_[g + 1] = firstCell_[g] + uint64_t(grid.nu) * grid.nv;
      rtcGrids_[g] = {grid.firstVertex, uint32_t(grid.nu + 1), uint16_t(grid.nu + 1), uint16_t(grid.nv + 1)};
    }
    store_.positions.resize(store_.positions.size() + 1);  // one padding element: Embree reads 16 bytes per vertex
  }

  tbb::parallel_for(size_t(0), refs_.size(), [&](size_t i) {
    tessellateUniformPatch(scene, refs_[i], rates_[i], firstGrid_[i], context.displacement, &store_);
    for (uint32_t g = firstGrid_[i]; g < firstGrid_[i + 1]; ++g) bottomRowFirst(store_, g);
  });
  stats_.basePatches += refs_.size();
  stats_.grids = store_.grids.size();
  stats_.quads = firstCell_.empty() ? 0 : firstCell_.back();
  stats_.vertices = store_.normals.size();
}

// Before the frame's grids are allocated: they, and Embree's build over them, must fit in the
// memory the machine has, or the frame is refused with what it would need (the kernel would
// otherwise kill the process mid-build). What Embree may take is then its limit.
void EmbreeEngine::reserveMemory(const GridLayoutSize& size) {
  constexpr double kGiB = 1024.0 * 1024 * 1024;
  const double ours = double(size.grids) * (sizeof(Grid) + sizeof(RTCGrid) + sizeof(uint64_t)) +
                      double(size.vertices + 1) * sizeof(Vec3f) + double(size.vertices) * (sizeof(Vec3f) + sizeof(Vec2f));
  const double embree = double(size.cells) * kEmbreeBuildBytesPerCell;
  // What this engine holds from the last frame is reused or freed before the new frame's arrays grow.
  const double held = double(memoryBytes()) - double(std::max<int64_t>(0, deviceMemory_.bytes.load()));
  const double available = double(availableMemoryBytes()) + std::max(0.0, held);
  if (ours + embree > available)
    throw Error("the Embree tracer's tessellation of this frame has {} micropolygon quads ({} vertices): about {:.1f} GiB with "
                "Embree's build over them ({:.1f} GiB of grids, {:.1f} GiB of BVH build), more than the {:.1f} GiB "
                "of memory available; ask for larger micropolygons (--micropolygon-pixels, or a coarser --quality) "
                "or a smaller scene",
                size.cells, size.vertices, (ours + embree) / kGiB, ours / kGiB, embree / kGiB, available / kGiB);
  if (size.vertices + 1 >= std::numeric_limits<uint32_t>::max())  // Embree's (and our grids') vertex ids
    throw Error("the Embree tracer's tessellation of this frame has {} vertices, more than 32-bit vertex "
                "indices address; ask for larger micropolygons (--micropolygon-pixels) or a smaller scene",
                size.vertices);
  deviceMemory_.limit = deviceMemory_.bytes.load() + int64_t(available - ours);
  deviceMemory_.peak = deviceMemory_.bytes.load();
}

// The Catmull-Clark meshes as Embree subdivision surfaces, one per mesh instance.
void EmbreeEngine::buildSubdivision(const Scene& scene, const FrameContext& context, bool update) {
  if (settings_.geometry != EmbreeGeometry::Subdivision) return;
  if (!update) {
    for (uint32_t n = 0; n < scene.nodes.size(); ++n) {
      const int m = scene.nodes[n].mesh;
      if (m < 0 || scene.meshes[m].scheme != SubdivisionScheme::CatmullClark) continue;
      const Mesh& mesh = scene.meshes[m];
      auto s = std::make_unique<SubdivisionGeometry>();
      s->node = int(n);
      s->mesh = m;
      s->material = mesh.material;
      s->faceCounts.assign(mesh.faceVertexCounts.begin(), mesh.faceVertexCounts.end());
      s->indices.assign(mesh.faceVertexIndices.begin(), mesh.faceVertexIndices.end());
      s->hasUvs = !mesh.uvs.empty() && mesh.faceUvIndices.size() == mesh.faceVertexIndices.size();
      int boundary = 2, fvarBoundary = 5;
      for (const MeshTag& t : mesh.tags) {
        auto sharp = [&](size_t i) {
          const float w = t.floats.size() == 1 ? t.floats[0] : (i < t.floats.size() ? t.floats[i] : 0.f);
          return w >= 10 ? std::numeric_limits<float>::infinity() : std::max(0.f, w);  // 10: infinitely sharp
        };
        if (t.name == "crease") {
          for (size_t k = 0; k + 1 < t.ints.size(); k += 2) {
            s->creaseEdges.push_back(uint32_t(t.ints[k]));
            s->creaseEdges.push_back(uint32_t(t.ints[k + 1]));
            s->creaseWeights.push_back(sharp(k / 2));
          }
        } else if (t.name == "corner") {
          for (size_t k = 0; k < t.ints.size(); ++k) {
            s->cornerVertices.push_back(uint32_t(t.ints[k]));
            s->cornerWeights.push_back(sharp(k));
          }
        } else if (t.name == "hole") {
          for (int f : t.ints) s->holes.push_back(uint32_t(f));
        } else if (t.name == "interpolateboundary" && t.ints.size() == 1) {
          boundary = t.ints[0];
        } else if (t.name == "facevaryinginterpolateboundary" && t.ints.size() == 1) {
          fvarBoundary = t.ints[0];
        }
      }
      s->levels.assign(s->indices.size(), 1.f);
      s->positions.resize(mesh.positions.size() + 1);
      RTCGeometry g = rtcNewGeometry(device_, RTC_GEOMETRY_TYPE_SUBDIVISION);
      s->geometry = g;
      rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_FACE, 0, RTC_FORMAT_UINT, s->faceCounts.data(), 0, 4, s->faceCounts.size());
      rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT, s->indices.data(), 0, 4, s->indices.size());
      rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, s->positions.data(), 0, sizeof(Vec3f),
                                 mesh.positions.size());
      rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_LEVEL, 0, RTC_FORMAT_FLOAT, s->levels.data(), 0, 4, s->levels.size());
      if (!s->creaseWeights.empty()) {
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_EDGE_CREASE_INDEX, 0, RTC_FORMAT_UINT2, s->creaseEdges.data(), 0, 8,
                                   s->creaseWeights.size());
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_EDGE_CREASE_WEIGHT, 0, RTC_FORMAT_FLOAT, s->creaseWeights.data(), 0,
                                   4, s->creaseWeights.size());
      }
      if (!s->cornerWeights.empty()) {
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX_CREASE_INDEX, 0, RTC_FORMAT_UINT, s->cornerVertices.data(), 0,
                                   4, s->cornerVertices.size());
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX_CREASE_WEIGHT, 0, RTC_FORMAT_FLOAT, s->cornerWeights.data(),
                                   0, 4, s->cornerWeights.size());
      }
      if (!s->holes.empty())
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_HOLE, 0, RTC_FORMAT_UINT, s->holes.data(), 0, 4, s->holes.size());
      // OpenSubdiv's boundary options as Embree's modes: none, edge and corner, edge only.
      rtcSetGeometrySubdivisionMode(g, 0, boundary == 0   ? RTC_SUBDIVISION_MODE_NO_BOUNDARY
                                          : boundary == 1 ? RTC_SUBDIVISION_MODE_PIN_CORNERS
                                                          : RTC_SUBDIVISION_MODE_SMOOTH_BOUNDARY);
      if (s->hasUvs) {
        s->uvIndices.assign(mesh.faceUvIndices.begin(), mesh.faceUvIndices.end());
        s->uvs = mesh.uvs;
        s->uvs.push_back(Vec2f(0, 0));
        rtcSetGeometryTopologyCount(g, 2);
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 1, RTC_FORMAT_UINT, s->uvIndices.data(), 0, 4, s->uvIndices.size());
        rtcSetGeometryVertexAttributeCount(g, 1);
        rtcSetSharedGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX_ATTRIBUTE, 0, RTC_FORMAT_FLOAT2, s->uvs.data(), 0, sizeof(Vec2f),
                                   mesh.uvs.size());
        rtcSetGeometryVertexAttributeTopology(g, 0, 1);
        // Face-varying boundary: linear none, corners only (+1, +2), boundaries, all.
        rtcSetGeometrySubdivisionMode(g, 1, fvarBoundary == 0   ? RTC_SUBDIVISION_MODE_SMOOTH_BOUNDARY
                                            : fvarBoundary <= 3 ? RTC_SUBDIVISION_MODE_PIN_CORNERS
                                            : fvarBoundary == 4 ? RTC_SUBDIVISION_MODE_PIN_BOUNDARY
                                                                : RTC_SUBDIVISION_MODE_PIN_ALL);
      }
      const Material& material = scene.materials[mesh.material];
      if (context.displacement && material.displacement.kind != Displacement::Kind::None) {
        s->displacement = material.displacement;
        rtcSetGeometryUserData(g, s.get());
        rtcSetGeometryDisplacementFunction(g, &SubdivisionGeometry::displace);
      }
      rtcSetGeometryBuildQuality(g, settings_.update == EmbreeUpdate::Refit ? RTC_BUILD_QUALITY_REFIT : settings_.quality);
      const unsigned id = rtcAttachGeometry(scene_, g);
      if (subdivision_.size() <= id) subdivision_.resize(id + 1);
      subdivision_[id] = std::move(s);
    }
  }
  // Per frame: world-space cage and edge levels from the camera (kept on a refit, whose topology
  // and levels are the first frame's).
  for (auto& sp : subdivision_) {
    if (!sp) continue;
    SubdivisionGeometry& s = *sp;
    const SceneNode& node = scene.nodes[s.node];
    const Mesh& mesh = scene.meshes[s.mesh];
    s.toWorld = node.world;
    s.toObject = inverseOf(node.world);
    s.scale = uniformScaleOf(node.world);
    for (size_t v = 0; v < mesh.positions.size(); ++v) s.positions[v] = node.world.point(mesh.positions[v]);
    if (!update) {
      size_t offset = 0;
      s.micropolygons = 0;
      for (size_t f = 0; f < s.faceCounts.size(); ++f) {
        const uint32_t n = s.faceCounts[f];
        float maxLevel = 1;
        for (uint32_t k = 0; k < n; ++k) {
          const Vec3f a = s.positions[s.indices[offset + k]], b = s.positions[s.indices[offset + (k + 1) % n]];
          Bounds3f box;
          box.extend(a);
          box.extend(b);
          const float target = context.edgeTarget ? context.edgeTarget(box) : 0.f;
          const float want = target > 0 ? length(b - a) / target : 1.f;
          s.levels[offset + k] = float(powerOfTwoAtLeast(want, 256));
          maxLevel = std::max(maxLevel, s.levels[offset + k]);
        }
        // An estimate: a quad face at its largest edge level in both directions (n-gons: n quads
        // at half that level).
        s.micropolygons += n == 4 ? uint64_t(maxLevel * maxLevel) : uint64_t(n * std::max(1.f, maxLevel * maxLevel / 4));
        offset += n;
      }
      rtcUpdateGeometryBuffer(s.geometry, RTC_BUFFER_TYPE_LEVEL, 0);
    }
    rtcUpdateGeometryBuffer(s.geometry, RTC_BUFFER_TYPE_VERTEX, 0);
    rtcCommitGeometry(s.geometry);
    stats_.basePatches += s.faceCounts.size() - s.holes.size();
    stats_.subdivisionFaces += s.faceCounts.size();
    stats_.subdivisionMicropolygons += s.micropolygons;
  }
}

void EmbreeEngine::endFrame(EngineStats* stats) {
  stats->timeTessellate = stats_.secondsTessellate;
  stats->timeKdBuild = stats_.secondsCommit;
  stats->basePatches = stats_.basePatches;
  stats->patchesBuilt = stats_.basePatches;
  stats->grids = stats_.grids;
  stats->micropolygons = stats_.quads + stats_.subdivisionMicropolygons;
  stats->gridVertices = stats_.vertices;
  stats->builtMemoryBytes = memoryBytes();
}

namespace {

// Embree (this build asserts it) takes only finite rays with 0 <= tnear <= tfar; anything else
// misses, as Razor's engines do.
bool validRay(const Ray& ray) {
  return isFinite(ray.origin) && isFinite(ray.direction) && (ray.direction.x != 0 || ray.direction.y != 0 || ray.direction.z != 0) && ray.tMin >= 0 &&
         std::isfinite(ray.tMin) && ray.tMax >= ray.tMin;
}

void toRtcRay(const Ray& ray, RTCRay* r) {
  r->org_x = ray.origin.x;
  r->org_y = ray.origin.y;
  r->org_z = ray.origin.z;
  r->dir_x = ray.direction.x;
  r->dir_y = ray.direction.y;
  r->dir_z = ray.direction.z;
  r->tnear = ray.tMin;
  r->tfar = ray.tMax;
  r->time = 0;
  r->mask = ~0u;
  r->id = 0;
  r->flags = 0;
}

// Lane i of an N-wide ray packet (rtcore_ray.h only reads lanes: rtcGetRayFromRayN).
void copyRayToRayN(const RTCRay& r, RTCRayN* rays, unsigned n, unsigned i) {
  RTCRayN_org_x(rays, n, i) = r.org_x;
  RTCRayN_org_y(rays, n, i) = r.org_y;
  RTCRayN_org_z(rays, n, i) = r.org_z;
  RTCRayN_tnear(rays, n, i) = r.tnear;
  RTCRayN_dir_x(rays, n, i) = r.dir_x;
  RTCRayN_dir_y(rays, n, i) = r.dir_y;
  RTCRayN_dir_z(rays, n, i) = r.dir_z;
  RTCRayN_time(rays, n, i) = r.time;
  RTCRayN_tfar(rays, n, i) = r.tfar;
  RTCRayN_mask(rays, n, i) = r.mask;
  RTCRayN_id(rays, n, i) = r.id;
  RTCRayN_flags(rays, n, i) = r.flags;
}

}  // namespace

bool EmbreeEngine::intersect(const Ray& ray, const RayDifferential&, SurfaceHit* hit) const {
  if (!validRay(ray)) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRayHit rh;
  toRtcRay(ray, &rh.ray);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene_, &context, &rh);
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return false;
  *hit = surfaceHit(rh);
  return true;
}

void EmbreeEngine::intersectPacket(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                                   bool* found) const {
  if (settings_.packets == EmbreePackets::Off) return Accelerator::intersectPacket(rays, diffs, count, hits, found);
  constexpr int kLanes = 16;  // one 4x4 block of camera rays
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  if (settings_.packets == EmbreePackets::Coherent) context.flags = RTC_INTERSECT_CONTEXT_FLAG_COHERENT;
  for (int first = 0; first < count; first += kLanes) {
    const int n = std::min(kLanes, count - first);
    RTCRayHit16 packet;
    RTCRayHitN* lanes = reinterpret_cast<RTCRayHitN*>(&packet);
    alignas(64) int valid[kLanes];  // Embree loads the mask as one aligned vector
    for (int k = 0; k < kLanes; ++k) {
      // Lanes past the rays, and rays Embree does not take, stay off (and miss, as in intersect()).
      RTCRay ray{};
      valid[k] = k < n && validRay(rays[first + k]) ? -1 : 0;
      if (valid[k]) toRtcRay(rays[first + k], &ray);
      copyRayToRayN(ray, RTCRayHitN_RayN(lanes, kLanes), kLanes, k);
      RTCHitN_geomID(RTCRayHitN_HitN(lanes, kLanes), kLanes, k) = RTC_INVALID_GEOMETRY_ID;
      RTCHitN_instID(RTCRayHitN_HitN(lanes, kLanes), kLanes, k, 0) = RTC_INVALID_GEOMETRY_ID;
    }
    rtcIntersect16(valid, scene_, &context, &packet);
    for (int k = 0; k < n; ++k) {
      const RTCRayHit rh = rtcGetRayHitFromRayHitN(lanes, kLanes, k);
      found[first + k] = rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
      if (found[first + k]) hits[first + k] = surfaceHit(rh);
    }
  }
}

bool EmbreeEngine::occluded(const Ray& ray, const RayDifferential&) const {
  if (!validRay(ray)) return false;
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);
  RTCRay r;
  toRtcRay(ray, &r);
  rtcOccluded1(scene_, &context, &r);
  return r.tfar < 0;  // Embree sets tfar to -inf on a hit
}

void EmbreeEngine::occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const {
  if (settings_.packets == EmbreePackets::Off) return Accelerator::occludedPacket(rays, diffs, count, blocked);
  constexpr int kLanes = 8;  // the integrator's packets: two neighbouring points' rays to one light
  RTCIntersectContext context;
  rtcInitIntersectContext(&context);  // hybrid, also where camera packets are coherent (see the header)
  for (int first = 0; first < count; first += kLanes) {
    const int n = std::min(kLanes, count - first);
    RTCRay8 packet;
    RTCRayN* lanes = reinterpret_cast<RTCRayN*>(&packet);
    alignas(32) int valid[kLanes];
    for (int k = 0; k < kLanes; ++k) {
      RTCRay ray{};
      valid[k] = k < n && validRay(rays[first + k]) ? -1 : 0;
      if (valid[k]) toRtcRay(rays[first + k], &ray);
      copyRayToRayN(ray, lanes, kLanes, k);
    }
    rtcOccluded8(valid, scene_, &context, &packet);
    for (int k = 0; k < n; ++k) blocked[first + k] = valid[k] && RTCRayN_tfar(lanes, kLanes, k) < 0;
  }
}

void EmbreeEngine::gridTriangle(uint32_t g, float u, float v, uint32_t idx[3], float w[3], uint64_t* triangle) const {
  const Grid& grid = store_.grids[g];
  // Embree's cell (x, y) and the hit's place in it; stored bottom row first, Embree's row y is
  // the grid's row nv - y, so the cell is the grid's (x, nv - 1 - y) and Embree's corners (x, y),
  // (x + 1, y), (x + 1, y + 1), (x, y + 1) are its 01, 11, 10, 00.
  const float fu = std::clamp(u, 0.f, 1.f) * grid.nu, fv = std::clamp(v, 0.f, 1.f) * grid.nv;
  const uint32_t x = std::min(uint32_t(fu), grid.nu - 1u), y = std::min(uint32_t(fv), grid.nv - 1u);
  const float a = std::clamp(fu - float(x), 0.f, 1.f), b = std::clamp(fv - float(y), 0.f, 1.f);
  const uint32_t row = grid.nu + 1, c01 = grid.firstVertex + y * row + x, c11 = c01 + 1, c00 = c01 + row,
                 c10 = c00 + 1;
  const uint64_t cell = firstCell_[g] + uint64_t(grid.nv - 1 - y) * grid.nu + x;
  if (a + b <= 1) {  // Embree's first triangle (x,y), (x+1,y), (x,y+1): the grid's (00, 11, 01)
    idx[0] = c00, idx[1] = c11, idx[2] = c01;
    w[0] = b, w[1] = a, w[2] = 1 - a - b;
    *triangle = 2 * cell + 1;
  } else {  // the second, (x+1,y+1), (x,y+1), (x+1,y): the grid's (00, 10, 11)
    idx[0] = c00, idx[1] = c10, idx[2] = c11;
    w[0] = 1 - a, w[1] = a + b - 1, w[2] = 1 - b;
    *triangle = 2 * cell;
  }
}

// Embree hands the context it was given back to the filter: the record rides behind it.
struct EmbreeEngine::CrossingContext {
  RTCIntersectContext base;
  const EmbreeEngine* engine;
  std::vector<SurfaceCrossing>* out;
};

void EmbreeEngine::recordCrossings(const RTCFilterFunctionNArguments* args) {
  const auto* c = reinterpret_cast<const CrossingContext*>(args->context);
  const EmbreeEngine& e = *c->engine;
  for (unsigned i = 0; i < args->N; ++i) {
    if (args->valid[i] == 0) continue;
    SurfaceCrossing x;
    x.t = RTCRayN_tfar(args->ray, args->N, i);
    x.normal = Vec3f(RTCHitN_Ng_x(args->hit, args->N, i), RTCHitN_Ng_y(args->hit, args->N, i),
                     RTCHitN_Ng_z(args->hit, args->N, i));
    const unsigned geometry = RTCHitN_geomID(args->hit, args->N, i), primitive = RTCHitN_primID(args->hit, args->N, i);
    x.surface = geometry;
    x.element = primitive;
    if (geometry == e.gridsId_) {
      uint32_t idx[3];
      float w[3];
      uint64_t triangle;
      e.gridTriangle(primitive, RTCHitN_u(args->hit, args->N, i), RTCHitN_v(args->hit, args->N, i), idx, w, &triangle);
      x.element = triangle;
      x.hasVertices = true;
      for (int k = 0; k < 3; ++k) x.vertex[k] = e.store_.positions[idx[k]];
      // The grid's winding (Embree's normal is its own cell order's, rows reversed).
      x.normal = cross(x.vertex[1] - x.vertex[0], x.vertex[2] - x.vertex[0]);
    }
    // Embree tests in world space: the origin's and the hit point's coordinates bound its rounding.
    const Vec3f origin(RTCRayN_org_x(args->ray, args->N, i), RTCRayN_org_y(args->ray, args->N, i),
                       RTCRayN_org_z(args->ray, args->N, i));
    const Vec3f direction(RTCRayN_dir_x(args->ray, args->N, i), RTCRayN_dir_y(args->ray, args->N, i),
                          RTCRayN_dir_z(args->ray, args->N, i));
    x.coordinateScale = maxComponent(max(abs(origin), abs(origin + direction * x.t)));
    c->out->push_back(x);
    args->valid[i] = 0;  // rejected: Embree goes on to the next candidate
  }
}

bool EmbreeEngine::crossings(const Ray& ray, const RayDifferential&, std::vector<SurfaceCrossing>* out) const {
  out->clear();
  if (!enumerable_) throw Error("Embree engine: crossings() needs FrameContext::enumerateCrossings at beginFrame");
  if (!validRay(ray)) return true;
  CrossingContext context;
  rtcInitIntersectContext(&context.base);
  context.base.filter = &EmbreeEngine::recordCrossings;
  context.engine = this;
  context.out = out;
  RTCRayHit rh;
  toRtcRay(ray, &rh.ray);
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(scene_, &context.base, &rh);
  return true;
}

SurfaceHit EmbreeEngine::surfaceHit(const RTCRayHit& rh) const {
  SurfaceHit s;
  s.t = rh.ray.tfar;
  if (rh.hit.geomID == gridsId_) {
    uint32_t idx[3];
    float w[3];
    uint64_t triangle;
    gridTriangle(rh.hit.primID, rh.hit.u, rh.hit.v, idx, w, &triangle);
    const Grid& grid = store_.grids[rh.hit.primID];
    const Vec3f* P = store_.positions.data();
    const Vec3f* N = store_.normals.data();
    const Vec2f* T = store_.uvs.data();
    const Vec3f p0 = P[idx[0]], p1 = P[idx[1]], p2 = P[idx[2]];
    s.position = p0 * w[0] + p1 * w[1] + p2 * w[2];
    // Error of the barycentric interpolation (pbrt-v4, 6.8.5), and at least what Embree's own
    // tests need: their t carries an error relative to the coordinates' magnitude in every
    // direction (a plane at y = 0 has no error in y by pbrt's bound, yet Embree's test of a ray
    // leaving it may find it again at t ~ 0), so the bound is also isotropic, relative to scale.
    s.positionError = max((abs(p0 * w[0]) + abs(p1 * w[1]) + abs(p2 * w[2])) * gamma(7),
                          Vec3f(maxComponent(max(max(abs(p0), abs(p1)), abs(p2))) * gamma(16)));
    const Vec3f ng = cross(p1 - p0, p2 - p0);
    const float len = length(ng);
    s.geometricNormal = len > 0 ? ng / len : Vec3f(0, 0, 1);
    const Vec3f ns = N[idx[0]] * w[0] + N[idx[1]] * w[1] + N[idx[2]] * w[2];
    const float lns = length(ns);
    s.shadingNormal = lns > 0 ? ns / lns : s.geometricNormal;
    s.uv = T[idx[0]] * w[0] + T[idx[1]] * w[1] + T[idx[2]] * w[2];
    s.material = grid.material;
    return s;
  }
  // A subdivision surface: the point on Embree's tessellation (origin + t direction, with the
  // bound of that evaluation and of t itself), the normal of the micro-triangle hit, and the
  // limit surface's shading normal and uv at (u, v).
  const SubdivisionGeometry& geometry = *subdivision_[rh.hit.geomID];
  const Vec3f o(rh.ray.org_x, rh.ray.org_y, rh.ray.org_z), d(rh.ray.dir_x, rh.ray.dir_y, rh.ray.dir_z);
  s.position = o + d * s.t;
  // Embree's t from its (robust) test carries a few ulps of relative error beyond the
  // evaluation itself: bound both generously.
  s.positionError = Vec3f(maxComponent(abs(o) + abs(d * s.t)) * gamma(32));
  const Vec3f ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
  const float len = length(ng);
  s.geometricNormal = len > 0 ? ng / len : Vec3f(0, 0, 1);
  float P[3], dPdu[3], dPdv[3];
  rtcInterpolate1(geometry.geometry, rh.hit.primID, rh.hit.u, rh.hit.v, RTC_BUFFER_TYPE_VERTEX, 0, P, dPdu, dPdv, 3);
  const Vec3f n = cross(Vec3f(dPdu[0], dPdu[1], dPdu[2]), Vec3f(dPdv[0], dPdv[1], dPdv[2]));
  const float ln = length(n);
  s.shadingNormal = ln > 0 ? n / ln : s.geometricNormal;
  // Displaced surfaces shade with their micro-geometry's normal (as Razor's displaced grids do).
  if (geometry.displacement.kind != Displacement::Kind::None) s.shadingNormal = s.geometricNormal;
  if (geometry.hasUvs) {
    float tc[2];
    rtcInterpolate1(geometry.geometry, rh.hit.primID, rh.hit.u, rh.hit.v, RTC_BUFFER_TYPE_VERTEX_ATTRIBUTE, 0, tc,
                    nullptr, nullptr, 2);
    s.uv = Vec2f(tc[0], tc[1]);
  } else {
    s.uv = Vec2f(rh.hit.u, rh.hit.v);
  }
  s.material = geometry.material;
  return s;
}

std::unique_ptr<FrameEngine> makeEmbreeFrameEngine(const EmbreeSettings& settings) {
  return std::make_unique<EmbreeEngine>(settings);
}

}  // namespace razor


