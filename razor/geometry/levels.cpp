#include "razor/geometry/levels.h"

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

namespace razor {

// ---------------------------------------------------------------------------------------------
// Planar patches

PatchRates PlanarLevelPatch::rates(float edgeThreshold) const {
  return planarRates(patch_, [edgeThreshold](const Bounds3f&) { return edgeThreshold; });
}

bool PlanarLevelPatch::flat() const {
  if (patch_.displacement && patch_.displacement->kind != Displacement::Kind::None) return false;
  if (patch_.vertex[2] == patch_.vertex[3]) return true;  // a fanned triangle
  // Coplanar corners, to a relative 1e-6 (the rounding of a flat polygon's float corners).
  double e[3][3];
  for (int k = 0; k < 3; ++k)
    for (int a = 0; a < 3; ++a) e[k][a] = double(patch_.p[k + 1][a]) - double(patch_.p[0][a]);
  const double volume = e[0][0] * (e[1][1] * e[2][2] - e[1][2] * e[2][1]) -
                        e[0][1] * (e[1][0] * e[2][2] - e[1][2] * e[2][0]) +
                        e[0][2] * (e[1][0] * e[2][1] - e[1][1] * e[2][0]);
  auto length = [](const double* v) { return std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]); };
  return std::abs(volume) <= 1e-6 * length(e[0]) * length(e[1]) * length(e[2]);
}

PatchRates CatmullClarkLevelPatch::rates(float edgeThreshold) const {
  return catmullClarkRates(mesh_, patch_, toWorld_, edgeThreshold, curveLengths_);
}

Bounds3f boundsInWorld(const Bounds3f& local, Vec3f origin) {
  if (local.empty() || origin == Vec3f(0.f)) return local;
  // Each sum rounds by at most half an ulp; one step outward holds the exact sum.
  Bounds3f b;
  for (int a = 0; a < 3; ++a) {
    b.lower[a] = std::nextafter(local.lower[a] + origin[a], -kInfinity);
    b.upper[a] = std::nextafter(local.upper[a] + origin[a], kInfinity);
  }
  return b;
}

ScenePatchSource::ScenePatchSource(const Scene& scene, bool displacement,
                                   std::vector<const CatmullClarkMesh*> surfaces, float rebaseBeyond)
    : scene_(scene), displacement_(displacement) {
  frames_.resize(scene.nodes.size());
  for (uint32_t n = 0; n < scene.nodes.size(); ++n) {
    const int mesh = scene.nodes[n].mesh;
    if (mesh < 0) continue;
    const SceneNode& node = scene.nodes[n];
    Frame& frame = frames_[n];
    frame.toFrame = node.world;
    const Bounds3f object = scene.meshes[mesh].objectBounds;
    const Bounds3f world = node.world.bounds(object);
    const float reach = world.empty() ? 0.f : std::max(maxComponent(abs(world.lower)), maxComponent(abs(world.upper)));
    if (reach > rebaseBeyond && std::isfinite(reach)) {
      // The world image of the object-bounds centre, in double, rounded once: one origin for the
      // whole node. The frame's translation (t - origin) is exact in double (both are floats
      // of nearby magnitude) and rounds once to float, at the object's magnitude.
      const Vec3f c = object.center();
      for (int r = 0; r < 3; ++r) {
        const double t = double(node.world.m[r][3]);
        const double w = double(node.world.m[r][0]) * c.x + double(node.world.m[r][1]) * c.y +
                         double(node.world.m[r][2]) * c.z + t;
        frame.origin[r] = float(w);
        frame.toFrame.m[r][3] = float(t - double(frame.origin[r]));
      }
    }
  }
  refs_ = scenePatches(scene, surfaces);
  for (const ScenePatch& r : refs_) {
    Frame& frame = frames_[r.node];
    if (!r.surface || frame.curveLengths) continue;
    const int curves = r.surface->curveCount();
    frame.curveLengths = std::make_unique<std::atomic<float>[]>(size_t(curves));
    for (int c = 0; c < curves; ++c) frame.curveLengths[c].store(std::numeric_limits<float>::quiet_NaN(), std::memory_order_relaxed);
  }
}

