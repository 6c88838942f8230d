// Split-phase shading, phase one (paper 4.3): the view-independent part of shading (surface
// colour from a texture map filtered at the grid's own scale, normals bumped by a bump map with
// derivatives from discrete differences on the grid) evaluated at every vertex of a grid the
// first time a ray that needs it strikes the grid, and cached for the frame. Phase two (the
// Integrator) interpolates the cached values to the hit with the hit triangle's barycentric and
// geomorph weights, so a blended vertex gets the blend of its fine vertex's and its coarse
// point's values, as its position is.
//
// The surface shader itself (at grid vertices, or at a hit point in the hit_shading variant):
// surface_shader.h.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>

#include "razor/accel/accelerator.h"
#include "razor/core/stats.h"
#include "razor/geometry/levels.h"
#include "razor/shade/surface_shader.h"
#include "razor/shade/texture.h"

namespace razor {

// The unit of phase one: a grid of at most kPhaseOneCells x kPhaseOneCells cells of a lattice
// (the paper's grids, 4.2.3: a lattice holds a whole patch at one level, and shading all of it
// for one ray would shade far more than the rays see).
constexpr int kPhaseOneCells = 8;

// Phase one of one grid: per vertex albedo and bumped normal, for the fine vertices and (at
// levels above 0) for their coarse points; vertices (i0..i0+cols-1, j0..j0+rows-1) of the
// lattice, row-major.
struct PhaseOneGrid {
  int i0 = 0, j0 = 0, cols = 0, rows = 0;
  size_t vertices = 0;              // cols * rows
  bool coarse = false;              // coarse values stored after the fine ones
  std::unique_ptr<Vec3f[]> albedo;  // empty when the material has no texture
  std::unique_ptr<Vec3f[]> normal;  // empty when it has no bump map
  size_t local(uint32_t latticeVertex, int row) const {
    return size_t(int(latticeVertex / uint32_t(row)) - j0) * size_t(cols) + size_t(int(latticeVertex % uint32_t(row)) - i0);
  }
};

// The frame's phase-one results, keyed by (lattice, grid) (made once, by the first thread that
// needs a grid; the others wait for it). Thread safe. Discard with the frame's lattices
// (clear(), or destroy it), since lattice addresses are reused by the next frame.
class PhaseOneCache {
 public:
  explicit PhaseOneCache(const TextureMaps& maps);
  ~PhaseOneCache();
  PhaseOneCache(const PhaseOneCache&) = delete;
  PhaseOneCache& operator=(const PhaseOneCache&) = delete;

  // Phase one of the hit's lattice (computed now if it is the first time), interpolated to the
  // hit. `base` holds the material's albedo and the hit's interpolated shading normal, returned
  // where the material has no texture or no bump.
  SurfacePoint interpolate(const SurfaceHit& hit, SurfacePoint base, ThreadCounters& counters) const;
  // The phase-one grid holding cell (cellU, cellV) of the lattice.
  const PhaseOneGrid& grid(const LevelLattice& lattice, int cellU, int cellV, ThreadCounters& counters) const;
  size_t gridCount() const;
  void clear();

 private:
  struct Map;
  const TextureMaps& maps_;
  std::unique_ptr<Map> map_;
  uint64_t generation_;  // tells apart caches (and clears) for the per-thread memo
};

}  // namespace razor
