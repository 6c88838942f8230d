#include "razor/geometry/scene_patches.h"

namespace razor {

std::vector<const CatmullClarkMesh*> CatmullClarkCache::surfaces(const Scene& scene) {
  std::vector<const CatmullClarkMesh*> out(scene.meshes.size(), nullptr);
  if (meshes_.size() < scene.meshes.size()) meshes_.resize(scene.meshes.size());
  for (size_t m = 0; m < scene.meshes.size(); ++m) {
    const Mesh& mesh = scene.meshes[m];
    if (mesh.scheme != SubdivisionScheme::CatmullClark) continue;
    if (!meshes_[m]) meshes_[m] = std::make_unique<CatmullClarkMesh>(mesh);
    else meshes_[m]->setPositions(mesh.positions);  // the frame's (deformed) cage
    out[m] = meshes_[m].get();
  }
  return out;
}

std::vector<ScenePatch> scenePatches(const Scene& scene, const std::vector<const CatmullClarkMesh*>& surfaces,
                                     const std::function<bool(int mesh)>& skip) {
  std::vector<ScenePatch> out;
  for (uint32_t n = 0; n < scene.nodes.size(); ++n) {
    const int mesh = scene.nodes[n].mesh;
    if (mesh < 0 || (skip && skip(mesh))) continue;
    const CatmullClarkMesh* surface = size_t(mesh) < surfaces.size() ? surfaces[mesh] : nullptr;
    const uint32_t count = surface ? uint32_t(surface->patchCount()) : uint32_t(scene.meshes[mesh].patches.size());
    for (uint32_t p = 0; p < count; ++p) out.push_back({n, p, mesh, surface});
  }
  return out;
}

const Displacement* meshDisplacement(const Scene& scene, int mesh, bool displacement) {
  const Material& material = scene.materials[scene.meshes[mesh].material];
  const bool displaced = displacement && material.displacement.kind != Displacement::Kind::None;
  return displaced ? &material.displacement : nullptr;
}

PlanarPatch worldPlanarPatch(const Scene& scene, const ScenePatch& p, bool displacement) {
  const SceneNode& node = scene.nodes[p.node];
  const Mesh& mesh = scene.meshes[p.mesh];
  PlanarPatch patch = PlanarPatch::fromMesh(mesh, mesh.patches[p.patch], node.world, scene.materials[mesh.material]);
  patch.displacement = meshDisplacement(scene, p.mesh, displacement);
  return patch;
}

PatchRates uniformRates(const Scene& scene, const ScenePatch& p, const EdgeTarget& target, bool displacement) {
  if (p.surface) return catmullClarkRates(*p.surface, int(p.patch), scene.nodes[p.node].world, target);
  return planarRates(worldPlanarPatch(scene, p, displacement), target);
}

void tessellateUniformPatch(const Scene& scene, const ScenePatch& p, const PatchRates& rates, uint32_t firstGrid,
                            bool displacement, GridStore* store) {
  const int material = scene.meshes[p.mesh].material;
  const Transform& toWorld = scene.nodes[p.node].world;
  const Displacement* displaced = meshDisplacement(scene, p.mesh, displacement);
  const PlanarPatch planar = p.surface ? PlanarPatch{} : worldPlanarPatch(scene, p, displacement);
  for (int k = 0; k < rates.gridCount(); ++k) {
    const uint32_t g = firstGrid + uint32_t(k);
    store->grids[g].material = material;
    const SubPatch sub = subPatchOfGrid(rates, k);
    if (p.surface) tessellateCatmullClarkGrid(*p.surface, int(p.patch), toWorld, rates, sub, store, g, displaced);
    else tessellatePlanarGrid(planar, rates, sub, store, g);
  }
}

}  // namespace razor
