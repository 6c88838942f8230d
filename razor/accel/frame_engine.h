// The renderer's view of a visibility engine over one frame: build what the frame needs before
// its rays (or nothing, for a lazy engine), answer the rays, then report what was built and
// discard it. The variant decides which engine a binary uses (engine_factory.h: makeFrameEngine),
// so the renderer, the integrator and the statistics are the same code for every ablation.
#pragma once

#include <functional>
#include <memory>
#include <vector>

#include "razor/accel/accelerator.h"
#include "razor/accel/engine_stats.h"
#include "razor/core/stats.h"
#include "razor/geometry/planar.h"
#include "razor/scene/scene.h"

namespace razor {

// What an engine may know of the frame's camera and quality before the first ray.
struct FrameContext {
  int width = 0, height = 0;
  float micropolygonPixels = 4;  // wanted micropolygon edge, in pixels
  bool displacement = true;      // the scene calls for displacement (effect set)
  int threads = 1;
  // The world-space micropolygon edge the camera asks for in a region (eager tessellation).
  EdgeTarget edgeTarget;
  // The camera ray through film position (px, py), in pixels (LOD probes).
  std::function<void(float px, float py, Ray* ray, RayDifferential* diff)> cameraRay;
  // Lanes of the multiresolution engine's ray packets (4, 8 or 16; 1: every ray alone), for
  // tests and benchmarks of packets in any build; 0: the variant's (config::kPacketWidth;
  // single_ray: 1).
  int packetWidth = 0;
  // The verifier will ask for crossings(): engines that must prepare for it (Embree's context
  // filters) do, the others ignore it. Off for rendering (it costs Embree's traversal).
  bool enumerateCrossings = false;
};

class FrameEngine : public Accelerator {
 public:
  // Starts the frame on the animated scene; runs inside the renderer's task arena.
  virtual void beginFrame(const Scene& scene, const FrameContext& context) = 0;
  // Adds what the frame built (and how long it took) to `stats`, then discards the frame's
  // geometry. Call after the frame's last ray.
  virtual void endFrame(EngineStats* stats) = 0;
  // Bytes held for the current frame (what beginFrame built, and what rays made since).
  virtual size_t memoryBytes() const = 0;
  virtual const char* name() const = 0;
  // Every crossing the closest-hit query for this ray weighs (the closest of them is what
  // intersect() returns), in no particular order; a micro-triangle met in two of the ray's
  // windows appears once per window. False when the engine cannot enumerate them.
  virtual bool crossings(const Ray& ray, const RayDifferential& diff, std::vector<SurfaceCrossing>* out) const {
    (void)ray, (void)diff, (void)out;
    return false;
  }
};

}  // namespace razor
