// The one front end from the scene to its base patches, used by every engine: the limit surfaces
// of its Catmull-Clark meshes (made once, kept across frames: a later frame only moves the cage),
// the base patch instances (each scene node's mesh, its limit surface's patches or its planar
// patches), their displacement, and their uniform tessellation at the camera's rate (the
// pre-tessellating engines: the Embree twin, the tests' uniform grid engine). The lazy
// multiresolution engine takes the same patches into its levels (levels.h: ScenePatchSource).
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "razor/geometry/catmull_clark.h"
#include "razor/geometry/planar.h"
#include "razor/scene/scene.h"

namespace razor {

// Per mesh, its Catmull-Clark limit surface, across frames.
class CatmullClarkCache {
 public:
  // The scene's surfaces by mesh: made on first use, their cages moved to the frame's positions
  // since; null for the meshes that are not Catmull-Clark.
  std::vector<const CatmullClarkMesh*> surfaces(const Scene& scene);

 private:
  std::vector<std::unique_ptr<CatmullClarkMesh>> meshes_;
};

// One base patch instance: patch `patch` of scene node `node`'s mesh, on its limit surface
// (`surface`) or planar (null).
struct ScenePatch {
  uint32_t node = 0, patch = 0;
  int mesh = 0;
  const CatmullClarkMesh* surface = nullptr;
};

// Every base patch instance of the scene, node by node, `surfaces` as CatmullClarkCache gives
// them (a null entry: the mesh's planar patches); meshes `skip` accepts are left out.
std::vector<ScenePatch> scenePatches(const Scene& scene, const std::vector<const CatmullClarkMesh*>& surfaces,
                                     const std::function<bool(int mesh)>& skip = {});

// The displacement of a mesh's material where the frame calls for displacement (null: flat).
const Displacement* meshDisplacement(const Scene& scene, int mesh, bool displacement);

// A planar patch in world space (its node's world transform), with its displacement.
PlanarPatch worldPlanarPatch(const Scene& scene, const ScenePatch& p, bool displacement);

// The uniform tessellation: the patch's rates for the world-space edge target, and all its
// grids (rates.gridCount(), subPatchOfGrid) tessellated in world space into grids
// firstGrid.. of `store` (laid out by layoutGrids).
PatchRates uniformRates(const Scene& scene, const ScenePatch& p, const EdgeTarget& target, bool displacement);
void tessellateUniformPatch(const Scene& scene, const ScenePatch& p, const PatchRates& rates, uint32_t firstGrid,
                            bool displacement, GridStore* store);

}  // namespace razor
