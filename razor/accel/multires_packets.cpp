// MultiresEngine's packet queries (issue 4 item 5): the packet walk and its tests live in
// multires_packet_query.h; here the entry points, which trace packets of the frame's width.
#include "razor/accel/multires_engine.h"
#include "razor/accel/multires_packet_query.h"

namespace razor {

// Where the frame counts, the counting twins (multires_counting.cpp): one branch per call.
void MultiresEngine::occludedPacket(const Ray* rays, const RayDifferential* diffs, int count, bool* blocked) const {
  if (settings_.countTraversal) return occludedPacketCounted(rays, diffs, count, blocked);
  tracePacketsOfWidth<true, false>(rays, diffs, count, blocked, nullptr);
}

void MultiresEngine::intersectPacket(const Ray* rays, const RayDifferential* diffs, int count, SurfaceHit* hits,
                                     bool* found) const {
  if (settings_.countTraversal) return intersectPacketCounted(rays, diffs, count, hits, found);
  tracePacketsOfWidth<false, false>(rays, diffs, count, found, hits);
}

}  // namespace razor
