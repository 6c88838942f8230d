// A test oracle, not part of the renderer (razor/testing/ is compiled into razor_tests only):
// Razor's first visibility engine, every base patch of the frame (planar or Catmull-Clark)
// tessellated uniformly into grids at the rate the camera asks for under a plain SAH kD-tree
// (kdtree.h), built every frame. The tests keep it because it shares nothing with the engines
// they check but the tessellation: a fixed-level MultiresEngine must hit its triangles bit for
// bit (multires_engine_test), the Embree tracer must agree with it on the same triangles
// (embree_engine_test), and every engine must see the scene it sees (frame_engine_test).
#pragma once

#include <memory>

#include "razor/accel/accelerator.h"
#include "razor/accel/frame_engine.h"

#include "razor/testing/kdtree.h"
#include "razor/geometry/catmull_clark.h"
#include "razor/geometry/grid.h"
#include "razor/geometry/planar.h"
#include "razor/geometry/scene_patches.h"
#include "razor/scene/scene.h"

namespace razor {

struct GridBuildSettings {
  EdgeTarget edgeTarget;      // world-space micropolygon edge wanted in a region
  bool displacement = true;   // apply material displacement
  int threads = 1;            // for the tessellation (the caller's task arena bounds it)
};

struct GridBuildStats {
  uint64_t basePatches = 0, catmullClarkPatches = 0, grids = 0, micropolygons = 0, vertices = 0;
  double secondsTessellate = 0, secondsTree = 0;
};

class UniformGridEngine final : public Accelerator {
 public:
  // Tessellates every base patch of the (animated) scene and builds the tree.
  void build(const Scene& scene, const GridBuildSettings& settings);
  bool intersect(const Ray& ray, const RayDifferential& diff, SurfaceHit* hit) const override;
  bool occluded(const Ray& ray, const RayDifferential& diff) const override;

  const GridStore& grids() const { return store_; }
  const KdTree& tree() const { return tree_; }
  const GridBuildStats& buildStats() const { return stats_; }
  size_t memoryBytes() const { return store_.memoryBytes() + tree_.memoryBytes(); }
  // Turns a grid hit into what shading needs.
  SurfaceHit surfaceHit(const GridHit& h) const;

 private:
  CatmullClarkCache catmullClark_;
  GridStore store_;
  KdTree tree_;
  GridBuildStats stats_;
};

// The oracle as a frame engine (named "eager_grids").
std::unique_ptr<FrameEngine> makeUniformGridFrameEngine();

}  // namespace razor
