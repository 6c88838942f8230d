// MultiresEngine's counting twins (MultiresSettings::countTraversal, core/traversal_counts.h):
// the four rendering queries with every traversal step counted, in the ray type's record of the
// calling thread. A translation unit of their own, so that the queries without counting
// (multires_engine.cpp, multires_packets.cpp) compile as they did before counting existed: the
// same code and the same inlining, one branch on the setting at each entry point.
#include "razor/accel/multires_engine.h"
#include "razor/accel/multires_packet_query.h"
#include "razor/accel/multires_query.h"

namespace razor {

TraversalCounts& MultiresEngine::countsForThisThread() const { return threads_.local().traversal[tracedRayType()]; }

bool MultiresEngine::intersectCounted(const Ray& ray, const RayDifferential& diff, SurfaceHit* out) const {
  Hit h;
  if (!trace<false, true>(ray, diff, settings_.fixedLevel, &h)) return false;
  *out = surfaceHit(ray, h);
  return true;
}

bool MultiresEngine::occludedCounted(const Ray& ray, const RayDifferential& diff) const {
  Hit h;
  return trace<true, true>(ray, diff, settings_.fixedLevel, &h);
}

void MultiresEngine::occludedPacketCounted(const Ray* rays, const RayDifferential* diffs, int count,
                                           bool* blocked) const {
  tracePacketsOfWidth<true, true>(rays, diffs, count, blocked, nullptr);
}

void MultiresEngine::intersectPacketCounted(const Ray* rays, const RayDifferential* diffs, int count,
                                            SurfaceHit* hits, bool* found) const {
  tracePacketsOfWidth<false, true>(rays, diffs, count, found, hits);
}

}  // namespace razor
