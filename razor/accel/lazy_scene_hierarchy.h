// What the lazy kD-tree builds from (lazy_kdtree.h's BuildHierarchy): the scene graph's nodes
// as proxies, and below each mesh instance the mesh's patches in clusters, down to the base
// patches (paper 4.2.2: "scene graph nodes may be used as proxies for large amounts of
// geometry").
//
// A scene node's proxy box is the union of its children's; a cluster's is its object-space box
// (kept per mesh across frames, remade when the cage moves) through the instance's transform,
// padded by the displacement bound and a rounding margin, so every proxy box holds the world
// bounds of every patch below it (PatchSource::bounds, what rays are tested against). A proxy
// is opened once per frame, by the first thread that asks (the others wait); a base patch's
// bounds are computed when its cluster opens, once. Patch ids are ScenePatchSource's.
#pragma once

#include <atomic>
#include <memory>
#include <vector>

#include "razor/accel/lazy_kdtree.h"
#include "razor/geometry/levels.h"
#include "razor/scene/scene.h"

namespace razor {

// Per mesh, kept across frames: an object-space hierarchy of clusters over its base patches.
class MeshClusterCache {
 public:
  static constexpr uint32_t kLeafPatches = 4;
  struct Cluster {
    Bounds3f box;          // object space, undisplaced
    uint32_t first = 0;    // into `order`
    uint32_t count = 0;    // patches below
    int32_t left = -1, right = -1;  // child clusters; -1: a leaf of `count` patches
  };
  struct Mesh {
    bool valid = false;
    bool catmullClark = false;
    std::vector<Vec3f> positions;  // the cage it was made for
    std::vector<Cluster> clusters; // [0] is the root
    std::vector<uint32_t> order;   // patch indices of the mesh, leaves' runs
  };
  // Remakes the meshes of `scene` whose cage changed (in parallel); `surfaces[mesh]` non-null
  // for Catmull-Clark meshes.
  void update(const Scene& scene, const std::vector<const CatmullClarkMesh*>& surfaces,
              const std::vector<char>& used);
  const Mesh& mesh(int m) const { return meshes_[m]; }

 private:
  std::vector<Mesh> meshes_;
};

class PatchHierarchy final : public BuildHierarchy {
 public:
  // Flat: one proxy holding every patch of `source` (their bounds computed when it opens).
  explicit PatchHierarchy(const PatchSource& source);
  // The scene graph over `source` (a ScenePatchSource of `scene` made with `surfaces` and
  // `displacement`).
  PatchHierarchy(const Scene& scene, const PatchSource& source,
                 const std::vector<const CatmullClarkMesh*>& surfaces, bool displacement,
                 MeshClusterCache* cache);
  ~PatchHierarchy() override;

  BuildItem root() const override { return root_; }
  const std::vector<BuildItem>& open(const BuildItem& proxy) const override;
  uint64_t primitiveCount() const override { return bounds_.size(); }
  // A patch's world bounds; valid once a proxy holding it has opened (any patch a ray meets).
  const Bounds3f& patchBounds(uint32_t patch) const { return bounds_[patch]; }

  struct Stats {
    uint64_t sceneNodes = 0, sceneNodesOpened = 0;
    uint64_t clusters = 0, clustersOpened = 0;
    uint64_t patches = 0, patchesBounded = 0;
  };
  Stats stats() const;
  size_t memoryBytes() const;

 private:
  struct Slot;
  static constexpr uint32_t kNodeProxy = ~0u, kFlatProxy = ~1u;
  void clusterChildren(uint32_t node, int cluster, std::vector<BuildItem>* out) const;
  Bounds3f clusterBox(uint32_t node, const MeshClusterCache::Cluster& c) const;

  const Scene* scene_ = nullptr;
  const PatchSource& source_;
  const MeshClusterCache* cache_ = nullptr;
  bool displacement_ = false;
  BuildItem root_;
  mutable std::vector<Bounds3f> bounds_;  // per patch, written once when its cluster opens
  std::vector<uint32_t> patchBase_;       // per scene node: its first patch id
  std::vector<Vec3f> displacementPad_;    // per scene node: world-space displacement bound, per axis
  std::vector<Bounds3f> nodeBox_;
  std::vector<uint32_t> nodePatches_;
  std::vector<std::vector<uint32_t>> extraRootChildren_;  // [0]: mesh nodes the root misses
  std::unique_ptr<Slot[]> nodeSlots_;
  mutable std::vector<std::unique_ptr<Slot[]>> clusterSlots_;  // per instance, made when it opens
  std::unique_ptr<Slot> flatSlot_;
  uint64_t clusterTotal_ = 0;
  mutable std::atomic<uint64_t> nodesOpened_{0}, clustersOpened_{0}, patchesBounded_{0};
};

}  // namespace razor
