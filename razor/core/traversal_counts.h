// Counts of a visibility engine's traversal work per ray type, to explain where trace time goes
// (MultiresSettings::countTraversal; on in variants/counters, whose stats JSON reports them per
// frame). The engine instantiates its counting queries only where the setting is on: the other
// variants run the queries they ran before, with no counting code in them.
// Each thread counts into its own record, summed when the frame's stats are read: no atomics on
// the hot path (as ThreadCounters in core/stats.h).
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <type_traits>

#include "razor/core/ray.h"

namespace razor {

// One kind of traversal step: how often it ran (`steps`) and for how many rays (`lanes`). A
// single ray serves itself at each step; a packet step serves the packet's active lanes, so
// lanes / steps is the packets' mean occupancy at that step, and `lanes` is what the same rays
// traced alone would count where they would do the same work.
struct WorkCount {
  uint64_t steps = 0, lanes = 0;
  void add(uint64_t activeLanes) {
    ++steps;
    lanes += activeLanes;
  }
  void add(const WorkCount& o) {
    steps += o.steps;
    lanes += o.lanes;
  }
};

struct TraversalCounts {
  uint64_t rays = 0;     // rays handed to the engine (those it cannot trace included)
  uint64_t packets = 0;  // groups of at most W of them traced as one packet (0: rays alone)
  WorkCount kdInterior, kdLeaves;      // kD-tree nodes visited (accel/lazy_kdtree_walk.h)
  WorkCount boxesTested, boxesPassed;  // patch and grid boxes, after the ray's mailbox
  WorkCount windows;                   // a ray's windows (segments) tested against a lattice
  WorkCount latticeNodes;              // lattice BVH nodes visited (intersect/geomorph*.h)
  WorkCount triangles;                 // triangle tests
  WorkCount blends;                    // vertices blended for a ray (blendVertex, its packet twin)

  void add(const TraversalCounts& o);
};

// Every WorkCount of the record, with its name in the stats JSON (accel/engine_stats.cpp).
struct TraversalStep {
  const char* name;
  WorkCount TraversalCounts::*count;
};
inline constexpr TraversalStep kTraversalSteps[] = {
    {"kd_interior", &TraversalCounts::kdInterior},     {"kd_leaves", &TraversalCounts::kdLeaves},
    {"boxes_tested", &TraversalCounts::boxesTested},   {"boxes_passed", &TraversalCounts::boxesPassed},
    {"windows", &TraversalCounts::windows},            {"lattice_nodes", &TraversalCounts::latticeNodes},
    {"triangles", &TraversalCounts::triangles},        {"blends", &TraversalCounts::blends},
};

inline void TraversalCounts::add(const TraversalCounts& o) {
  rays += o.rays;
  packets += o.packets;
  for (const TraversalStep& s : kTraversalSteps) (this->*s.count).add(o.*s.count);
}

// Where a query or a walk counts: its record's address where it counts (kCount), else nothing
// at all (an empty member or argument), so that the code without counting keeps the layout and
// the calls it had before counting existed.
struct NoTraversalCounts {};
template <bool kCount>
using TraversalCountsIf = std::conditional_t<kCount, TraversalCounts*, NoTraversalCounts>;

// Queries that no renderer labelled (tests, tools, probes) are counted apart from every RayType.
constexpr size_t kUnlabelledRays = size_t(RayType::Count);
using TraversalCountsByRayType = std::array<TraversalCounts, size_t(RayType::Count) + 1>;
constexpr const char* tracedRayTypeName(size_t type) {
  return type == kUnlabelledRays ? "unlabelled" : rayTypeName(RayType(type));
}

// Which ray type the calling thread is tracing: the integrator labels each visibility query
// (a label is one thread-local store, where passing the type through every engine's interface
// would change them all), and an engine that counts reads it once per query. A label lasts for
// its scope and restores the one around it.
namespace detail {
inline thread_local uint8_t tracedRayType = uint8_t(kUnlabelledRays);
}  // namespace detail

inline size_t tracedRayType() { return detail::tracedRayType; }

class RayTypeLabel {
 public:
  explicit RayTypeLabel(RayType type) : outer_(detail::tracedRayType) { detail::tracedRayType = uint8_t(type); }
  ~RayTypeLabel() { detail::tracedRayType = outer_; }
  RayTypeLabel(const RayTypeLabel&) = delete;
  RayTypeLabel& operator=(const RayTypeLabel&) = delete;

 private:
  uint8_t outer_;
};

}  // namespace razor
