// The Catmull-Clark system's rates and grids: power-of-two edge rates from a world-space edge
// target, and the tessellation of a patch into lattice vertices (displaced where asked).
#include "razor/geometry/catmull_clark.h"

#include "razor/core/error.h"
#include "razor/geometry/catmull_clark_data.h"

namespace razor {

// ---------------------------------------------------------------------------------------------
// Rates and tessellation

namespace {

int rateForLength(float len, float targetEdge) {
  if (!(targetEdge > 0) || !std::isfinite(len)) return 1;
  const float cells = std::ceil(len / targetEdge);
  if (!(cells > 1)) return 1;
  if (cells >= kMaxEdgeRate) return kMaxEdgeRate;
  return int(std::bit_ceil(unsigned(cells)));
}

}  // namespace

float catmullClarkCurveLength(const CatmullClarkMesh& mesh, int curve, const Transform& toWorld, Bounds3f* region) {
  constexpr int kSamples = 4;
  Vec3f w[kSamples + 1];
  float len = 0;
  for (int K = 0; K <= kSamples; ++K) {
    Vec3f P;
    mesh.curvePoint(curve, K, kSamples, &P, nullptr, nullptr);
    w[K] = toWorld.point(P);
    if (region) region->extend(w[K]);
    if (K > 0) len += distance(w[K - 1], w[K]);
  }
  return len;
}

static int curveRateForLength(const CatmullClarkMesh& mesh, int curve, float len, float targetEdge) {
  const int r = rateForLength(len, targetEdge);
  return mesh.curveNeedsEvenRate(curve) ? std::max(r, 2) : r;
}

int catmullClarkCurveRate(const CatmullClarkMesh& mesh, int curve, const Transform& toWorld,
                          const EdgeTarget& target) {
  Bounds3f region;
  const float len = catmullClarkCurveLength(mesh, curve, toWorld, &region);
  return curveRateForLength(mesh, curve, len, target(region));
}

std::vector<int> catmullClarkCurveRates(const CatmullClarkMesh& mesh, const Transform& toWorld,
                                        const EdgeTarget& target) {
  std::vector<int> rates(mesh.curveCount(), 1);
  tbb::parallel_for(tbb::blocked_range<int>(0, mesh.curveCount(), 256), [&](const tbb::blocked_range<int>& r) {
    for (int c = r.begin(); c != r.end(); ++c)
      if (mesh.curveOwner(c).face >= 0) rates[c] = catmullClarkCurveRate(mesh, c, toWorld, target);
  });
  return rates;
}

static PatchRates ratesFromCurves(const CatmullClarkMesh& mesh, int patch, const int curveRate[4]) {
  PatchRates r;
  for (int e = 0; e < 4; ++e) {
    const CatmullClarkEdge& pe = mesh.patchEdge(patch, e);
    r.edge[e] = pe.half ? std::max(1, curveRate[e] / 2) : curveRate[e];
  }
  r.nu = std::max(r.edge[0], r.edge[2]);
  r.nv = std::max(r.edge[1], r.edge[3]);
  return r;
}

PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const std::vector<int>& curveRates) {
  int c[4];
  for (int e = 0; e < 4; ++e) c[e] = curveRates[mesh.patchEdge(patch, e).curve];
  return ratesFromCurves(mesh, patch, c);
}

PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                             const EdgeTarget& target) {
  int c[4];
  for (int e = 0; e < 4; ++e) c[e] = catmullClarkCurveRate(mesh, mesh.patchEdge(patch, e).curve, toWorld, target);
  return ratesFromCurves(mesh, patch, c);
}

PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld, float edgeThreshold,
                             std::atomic<float>* lengths) {
  int c[4];
  for (int e = 0; e < 4; ++e) {
    const int curve = mesh.patchEdge(patch, e).curve;
    float len = lengths[curve].load(std::memory_order_relaxed);
    if (std::isnan(len)) {
      len = catmullClarkCurveLength(mesh, curve, toWorld);
      lengths[curve].store(len, std::memory_order_relaxed);
    }
    c[e] = curveRateForLength(mesh, curve, len, edgeThreshold);
  }
  return ratesFromCurves(mesh, patch, c);
}

Bounds3f catmullClarkWorldBounds(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                                 const Displacement* displacement) {
  Bounds3f b = mesh.patchBounds(patch, toWorld);
  if (displacement && displacement->kind != Displacement::Kind::None) {
    // Per axis, as PlanarPatch::worldBounds: a shear reaches further than any axis stretches.
    const Vec3f pad = toWorld.axisReach() * std::abs(displacement->amplitude);
    b = Bounds3f(b.lower - pad, b.upper + pad);
  }
  return b.conservative();
}