const Displacement* ScenePatchSource::displacementOf(const ScenePatch& r) const {
  return meshDisplacement(scene_, r.mesh, displacement_);
}

PlanarPatch ScenePatchSource::planarPatch(size_t i) const {
  const ScenePatch& r = refs_[i];
  const SceneNode& node = scene_.nodes[r.node];
  const Mesh& mesh = scene_.meshes[node.mesh];
  PlanarPatch patch = PlanarPatch::fromMesh(mesh, mesh.patches[r.patch], frames_[r.node].toFrame,
                                            scene_.materials[mesh.material]);
  patch.displacement = displacementOf(r);
  return patch;
}

Bounds3f ScenePatchSource::bounds(size_t i) const {
  // Planar: the bilinear surface, every lattice on it and every point interpolated from lattice
  // vertices lie in the corners' convex hull; Catmull-Clark: in the hull of the face's patch
  // points. Displacement moves them at most its amplitude. Both are bounded in the node's frame
  // (conservative there) and moved to world space rounded outward; world-scale rounding margin on
  // top, for rays whose origins round when moved into the frame (MultiresEngine's query).
  const ScenePatch& r = refs_[i];
  const Frame& f = frames_[r.node];
  const Bounds3f local = r.surface ? catmullClarkWorldBounds(*r.surface, int(r.patch), f.toFrame, displacementOf(r))
                                   : planarPatch(i).worldBounds();
  if (f.origin == Vec3f(0.f)) return local;
  return boundsInWorld(local, f.origin).conservative();
}

void ScenePatchSource::visit(size_t i, const std::function<void(const LevelPatch&)>& use) const {
  const ScenePatch& r = refs_[i];
  if (r.surface) {
    const SceneNode& node = scene_.nodes[r.node];
    const Frame& f = frames_[r.node];
    const CatmullClarkLevelPatch patch(*r.surface, int(r.patch), f.toFrame, displacementOf(r),
                                       scene_.meshes[node.mesh].material, f.origin, f.curveLengths.get());
    use(patch);
    return;
  }
  const PlanarLevelPatch patch(planarPatch(i), frames_[r.node].origin);
  use(patch);
}

// ---------------------------------------------------------------------------------------------
// Correspondence

int boundaryEdge(const PatchRates& r, int i, int j, int* edgeIndex) {
  int edge = -1, along = 0, n = 1;
  if (j == 0) { edge = 0; along = i; n = r.nu; }
  else if (j == r.nv) { edge = 2; along = i; n = r.nu; }
  else if (i == 0) { edge = 3; along = j; n = r.nv; }
  else if (i == r.nu) { edge = 1; along = j; n = r.nv; }
  if (edge >= 0) *edgeIndex = along * r.edge[edge] / n;
  return edge;
}

namespace {

// The lattice index of point k of edge e's own lattice (in the patch's orientation).
int edgeLatticeVertex(const PatchRates& r, int e, int k) {
  const int n = (e == 0 || e == 2) ? r.nu : r.nv;
  const int along = k * (n / r.edge[e]);
  const int row = r.nu + 1;
  switch (e) {
    case 0: return along;
    case 1: return along * row + r.nu;
    case 2: return r.nv * row + along;
    default: return along * row;
  }
}

}  // namespace

