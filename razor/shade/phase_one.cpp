#include "razor/shade/phase_one.h"

#include <tbb/concurrent_hash_map.h>

#include <algorithm>
#include <functional>
#include <cmath>

namespace razor {

namespace {

std::atomic<uint64_t> nextGeneration{1};

}  // namespace

// ---------------------------------------------------------------------------------------------
// The cache

namespace {
struct GridKey {
  const LevelLattice* lattice;
  uint32_t grid;
};
struct GridKeyHash {
  static size_t hash(const GridKey& k) {
    return std::hash<const void*>()(k.lattice) ^ (size_t(k.grid) * 0x9e3779b97f4a7c15ULL);
  }
  static bool equal(const GridKey& a, const GridKey& b) { return a.lattice == b.lattice && a.grid == b.grid; }
};
}  // namespace

struct PhaseOneCache::Map {
  tbb::concurrent_hash_map<GridKey, std::unique_ptr<PhaseOneGrid>, GridKeyHash> grids;
};

PhaseOneCache::PhaseOneCache(const TextureMaps& maps)
    : maps_(maps), map_(std::make_unique<Map>()), generation_(nextGeneration++) {}

PhaseOneCache::~PhaseOneCache() = default;

size_t PhaseOneCache::gridCount() const { return map_->grids.size(); }

void PhaseOneCache::clear() {
  map_->grids.clear();
  generation_ = nextGeneration++;
}

const PhaseOneGrid& PhaseOneCache::grid(const LevelLattice& L, int cellU, int cellV, ThreadCounters& counters) const {
  const int nu = L.rates.nu, nv = L.rates.nv;
  const int gu = cellU / kPhaseOneCells, gv = cellV / kPhaseOneCells;
  const int gridsU = (nu + kPhaseOneCells - 1) / kPhaseOneCells;
  const GridKey key{&L, uint32_t(gv * gridsU + gu)};
  // Rays from one pixel tile mostly strike the grid the last one struck: remember it per thread.
  struct Memo {
    uint64_t generation = 0;
    GridKey key{nullptr, 0};
    const PhaseOneGrid* grid = nullptr;
  };
  thread_local Memo memo;
  if (memo.generation == generation_ && GridKeyHash::equal(memo.key, key)) return *memo.grid;

  using Table = decltype(map_->grids);
  const PhaseOneGrid* result = nullptr;
  {
    Table::const_accessor found;
    if (map_->grids.find(found, key)) result = found->second.get();
  }
  if (!result) {
    Table::accessor slot;
    // The first thread inserts and shades while it holds the element; the others wait on it.
    if (map_->grids.insert(slot, key)) {
      const uint64_t start = cycleCount();
      auto g = std::make_unique<PhaseOneGrid>();
      const int m = L.material;
      g->i0 = gu * kPhaseOneCells;
      g->j0 = gv * kPhaseOneCells;
      const int i1 = std::min(g->i0 + kPhaseOneCells, nu), j1 = std::min(g->j0 + kPhaseOneCells, nv);
      g->cols = i1 - g->i0 + 1;
      g->rows = j1 - g->j0 + 1;
      g->vertices = size_t(g->cols) * size_t(g->rows);
      g->coarse = L.coarsePosition != L.position;
      const size_t stored = g->vertices * (g->coarse ? 2 : 1);
      if (maps_.hasAlbedo(m)) g->albedo.reset(new Vec3f[stored]);
      if (maps_.hasBump(m)) g->normal.reset(new Vec3f[stored]);
      uint64_t lookups = shadeGridVertices(maps_, m, nu, nv, L.position, L.normal, L.uv, 1, 1, g->i0, g->j0, i1, j1,
                                           g->albedo.get(), g->normal.get());
      if (g->coarse) {
        // The coarse points sample the coarser level: its cells are twice as wide where its rate
        // is half.
        const float cu = float(nu) / float(std::max(1, L.coarseRates.nu));
        const float cv = float(nv) / float(std::max(1, L.coarseRates.nv));
        lookups += shadeGridVertices(maps_, m, nu, nv, L.coarsePosition, L.coarseNormal, L.coarseUv, cu, cv, g->i0,
                                     g->j0, i1, j1, g->albedo ? g->albedo.get() + g->vertices : nullptr,
                                     g->normal ? g->normal.get() + g->vertices : nullptr);
      }
      counters.textureLookups += lookups;
      counters.phaseOneGrids++;
      counters.phaseOneVertices += stored;
      counters.effectCycles[size_t(EffectTimer::PhaseOne)] += cycleCount() - start;
      slot->second = std::move(g);
    }
    result = slot->second.get();
  }
  memo = {generation_, key, result};
  return *result;
}

SurfacePoint PhaseOneCache::interpolate(const SurfaceHit& hit, SurfacePoint base, ThreadCounters& counters) const {
  const LevelLattice& L = *hit.lattice;
  const int row = L.row();
  // The hit cell: both triangles of a cell start at its vertex 00.
  const PhaseOneGrid& g = grid(L, int(hit.vertex[0] % uint32_t(row)), int(hit.vertex[0] / uint32_t(row)), counters);
  size_t local[3];
  for (int a = 0; a < 3; ++a) local[a] = g.local(hit.vertex[a], row);
  auto blended = [&](const Vec3f* values, int a) {
    const Vec3f fine = values[local[a]];
    if (!g.coarse || hit.blend[a] >= 1) return fine;
    const Vec3f coarse = values[g.vertices + local[a]];
    return coarse + (fine - coarse) * hit.blend[a];
  };
  SurfacePoint s = base;
  if (g.albedo) {
    s.albedo = Vec3f(0.f);
    for (int a = 0; a < 3; ++a) s.albedo += blended(g.albedo.get(), a) * hit.barycentric[a];
  }
  if (g.normal) {
    Vec3f n(0.f);
    for (int a = 0; a < 3; ++a) n += blended(g.normal.get(), a) * hit.barycentric[a];
    const float len = length(n);
    if (len > 0) s.normal = n / len;
  }
  return s;
}

}  // namespace razor