namespace {

struct LatticeVertex {
  Vec3f P;      // object space, displaced
  Vec3f N;      // object space shading normal (unit)
  Vec2f uv;
};

// Lattice vertex (i, j) of the patch, in object space.
LatticeVertex latticeVertex(const CatmullClarkMesh& mesh, int patch, const PatchRates& rates, int i,
                            int j, const Displacement* d) {
  int edge = -1, along = 0, interiorRate = 1;
  if (j == 0) { edge = 0; along = i; interiorRate = rates.nu; }
  else if (j == rates.nv) { edge = 2; along = i; interiorRate = rates.nu; }
  else if (i == 0) { edge = 3; along = j; interiorRate = rates.nv; }
  else if (i == rates.nu) { edge = 1; along = j; interiorRate = rates.nv; }

  LatticeVertex out;
  if (edge < 0) {
    mesh.evaluate(patch, float(i) / float(rates.nu), float(j) / float(rates.nv), &out.P, &out.N, &out.uv);
    if (d) out.P += out.N * displacementHeight(*d, out.P, out.uv);
    return out;
  }
  // On the border: snap onto the edge's lattice, take the point (and the displacement) from the
  // curve's canonical owner, and the shading attributes from this patch's own surface.
  const int r = rates.edge[edge];
  const int k = along * r / interiorRate;
  const CatmullClarkEdge& pe = mesh.patchEdge(patch, edge);
  const int R = pe.half ? 2 * r : r;
  const int K = pe.start * R / 2 + (pe.reversed ? -k : k);
  Vec3f Nc;
  Vec2f uvc;
  int by;
  mesh.curvePoint(pe.curve, K, R, &out.P, &Nc, &uvc, &by);
  const float s = float(k) / float(r);
  const float u = edge == 0 || edge == 2 ? s : (edge == 1 ? 1.f : 0.f);
  const float v = edge == 1 || edge == 3 ? s : (edge == 2 ? 1.f : 0.f);
  if (by == mesh.patch(patch).face) {
    // Evaluated by this patch's own surface: its normal and uv are ours too.
    out.N = Nc;
    out.uv = mesh.hasUvs() ? uvc : Vec2f(u, v);
  } else {
    mesh.evaluate(patch, u, v, nullptr, &out.N, &out.uv);
  }
  if (d) out.P += Nc * displacementHeight(*d, out.P, uvc);
  return out;
}

void storeVertex(const LatticeVertex& lv, const Transform& toWorld, Vec3f* position, Vec3f* normal, Vec2f* uv) {
  *position = toWorld.point(lv.P);
  const Vec3f nw = toWorld.normal(lv.N);
  const float lw = length(nw);
  *normal = lw > 0 ? nw / lw : lv.N;
  *uv = lv.uv;
}

}  // namespace

void catmullClarkVertex(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                        const PatchRates& rates, int i, int j, const Displacement* displacement,
                        Vec3f* position, Vec3f* normal, Vec2f* uv) {
  if (displacement && displacement->kind == Displacement::Kind::None) displacement = nullptr;
  storeVertex(latticeVertex(mesh, patch, rates, i, j, displacement), toWorld, position, normal, uv);
}

void tessellateCatmullClarkGrid(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                                const PatchRates& rates, const SubPatch& sub, GridStore* store,
                                uint32_t g, const Displacement* displacement) {
  if (displacement && displacement->kind == Displacement::Kind::None) displacement = nullptr;
  if (sub.cellsU > kMaxGridCells || sub.cellsV > kMaxGridCells)
    throw Error("mesh '{}': a grid of {} x {} cells exceeds {} per side", mesh.name(), sub.cellsU, sub.cellsV, kMaxGridCells);
  Grid& grid = store->grids[g];
  const uint32_t first = grid.firstVertex;
  const int row = sub.cellsU + 1;
  // Interior vertices go row by row through the batch evaluation (the same bits as one by one);
  // border vertices one by one through their curves' owners.
  float us[kMaxGridCells + 1];
  Vec3f P[kMaxGridCells + 1], N[kMaxGridCells + 1];
  Vec2f T[kMaxGridCells + 1];
  const int ia = std::max(0, 1 - sub.i0), ib = std::min(sub.cellsU, rates.nu - 1 - sub.i0);
  for (int i = ia; i <= ib; ++i) us[i] = float(sub.i0 + i) / float(rates.nu);
  for (int j = 0; j <= sub.cellsV; ++j) {
    const int pj = sub.j0 + j;
    const bool interiorRow = pj > 0 && pj < rates.nv && ia <= ib;
    if (interiorRow) mesh.evaluateRow(patch, float(pj) / float(rates.nv), ib - ia + 1, us + ia, P + ia, N + ia, T + ia);
    for (int i = 0; i <= sub.cellsU; ++i) {
      const uint32_t out = first + uint32_t(j * row + i);
      LatticeVertex lv;
      if (interiorRow && i >= ia && i <= ib) {
        lv.P = P[i];
        lv.N = N[i];
        lv.uv = T[i];
        if (displacement) lv.P += lv.N * displacementHeight(*displacement, lv.P, lv.uv);
      } else {
        lv = latticeVertex(mesh, patch, rates, sub.i0 + i, pj, displacement);
      }
      storeVertex(lv, toWorld, &store->positions[out], &store->normals[out], &store->uvs[out]);
    }
  }
  if (displacement) {
    // Displaced grids shade with their own micro-geometry's normals: central differences on the
    // lattice (one-sided at the border), oriented like the limit normal. Normals do not move
    // vertices, so this cannot open cracks.
    const int row = sub.cellsU + 1;
    std::array<Vec3f, (kMaxGridCells + 1) * (kMaxGridCells + 1)> fresh;
    auto at = [&](int i, int j) { return store->positions[first + j * row + i]; };
    for (int j = 0; j <= sub.cellsV; ++j)
      for (int i = 0; i <= sub.cellsU; ++i) {
        const Vec3f du = at(std::min(i + 1, sub.cellsU), j) - at(std::max(i - 1, 0), j);
        const Vec3f dv = at(i, std::min(j + 1, sub.cellsV)) - at(i, std::max(j - 1, 0));
        const Vec3f n = cross(du, dv);
        const Vec3f base = store->normals[first + j * row + i];
        const float len = length(n);
        fresh[j * row + i] = len > 0 ? (dot(n, base) < 0 ? -n : n) / len : base;
      }
    std::copy(fresh.begin(), fresh.begin() + row * (sub.cellsV + 1), store->normals.begin() + first);
  }
  store->buildBvh(g);
}


}  // namespace razor
