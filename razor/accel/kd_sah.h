// The surface area heuristic's split finders for the lazy kD-tree's builder (lazy_kdtree.cpp):
// the exact sweep over sorted box events (Wald and Havran 2006) and the scan build's sampled
// counts with its piecewise-quadratic cost model (Hunt, Mark and Stoll 2006). Items are weighted
// by their primitive count. Internal to razor/accel.
#pragma once

#include <array>
#include <vector>

#include "razor/accel/lazy_kdtree.h"

namespace razor::kd {

// A box event of the sorting build: where an item's box starts, ends, or lies flat, on one axis.
// At equal positions ends sort before flat boxes before starts (Wald and Havran 2006).
enum EventType : uint32_t { kEnd = 0, kPlanar = 1, kStart = 2 };
struct Event {
  float pos;
  uint32_t packed;  // item << 2 | type
  uint32_t item() const { return packed >> 2; }
  uint32_t type() const { return packed & 3; }
  bool operator<(const Event& b) const { return pos < b.pos || (pos == b.pos && type() < b.type()); }
};
using Events = std::array<std::vector<Event>, 3>;  // per axis, sorted

struct Split {
  int axis = -1;
  float position = 0;
  float cost = kInfinity;
};

// The sample planes of one scan count (sorted), 8 to a vector (+inf past the end): an item's
// bin is the number of planes it lies beyond, counted with one compare per 8 planes and no
// branch. (A binary search over the dozen planes mispredicts about every other step and runs
// four times per item and axis: it was the scan build's largest cost.)
class SamplePlanes {
 public:
  explicit SamplePlanes(const std::vector<float>& sorted);
  // std::upper_bound(S, x) - S: the planes x does not lie below (NaN: all).
  size_t notAbove(float x) const;
  // std::lower_bound(S, x) - S: the planes below x (NaN: none).
  size_t below(float x) const;

 private:
  size_t m_, vectors_;
  std::vector<float> padded_;
};

// Events of items [first, end) of `items` (indices into `items`), sorted per axis.
void makeEvents(const std::vector<BuildItem>& items, size_t first, Events* out, bool parallel);

// The best split by the exact sweep over `events` (the items' events, sorted), `total` the
// items' weight.
Split sortedSplit(const KdBuildOptions& opt, const std::vector<BuildItem>& items, const Events& events,
                  const Bounds3f& box, float total);
// The same from events sorted here (scan builds' small nodes).
Split exactSplit(const KdBuildOptions& opt, const std::vector<BuildItem>& items, const Bounds3f& box, float total);
// Hunt, Mark and Stoll 2006: uniform samples, adaptive samples where the counts change most,
// and the SAH minimised on the model that interpolates the counts linearly between samples.
Split scanSplit(const KdBuildOptions& opt, const std::vector<BuildItem>& items, const Bounds3f& box);

}  // namespace razor::kd