CoarsePoint correspondingPoint(const LevelPatch& patch, const PatchRates& fine,
                               const PatchRates& coarse, int i, int j) {
  CoarsePoint c;
  int k = 0;
  const int e = boundaryEdge(fine, i, j, &k);
  if (e >= 0) {
    // On the boundary: the coarse boundary is the polyline through the edge's coarse lattice
    // points; find the fine point's place on it from the curve alone, canonically oriented.
    const CanonicalEdge ce = patch.canonicalEdge(e);
    const int R = ce.half ? 2 * fine.edge[e] : fine.edge[e];
    const int Rc = ce.half ? 2 * coarse.edge[e] : coarse.edge[e];
    const int K = ce.start * R / 2 + (ce.reversed ? -k : k);     // on the fine curve lattice
    const float x = float(K) * float(Rc) / float(R);               // exact: powers of two
    const int q = std::min(int(x), Rc - 1);
    const float f = x - float(q);
    auto toPatch = [&](int Kc) {  // coarse curve point -> coarse patch edge point -> lattice
      const int kc = ce.reversed ? ce.start * Rc / 2 - Kc : Kc - ce.start * Rc / 2;
      return edgeLatticeVertex(coarse, e, kc);
    };
    if (f == 0 || f == 1) {
      c.count = 1;
      c.vertex[0] = toPatch(f == 0 ? q : q + 1);
    } else {
      c.count = 2;
      c.vertex[0] = toPatch(q);
      c.vertex[1] = toPatch(q + 1);
      c.weight[0] = 1 - f;
      c.weight[1] = f;
    }
    return c;
  }
  // Inside: the parameters (i / nu, j / nv) on the coarse lattice, exactly (powers of two).
  const float x = float(i) * float(coarse.nu) / float(fine.nu);
  const float y = float(j) * float(coarse.nv) / float(fine.nv);
  const int cu = std::min(int(x), coarse.nu - 1), cv = std::min(int(y), coarse.nv - 1);
  const float fu = x - float(cu), fv = y - float(cv);
  const int row = coarse.nu + 1;
  const int v00 = cv * row + cu, v10 = v00 + 1, v01 = v00 + row, v11 = v01 + 1;
  int idx[3];
  float w[3];
  if (fu >= fv) {  // triangle (00, 10, 11)
    idx[0] = v00; idx[1] = v10; idx[2] = v11;
    w[0] = 1 - fu; w[1] = fu - fv; w[2] = fv;
  } else {         // triangle (00, 11, 01)
    idx[0] = v00; idx[1] = v11; idx[2] = v01;
    w[0] = 1 - fv; w[1] = fu; w[2] = fv - fu;
  }
  // Drop zero weights, so a fine vertex on a coarse vertex takes its bits exactly.
  c.count = 0;
  for (int a = 0; a < 3; ++a)
    if (w[a] != 0) {
      c.vertex[c.count] = idx[a];
      c.weight[c.count] = w[a];
      ++c.count;
    }
  if (c.count == 0) { c.count = 1; c.vertex[0] = v00; c.weight[0] = 1; }
  return c;
}

// ---------------------------------------------------------------------------------------------
// Lattices

void* LatticeArena::allocate(size_t bytes, size_t alignment) {
  auto aligned = [&](std::byte* p) {
    const uintptr_t a = (reinterpret_cast<uintptr_t>(p) + alignment - 1) & ~uintptr_t(alignment - 1);
    return reinterpret_cast<std::byte*>(a);
  };
  std::byte* p = next_ ? aligned(next_) : nullptr;
  if (!p || size_t(p - next_) + bytes > left_) {
    const size_t size = std::max(kBlockBytes, bytes + alignment);
    blocks_.push_back(std::make_unique_for_overwrite<std::byte[]>(size));
    next_ = blocks_.back().get();
    left_ = size;
    allocated_ += size;
    p = aligned(next_);
  }
  const size_t used = size_t(p - next_) + bytes;
  next_ += used;
  left_ -= used;
  return p;
}

void LatticeArena::clear() {
  blocks_.clear();
  next_ = nullptr;
  left_ = 0;
  allocated_ = 0;
}

void latticeNormalsFromPositions(int nu, int nv, const Vec3f* position, Vec3f* normal) {
  const int row = nu + 1;
  std::vector<Vec3f> fresh(size_t(row) * (nv + 1));
  auto at = [&](int i, int j) { return position[j * row + i]; };
  for (int j = 0; j <= nv; ++j)
    for (int i = 0; i <= nu; ++i) {
      const Vec3f du = at(std::min(i + 1, nu), j) - at(std::max(i - 1, 0), j);
      const Vec3f dv = at(i, std::min(j + 1, nv)) - at(i, std::max(j - 1, 0));
      const Vec3f n = cross(du, dv);
      const Vec3f base = normal[j * row + i];
      const float len = length(n);
      fresh[j * row + i] = len > 0 ? (dot(n, base) < 0 ? -n : n) / len : base;
    }
  std::copy(fresh.begin(), fresh.end(), normal);
}

