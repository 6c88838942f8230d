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

Vec3f PlanarPatch::faceNormal() const {
  // The cross product of the diagonals: the normal of the quad's best plane (and of a triangle
  // stored as a quad with p2 == p3).
  Vec3f n = cross(p[2] - p[0], p[3] - p[1]);
  if (vertex[2] == vertex[3]) n = cross(p[1] - p[0], p[2] - p[0]);
  const float len = length(n);
  return len > 0 ? n / len : Vec3f(0, 0, 1);
}

Vec3f PlanarPatch::surfaceNormal(float u, float v) const {
  // dP/du x dP/dv of the bilinear patch; it vanishes where an edge collapses (triangles).
  const Vec3f dPdu = (p[1] - p[0]) * (1 - v) + (p[2] - p[3]) * v;
  const Vec3f dPdv = (p[3] - p[0]) * (1 - u) + (p[2] - p[1]) * u;
  const Vec3f n = cross(dPdu, dPdv);
  const float len = length(n);
  return len > 1e-12f * std::max(dot(dPdu, dPdu), dot(dPdv, dPdv)) ? n / len : faceNormal();
}

Bounds3f PlanarPatch::worldBounds() const {
  Bounds3f b;
  for (Vec3f w : world) b.extend(w);
  if (displacement) {
    // |height| <= amplitude along a unit object normal, moved into world space per axis by
    // the transform's reach (a shear reaches further than any one axis stretches).
    const Vec3f pad = toWorld->axisReach() * std::abs(displacement->amplitude);
    b = Bounds3f(b.lower - pad, b.upper + pad);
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

  Vec3f p;
  Vec2f t;
  float u, v;  // where the (possibly snapped) vertex lies on the patch
  if (edge >= 0) {
    const int r = rates.edge[edge];
    const int k = along * r / interiorRate;  // onto the edge's own (coarser or equal) lattice
    p = edgePoint(patch, patch.p, edge, k, r);
    t = edgePoint(patch, patch.uv, edge, k, r);
    const float s = float(k) / r;
    u = edge == 0 || edge == 2 ? s : (edge == 1 ? 1.f : 0.f);
    v = edge == 1 || edge == 3 ? s : (edge == 2 ? 1.f : 0.f);
  } else {
    u = float(i) / rates.nu;
    v = float(j) / rates.nv;
    p = bilerp(patch.p, u, v);
    t = bilerp(patch.uv, u, v);
  }
  Vec3f n;
  if (patch.displacement) {
    // Displace along the mesh's smooth vertex normals, blended from the edge's end points alone
    // on the border, so both neighbours move a shared vertex the same way.
    n = edge >= 0 ? edgePoint(patch, patch.n, edge, along * rates.edge[edge] / interiorRate, rates.edge[edge])
                  : bilerp(patch.n, u, v);
    const float len = length(n);
    n = len > 0 ? n / len : patch.faceNormal();
    p += n * displacementHeight(*patch.displacement, p, t);
  } else {
    n = patch.surfaceNormal(u, v);  // a planar patch shades as the surface it is: no smoothing
  }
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

namespace {
// The cells of each of a patch's grids as layoutGrids lays them out (at most kMaxGridCells a
// side: the grids of a larger patch are its halvings): one rule for the layout and its size.
struct GridShape {
  int cellsU, cellsV;
  explicit GridShape(const PatchRates& r) : cellsU(std::min(r.nu, kMaxGridCells)), cellsV(std::min(r.nv, kMaxGridCells)) {}
  uint64_t vertices() const { return uint64_t(cellsU + 1) * uint64_t(cellsV + 1); }
  uint64_t cells() const { return uint64_t(cellsU) * uint64_t(cellsV); }
  int bvhNodes() const { return GridStore::bvhNodeCount(cellsU, cellsV); }
};
}  // namespace

GridLayoutSize gridLayoutSize(const std::vector<PatchRates>& rates) {
  GridLayoutSize size;
  for (const PatchRates& r : rates) {
    const GridShape shape(r);
    const uint64_t grids = r.gridCount();
    size.grids += grids;
    size.vertices += grids * shape.vertices();
    size.cells += grids * shape.cells();
    size.bvhNodes += grids * uint64_t(shape.bvhNodes());
  }
  return size;
}

std::vector<uint32_t> layoutGrids(const std::vector<PatchRates>& rates, GridStore* store, bool gridBvhs) {
  std::vector<uint32_t> firstGrid(rates.size() + 1, 0);
  for (size_t i = 0; i < rates.size(); ++i) firstGrid[i + 1] = firstGrid[i] + rates[i].gridCount();
  store->clear();
  store->grids.resize(firstGrid.back());
  uint64_t vertices = 0, nodes = 0;
  for (size_t i = 0; i < rates.size(); ++i) {
    const GridShape shape(rates[i]);
    for (uint32_t g = firstGrid[i]; g < firstGrid[i + 1]; ++g) {
      Grid& grid = store->grids[g];
      grid.firstVertex = uint32_t(vertices);
      grid.firstNode = uint32_t(nodes);
      grid.nu = uint16_t(shape.cellsU);
      grid.nv = uint16_t(shape.cellsV);
      grid.basePatch = uint32_t(i);
      vertices += shape.vertices();
      if (gridBvhs) nodes += uint64_t(shape.bvhNodes());
    }
  }
  store->positions.resize(vertices);
  store->normals.resize(vertices);
  store->uvs.resize(vertices);
  store->bvh.resize(nodes);
  store->gridBvhs = gridBvhs;
  return firstGrid;
}

}  // namespace razor
