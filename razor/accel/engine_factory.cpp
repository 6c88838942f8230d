#include "razor/accel/engine_factory.h"

#include "razor/accel/multires_frame_engine.h"
#include "razor/core/config.h"
#include "razor/embree/embree_engine.h"

namespace razor {

namespace {

MultiresVariant thisVariant() {
  MultiresVariant v;
  v.lazyBuild = config::kLazyBuild;
  v.hierarchicalBuild = config::kHierarchicalBuild;
  v.scanBuild = config::kScanBuild;
  v.perThreadTrees = config::kPerThreadTrees;
  v.multiScaleTree = config::kMultiScaleTree;
  v.packetWidth = config::kRayPackets ? config::kPacketWidth : 1;
  v.countTraversal = config::kTraversalCounters;
  return v;
}

}  // namespace

bool variantRayPackets() { return config::kRayPackets; }

std::unique_ptr<FrameEngine> makeMultiresFrameEngine(bool adaptive) { return multiresFrameEngine(adaptive, thisVariant()); }

std::unique_ptr<FrameEngine> makeFrameEngine() {
#if RAZOR_EMBREE_ENGINE
  return makeEmbreeFrameEngine({.geometry = config::kEmbreeSubdivision ? EmbreeGeometry::Subdivision : EmbreeGeometry::Tessellated,
                                .update = config::kEmbreeRefit ? EmbreeUpdate::Refit : EmbreeUpdate::Rebuild,
                                .packets = config::kRayPackets ? EmbreePackets::Coherent : EmbreePackets::Off});
#endif
  return makeMultiresFrameEngine(config::kAdaptiveLod);
}

}  // namespace razor