namespace {

// Leaves hold at most 2 x 2 cells, as grid BVHs do.
bool isLeaf(int u0, int v0, int u1, int v1) { return u1 - u0 <= 2 && v1 - v0 <= 2; }

int nodeCount(int u0, int v0, int u1, int v1) {
  if (isLeaf(u0, v0, u1, v1)) return 1;
  if (u1 - u0 >= v1 - v0) {
    const int um = (u0 + u1) / 2;
    return 1 + nodeCount(u0, v0, um, v1) + nodeCount(um, v0, u1, v1);
  }
  const int vm = (v0 + v1) / 2;
  return 1 + nodeCount(u0, v0, u1, vm) + nodeCount(u0, vm, u1, v1);
}

int buildNode(LevelLattice* L, int u0, int v0, int u1, int v1, uint32_t* next) {
  const int index = int((*next)++);
  LatticeNode node{};
  node.u0 = uint16_t(u0); node.v0 = uint16_t(v0); node.u1 = uint16_t(u1); node.v1 = uint16_t(v1);
  node.right = -1;
  if (isLeaf(u0, v0, u1, v1)) {
    const int row = L->row();
    for (int v = v0; v <= v1; ++v)
      for (int u = u0; u <= u1; ++u) {
        node.box.extend(L->position[v * row + u]);
        node.box.extend(L->coarsePosition[v * row + u]);
      }
    node.box = node.box.conservative();
  } else if (u1 - u0 >= v1 - v0) {
    const int um = (u0 + u1) / 2;
    const int left = buildNode(L, u0, v0, um, v1, next);
    node.right = buildNode(L, um, v0, u1, v1, next);
    node.box = unite(L->nodes[left].box, L->nodes[node.right].box);
  } else {
    const int vm = (v0 + v1) / 2;
    const int left = buildNode(L, u0, v0, u1, vm, next);
    node.right = buildNode(L, u0, vm, u1, v1, next);
    node.box = unite(L->nodes[left].box, L->nodes[node.right].box);
  }
  L->nodes[index] = node;
  return index;
}

template <typename T>
T* allocateArray(LatticeArena* arena, size_t n, size_t* bytes) {
  *bytes += n * sizeof(T);
  return static_cast<T*>(arena->allocate(n * sizeof(T), alignof(T) < 16 ? 16 : alignof(T)));
}

// Evaluates every vertex of the lattice at `rates` into the three arrays.
// `borderOnly`: the border vertices alone (the interior left as it was), for a lattice whose
// normals are not its own micro-geometry's.
void evaluateLattice(const LevelPatch& patch, const PatchRates& rates, Vec3f* p, Vec3f* n, Vec2f* t,
                     bool borderOnly = false) {
  const int row = rates.nu + 1;
  for (int j = 0; j <= rates.nv; ++j) {
    const bool borderRow = j == 0 || j == rates.nv;
    const int step = borderOnly && !borderRow ? std::max(rates.nu, 1) : 1;
    for (int i = 0; i <= rates.nu; i += step)
      patch.vertex(rates, i, j, &p[j * row + i], &n[j * row + i], &t[j * row + i]);
  }
  if (patch.normalsFromLattice()) latticeNormalsFromPositions(rates.nu, rates.nv, p, n);
}

Vec3f unitOr(Vec3f n, Vec3f fallback) {
  const float len = length(n);
  return len > 0 ? n / len : fallback;
}

}  // namespace

LevelLattice* makeLevelLattice(const LevelPatch& patch, const LevelSet& levels, int level,
                               LatticeArena* arena) {
  const PatchRates rates = patch.rates(levels.threshold(level));
  return makeLevelLattice(patch, rates, level > 0 ? patch.rates(levels.threshold(level - 1)) : rates, level, arena);
}

