#include "razor/accel/multires_frame_engine.h"

#include "razor/accel/multires_engine.h"

namespace razor {

namespace {

// The paper's engine (4.1): per-ray levels and geomorphs, lattices made lazily by the rays. With
// `adaptive` off every ray of the frame uses the one level at which the nearest visible geometry
// is tessellated as the adaptive mode would (the paper's uniform LOD, Figure 9).
class MultiresFrameEngine final : public FrameEngine {
 public:
  MultiresFrameEngine(bool adaptive, const MultiresVariant& variant) : adaptive_(adaptive), variant_(variant) {}
  void beginFrame(const Scene& scene, const FrameContext& context) override {
    MultiresSettings settings;
    settings.micropolygonPixels = context.micropolygonPixels;
    settings.displacement = context.displacement;
    settings.threads = context.threads;
    // The variant's kD-tree build (paper 4.2.2, Figure 8's ablations).
    settings.build.lazy = variant_.lazyBuild;
    settings.build.hierarchical = variant_.hierarchicalBuild;
    settings.build.scan = variant_.scanBuild;
    settings.perThreadTrees = variant_.perThreadTrees;
    // Uniform LOD traces one level: the tree of that one level pair (base leaves over whole
    // lattices), not the multi-scale tree, whose finer levels' subtrees would make every level
    // between the base leaves' and that one.
    if (!variant_.multiScaleTree || !adaptive_) settings.gridCells = 0;
    settings.packetWidth = context.packetWidth > 0 ? context.packetWidth : variant_.packetWidth;
    settings.countTraversal = variant_.countTraversal;
    engine_.build(scene, settings);
    uniformLevel_ = -1;
    if (!adaptive_) {
      uniformLevel_ = engine_.uniformLevel(context.width, context.height, context.cameraRay);
      engine_.setFixedLevel(uniformLevel_);
    }
  }
  void endFrame(EngineStats* stats) override {
    const MultiresStats ms = engine_.stats();
    stats->timeKdBuild = ms.secondsBuild;
    stats->basePatches = ms.basePatches;
    stats->patchesBuilt = ms.patchesTouched;
    stats->grids = ms.lattices;
    stats->micropolygons = ms.micropolygons;
    stats->gridVertices = ms.vertices;
    const LazyKdStats& ks = ms.tree;
    stats->kdNodes = ks.nodes;
    stats->kdLeaves = ks.leaves;
    stats->kdMaxDepth = ks.maxDepth;
    stats->kdSahCost = engine_.sahCost();
    stats->kdTrees = ms.trees;
    stats->kdExpanded = ks.expanded;
    stats->kdPending = ks.pending;
    stats->kdProxiesOpened = ks.proxiesOpened;
    stats->kdCandidates = ks.candidates;
    stats->kdPrimitiveReferences = ks.primitiveReferences;
    stats->kdMultiScaleLeaves = ks.multiScaleLeaves;
    stats->kdLevelSubtrees = ks.levelSubtrees;
    stats->kdLevelItems = ks.levelItems;
    stats->packetWidth = ms.packetWidth;
    stats->packets = ms.packets;
    stats->packetOccupancy =
        ms.packetNodes > 0 ? double(ms.packetActiveLanes) / (double(ms.packetNodes) * ms.packetWidth) : 0.0;
    stats->sceneNodes = ms.hierarchy.sceneNodes;
    stats->sceneNodesOpened = ms.hierarchy.sceneNodesOpened;
    stats->patchClusters = ms.hierarchy.clusters;
    stats->patchClustersOpened = ms.hierarchy.clustersOpened;
    stats->patchesBounded = ms.hierarchy.patchesBounded;
    stats->builtMemoryBytes = engine_.memoryBytes();
    stats->uniformLevel = uniformLevel_;
    stats->latticesPerLevel.assign(ms.latticesPerLevel.begin(), ms.latticesPerLevel.end());
    if (ms.traversalCounted) stats->traversal = ms.traversal;
    engine_.endFrame();
  }
  size_t memoryBytes() const override { return engine_.memoryBytes(); }
  const char* name() const override { return adaptive_ ? "multires_adaptive" : "multires_uniform"; }
  bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const override {
    return engine_.intersect(ray, diff, hit);
  }
  bool occluded(const Ray& ray, const RayDifferential& diff) const override { return engine_.occluded(ray, diff); }
  void occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const override {
    engine_.occludedPacket(rays, diffs, count, blocked);
  }
  bool crossings(const Ray& ray, const RayDifferential& diff, std::vector<SurfaceCrossing>* out) const override {
    engine_.crossings(ray, diff, out);
    return true;
  }
  void intersectPacket(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                       bool* found) const override {
    engine_.intersectPacket(rays, diffs, count, hits, found);
  }

 private:
  bool adaptive_;
  MultiresVariant variant_;
  int uniformLevel_ = -1;
  MultiresEngine engine_;
};

}  // namespace

std::unique_ptr<FrameEngine> multiresFrameEngine(bool adaptive, const MultiresVariant& variant) {
  return std::make_unique<MultiresFrameEngine>(adaptive, variant);
}

}  // namespace razor
