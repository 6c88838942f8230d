#include "razor/geometry/planar.h"

#include <bit>
#include <cmath>

namespace razor {

PlanarPatch PlanarPatch::fromMesh(const Mesh& mesh, const QuadPatch& quad,
                                  const Transform& toWorld, const Material& material) {
  PlanarPatch patch;
  for (int k = 0; k < 4; ++k) {
    patch.vertex[k] = quad.v[k];
    patch.p[k] = mesh.positions[quad.v[k]];
    patch.n[k] = mesh.normals[quad.v[k]];
    patch.world[k] = toWorld.point(patch.p[k]);
  }
  if (quad.uv[0] >= 0) {
    for (int k = 0; k < 4; ++k) patch.uv[k] = mesh.uvs[quad.uv[k]];
  } else {
    patch.uv = {Vec2f{0, 0}, Vec2f{1, 0}, Vec2f{1, 1}, Vec2f{0, 1}};
  }
  patch.toWorld = &toWorld;
  if (material.displacement.kind != Displacement::Kind::None) patch.displacement = &material.displacement;
  patch.material = mesh.material;
  return patch;
}

Bounds3f PlanarPatch::worldBounds() const {
  Bounds3f b;
  for (Vec3f w : world) b.extend(w);
  if (displacement) {
    // |height| <= amplitude along a unit object normal; scale it into world units by the
    // transform's largest axis stretch.
    float stretch = 0;
    for (int a = 0; a < 3; ++a) {
      Vec3f axis(0.f);
      axis[a] = 1;
      stretch = std::max(stretch, length(toWorld->vector(axis)));
    }
    float pad = std::abs(displacement->amplitude) * stretch;
    b = Bounds3f(b.lower - Vec3f(pad), b.upper + Vec3f(pad));
  }
  return b.conservative();
}

int edgeRate(Vec3f a, Vec3f b, float targetEdge) {
  float len = distance(a, b);
  if (!(targetEdge > 0) || !std::isfinite(len)) return 1;
  float cells = std::ceil(len / targetEdge);
  if (!(cells > 1)) return 1;
  if (cells >= kMaxEdgeRate) return kMaxEdgeRate;
  return int(std::bit_ceil(unsigned(cells)));
}

PatchRates planarRates(const PlanarPatch& patch, const EdgeTarget& target) {
  PatchRates r;
  for (int e = 0; e < 4; ++e) {
    Vec3f a = patch.world[kEdgeCorners[e][0]], b = patch.world[kEdgeCorners[e][1]];
    Bounds3f region(a);
    region.extend(b);
    r.edge[e] = edgeRate(a, b, target(region));
  }
  r.nu = std::max(r.edge[0], r.edge[2]);
  r.nv = std::max(r.edge[1], r.edge[3]);
  return r;
}

SubPatch subPatchOfGrid(const PatchRates& rates, int gridIndex) {
  // Halving a power-of-two lattice until each piece fits a grid gives these equal tiles.
  const int cu = std::min(rates.nu, kMaxGridCells), cv = std::min(rates.nv, kMaxGridCells);
  const int gu = gridIndex % rates.gridsU(), gv = gridIndex / rates.gridsU();
  return {gu * cu, gv * cv, cu, cv};
}

float displacementHeight(const Displacement& d, Vec3f q, Vec2f uv) {
  const float w = 2 * kPi * d.frequency;
  switch (d.kind) {
    case Displacement::Kind::None: return 0;
    case Displacement::Kind::Waves:
      return d.amplitude * (std::sin(w * q.x) + std::sin(w * q.y) + std::sin(w * q.z)) / 3;
    case Displacement::Kind::Noise: {
      // A smooth sum of incommensurate waves: band limited like value noise, and a pure
      // function of the point (so shared vertices displace alike).
      float h = std::sin(w * q.x + 1.3f * std::sin(w * 0.7f * q.z)) *
                std::cos(w * 1.1f * q.z + 0.9f * std::sin(w * 0.6f * q.y)) +
                0.5f * std::sin(w * 2.3f * q.y + w * 1.7f * q.x);
      return d.amplitude * h / 1.5f;
    }
    case Displacement::Kind::Texture:
      // Texture displacement arrives with the texture system; until then a checker of uv.
      return d.amplitude * ((int(std::floor(uv.x * d.frequency)) + int(std::floor(uv.y * d.frequency))) & 1 ? 1.f : 0.f);
  }
  return 0;
}

namespace {

template <typename T>
T bilerp(const std::array<T, 4>& c, float u, float v) {
  T bottom = c[0] * (1 - u) + c[1] * u;
  T top = c[3] * (1 - u) + c[2] * u;
  return bottom * (1 - v) + top * v;
}

// Point k of rate r along edge e, computed from the edge's end points only, in the direction of
// increasing mesh vertex id, so the patch on the other side computes the same bits.
template <typename T>
T edgePoint(const PlanarPatch& patch, const std::array<T, 4>& c, int e, int k, int r) {
  int a = kEdgeCorners[e][0], b = kEdgeCorners[e][1];
  if (patch.vertex[a] > patch.vertex[b]) {
    std::swap(a, b);
    k = r - k;
  }
  const float t = float(k) / float(r);  // exact: r is a power of two
  return c[a] * (1 - t) + c[b] * t;
}

}  // namespace

void planarVertex(const PlanarPatch& patch, const PatchRates& rates, int i, int j, Vec3f* position,
                  Vec3f* normal, Vec2f* uv) {
  // Which edge the vertex lies on (if any), and its index along that edge.
  int edge = -1, along = 0, interiorRate = 1;
  if (j == 0) { edge = 0; along = i; interiorRate = rates.nu; }
  else if (j == rates.nv) { edge = 2; along = i; interiorRate = rates.nu; }
  else if (i == 0) { edge = 3; along = j; interiorRate = rates.nv; }
  else if (i == rates.nu) { edge = 1; along = j; interiorRate = rates.nv; }

  Vec3f p, n;
  Vec2f t;
  if (edge >= 0) {
    const int r = rates.edge[edge];
    const int k = along * r / interiorRate;  // onto the edge's own (coarser or equal) lattice
    p = edgePoint(patch, patch.p, edge, k, r);
    n = edgePoint(patch, patch.n, edge, k, r);
    t = edgePoint(patch, patch.uv, edge, k, r);
  } else {
    const float u = float(i) / rates.nu, v = float(j) / rates.nv;
    p = bilerp(patch.p, u, v);
    n = bilerp(patch.n, u, v);
    t = bilerp(patch.uv, u, v);
  }
  float len = length(n);
  n = len > 0 ? n / len : Vec3f(0, 0, 1);
  if (patch.displacement) p += n * displacementHeight(*patch.displacement, p, t);
  *position = patch.toWorld->point(p);
  Vec3f nw = patch.toWorld->normal(n);
  float lw = length(nw);
  *normal = lw > 0 ? nw / lw : n;
  *uv = t;
}

// Displaced grids take their shading normals from their own micro-geometry: central
// differences on the lattice (one-sided at the grid's border), oriented like the base normal.
// Normals do not move vertices, so this cannot open cracks.
static void shadeNormalsFromLattice(const SubPatch& sub, GridStore* store, uint32_t first) {
  const int row = sub.cellsU + 1;
  std::vector<Vec3f> fresh(size_t(row) * (sub.cellsV + 1));
  auto at = [&](int i, int j) { return store->positions[first + j * row + i]; };
  for (int j = 0; j <= sub.cellsV; ++j)
    for (int i = 0; i <= sub.cellsU; ++i) {
      Vec3f du = at(std::min(i + 1, sub.cellsU), j) - at(std::max(i - 1, 0), j);
      Vec3f dv = at(i, std::min(j + 1, sub.cellsV)) - at(i, std::max(j - 1, 0));
      Vec3f n = cross(du, dv);
      const Vec3f base = store->normals[first + j * row + i];
      float len = length(n);
      fresh[j * row + i] = len > 0 ? (dot(n, base) < 0 ? -n : n) / len : base;
    }
  std::copy(fresh.begin(), fresh.end(), store->normals.begin() + first);
}

void tessellatePlanarGrid(const PlanarPatch& patch, const PatchRates& rates, const SubPatch& sub,
                          GridStore* store, uint32_t g) {
  Grid& grid = store->grids[g];
  uint32_t out = grid.firstVertex;
  for (int j = 0; j <= sub.cellsV; ++j)
    for (int i = 0; i <= sub.cellsU; ++i, ++out)
      planarVertex(patch, rates, sub.i0 + i, sub.j0 + j, &store->positions[out],
                   &store->normals[out], &store->uvs[out]);
  if (patch.displacement) shadeNormalsFromLattice(sub, store, grid.firstVertex);
  store->buildBvh(g);
}

}  // namespace razor