LevelLattice* makeLevelLattice(const LevelPatch& patch, const PatchRates& rates,
                               const PatchRates& coarseRates, int level, LatticeArena* arena) {
  auto* L = static_cast<LevelLattice*>(arena->allocate(sizeof(LevelLattice), alignof(LevelLattice)));
  new (L) LevelLattice();
  L->bytes = sizeof(LevelLattice);
  L->level = level;
  L->material = patch.material();
  L->origin = patch.origin();
  L->rates = rates;
  L->coarseRates = coarseRates;
  const PatchRates& fr = L->rates;
  const PatchRates& cr = L->coarseRates;
  const size_t vertices = L->vertexCount();
  // What a ray's test reads first, in the order it reads it: the header, the BVH's nodes, the
  // positions and their coarse points (one run of cache lines from the header on); the shading
  // arrays, which only hits read, after them.
  const bool ownCoarse = level > 0 && !(fr == cr);
  L->nodeCount = uint32_t(nodeCount(0, 0, fr.nu, fr.nv));
  L->nodes = allocateArray<LatticeNode>(arena, L->nodeCount, &L->bytes);
  L->position = allocateArray<Vec3f>(arena, vertices, &L->bytes);
  if (ownCoarse) L->coarsePosition = allocateArray<Vec3f>(arena, vertices, &L->bytes);
  L->normal = allocateArray<PackedNormal>(arena, vertices, &L->bytes);
  L->uv = allocateArray<Vec2f>(arena, vertices, &L->bytes);
  if (ownCoarse) {
    L->coarseNormal = allocateArray<PackedNormal>(arena, vertices, &L->bytes);
    L->coarseUv = allocateArray<Vec2f>(arena, vertices, &L->bytes);
  }
  // The normals evaluated at full precision first (the coarse points' fall back on them), then
  // packed.
  thread_local std::vector<Vec3f> normals;
  normals.resize(vertices);
  evaluateLattice(patch, fr, L->position, normals.data(), L->uv);
  for (size_t v = 0; v < vertices; ++v) L->normal[v] = PackedNormal::pack(normals[v]);

  if (!ownCoarse) {
    // No coarser level, or the same lattice: the vertices are their own corresponding points.
    L->coarsePosition = L->position;
    L->coarseNormal = L->normal;
    L->coarseUv = L->uv;
  } else {
    // The coarse level's lattice, evaluated into scratch memory (its own slot may never be
    // made: only what rays ask for is kept).
    thread_local std::vector<Vec3f> cp, cn;
    thread_local std::vector<Vec2f> ct;
    const size_t coarseVertices = size_t(cr.nu + 1) * size_t(cr.nv + 1);
    cp.resize(coarseVertices);
    cn.resize(coarseVertices);
    ct.resize(coarseVertices);
    // A flat patch is the same plane region at every level: its interior vertices are their
    // own corresponding points (the blend moves only border vertices, along their straight
    // edges), so only the coarse border is needed. Mapped onto the coarse lattice instead, they
    // would fold where snapping collapses coarse cells, and a fanned triangle's 1 x 1 lattice
    // squashes half of them onto an edge shared with the neighbour, a rounding away from
    // overlapping it.
    const bool flat = patch.flat();
    evaluateLattice(patch, cr, cp.data(), cn.data(), ct.data(), flat && !patch.normalsFromLattice());
    const int row = fr.nu + 1;
    for (int j = 0; j <= fr.nv; ++j)
      for (int i = 0; i <= fr.nu; ++i) {
        const int v = j * row + i;
        int k;
        if (flat && boundaryEdge(fr, i, j, &k) < 0) {
          L->coarsePosition[v] = L->position[v];
          L->coarseNormal[v] = L->normal[v];
          L->coarseUv[v] = L->uv[v];
          continue;
        }
        const CoarsePoint c = correspondingPoint(patch, fr, cr, i, j);
        L->coarsePosition[v] = c.evaluate(cp.data());
        L->coarseNormal[v] = PackedNormal::pack(unitOr(c.evaluate(cn.data()), normals[v]));
        L->coarseUv[v] = c.evaluate(ct.data());
      }
  }

  uint32_t next = 0;
  buildNode(L, 0, 0, fr.nu, fr.nv, &next);
  return L;
}

}  // namespace razor
