#include "razor/accel/kd_sah.h"

#include <tbb/parallel_sort.h>

#include <algorithm>
#include <bit>

#include "razor/core/lanes.h"

namespace razor::kd {

void makeEvents(const std::vector<BuildItem>& items, size_t first, Events* out, bool parallel) {
  for (int a = 0; a < 3; ++a) {
    std::vector<Event>& ev = (*out)[a];
    ev.clear();
    ev.reserve(2 * (items.size() - first));
    for (size_t i = first; i < items.size(); ++i) {
      const Bounds3f& b = items[i].box;
      const uint32_t id = uint32_t(i) << 2;
      if (b.lower[a] == b.upper[a]) {
        ev.push_back({b.lower[a], id | kPlanar});
      } else {
        ev.push_back({b.lower[a], id | kStart});
        ev.push_back({b.upper[a], id | kEnd});
      }
    }
    if (parallel) tbb::parallel_sort(ev.begin(), ev.end());
    else std::sort(ev.begin(), ev.end());
  }
}

SamplePlanes::SamplePlanes(const std::vector<float>& S) : m_(S.size()), vectors_((S.size() + 7) / 8) {
  padded_.assign(vectors_ * 8, kInfinity);
  std::copy(S.begin(), S.end(), padded_.begin());
}

size_t SamplePlanes::notAbove(float x) const {
  using L = Lanes<8>;
  const L::F v = L::splat(x);
  uint32_t n = 0;
  for (size_t g = 0; g < vectors_; ++g) n += uint32_t(std::popcount(L::mask(~(v < L::load(&padded_[8 * g])))));
  return std::min(size_t(n), m_);  // NaN counts the +inf padding too
}

size_t SamplePlanes::below(float x) const {
  using L = Lanes<8>;
  const L::F v = L::splat(x);
  uint32_t n = 0;
  for (size_t g = 0; g < vectors_; ++g) n += uint32_t(std::popcount(L::mask(L::load(&padded_[8 * g]) < v)));
  return n;
}

namespace {
// The empty bonus needs the empty child to take this share of the node's surface area away
// from the full child (see splitCost()).
constexpr float kMinEmptyAreaShare = 0.02f;

// The SAH cost of splitting `box` at p on `axis` with item weights `below` and `above`.
float splitCost(const KdBuildOptions& opt, const Bounds3f& box, int axis, float p, float below, float above) {
  const Vec3f d = box.diagonal();
  const int a1 = (axis + 1) % 3, a2 = (axis + 2) % 3;
  const float invArea = 1 / box.surfaceArea();
  const float areaBelow = 2 * (d[a1] * d[a2] + (p - box.lower[axis]) * (d[a1] + d[a2]));
  const float areaAbove = 2 * (d[a1] * d[a2] + (box.upper[axis] - p) * (d[a1] + d[a2]));
  // The empty bonus only for a real piece of empty space, judged by the surface area the
  // full child loses: rays that miss the full child are the ones the cut saves. A sliver (as
  // between a proxy's padded box and its children's) or any cut across the thin axis of a
  // flat node (the ground plane's node, where the cut-off slab keeps almost all of the area)
  // would otherwise look like a 50% gain at every level and spend the depth limit on a
  // cascade of ever thinner empty slabs.
  const float fullArea = below == 0 ? areaAbove : above == 0 ? areaBelow : 0.f;
  const bool emptyCut = (below == 0) != (above == 0);
  const float bonus = emptyCut && fullArea * invArea <= 1 - kMinEmptyAreaShare ? opt.emptyBonus : 0.f;
  return opt.traversalCost +
         opt.intersectionCost * (1 - bonus) * (areaBelow * invArea * below + areaAbove * invArea * above);
}

// The exact SAH sweep over one axis's sorted events.
void sweep(const KdBuildOptions& opt, const std::vector<Event>& ev, int axis, const std::vector<BuildItem>& items,
           const Bounds3f& box, float total, Split* best) {
  const float lo = box.lower[axis], hi = box.upper[axis];
  float below = 0, above = total;
  const size_t m = ev.size();
  size_t i = 0;
  while (i < m) {
    const float p = ev[i].pos;
    float ends = 0, planar = 0, starts = 0;
    for (; i < m && ev[i].pos == p && ev[i].type() == kEnd; ++i) ends += float(items[ev[i].item()].primitives);
    for (; i < m && ev[i].pos == p && ev[i].type() == kPlanar; ++i) planar += float(items[ev[i].item()].primitives);
    for (; i < m && ev[i].pos == p && ev[i].type() == kStart; ++i) starts += float(items[ev[i].item()].primitives);
    above -= ends + planar;
    if (p > lo && p < hi) {  // flat boxes in the plane go below
      const float c = splitCost(opt, box, axis, p, below + planar, above);
      if (c < best->cost) *best = {axis, p, c};
    }
    below += starts + planar;
  }
}

// Counts at sorted sample planes S: below[j] the weight of boxes starting before S[j],
// above[j] of those ending after it, by one binning pass.
void countAt(const std::vector<BuildItem>& items, int axis, const std::vector<float>& S,
             std::vector<float>* below, std::vector<float>* above) {
  const size_t m = S.size();
  std::vector<float> hl(m + 1, 0.f), hr(m + 1, 0.f);
  if (std::is_sorted(S.begin(), S.end())) {
    const SamplePlanes planes(S);
    for (const BuildItem& it : items) {
      const float w = float(it.primitives);
      hl[planes.notAbove(it.box.lower[axis])] += w;
      hr[planes.below(it.box.upper[axis])] += w;
    }
  } else {  // planes rounded out of order (a box a few ulps wide): search them as they are
    for (const BuildItem& it : items) {
      const float w = float(it.primitives);
      hl[std::upper_bound(S.begin(), S.end(), it.box.lower[axis]) - S.begin()] += w;
      hr[std::lower_bound(S.begin(), S.end(), it.box.upper[axis]) - S.begin()] += w;
    }
  }
  below->assign(m, 0.f);
  above->assign(m, 0.f);
  float run = 0;
  for (size_t j = 0; j < m; ++j) { run += hl[j]; (*below)[j] = run; }
  run = 0;
  for (size_t j = m; j-- > 0;) { run += hr[j + 1]; (*above)[j] = run; }
}

}  // namespace

Split sortedSplit(const KdBuildOptions& opt, const std::vector<BuildItem>& items, const Events& events,
                  const Bounds3f& box, float total) {
  Split best;
  for (int a = 0; a < 3; ++a)
    if (box.upper[a] > box.lower[a]) sweep(opt, events[a], a, items, box, total, &best);
  return best;
}

Split exactSplit(const KdBuildOptions& opt, const std::vector<BuildItem>& items, const Bounds3f& box, float total) {
  Events ev;
  makeEvents(items, 0, &ev, false);
  Split best;
  for (int a = 0; a < 3; ++a)
    if (box.upper[a] > box.lower[a]) sweep(opt, ev[a], a, items, box, total, &best);
  return best;
}

Split scanSplit(const KdBuildOptions& opt, const std::vector<BuildItem>& items, const Bounds3f& box) {
  Split best;
  const int k = std::max(opt.scanSamples, 1);
  std::vector<float> S, below, above;
  for (int a = 0; a < 3; ++a) {
    const float lo = box.lower[a], hi = box.upper[a];
    if (!(hi > lo)) continue;
    // Stage 1: the box's ends as sentinels, k uniform samples between them.
    S.clear();
    S.push_back(lo);
    for (int j = 1; j <= k; ++j) S.push_back(lo + (hi - lo) * float(j) / float(k + 1));
    S.push_back(hi);
    countAt(items, a, S, &below, &above);
    // Stage 2: k more samples at the quantiles of the count change |dBelow| + |dAbove|.
    float minLower = hi, maxUpper = lo;
    for (const BuildItem& it : items) {
      minLower = std::min(minLower, it.box.lower[a]);
      maxUpper = std::max(maxUpper, it.box.upper[a]);
    }
    std::vector<float> change(S.size() - 1);
    float sum = 0;
    for (size_t j = 0; j + 1 < S.size(); ++j) {
      change[j] = (below[j + 1] - below[j]) + (above[j] - above[j + 1]);
      sum += change[j];
    }
    std::vector<float> T(S.begin(), S.end());
    if (sum > 0) {
      size_t j = 0;
      float acc = 0;
      for (int q = 0; q < k; ++q) {
        const float target = sum * (float(q) + 0.5f) / float(k);
        while (j + 1 < change.size() && acc + change[j] < target) acc += change[j++];
        const float f = change[j] > 0 ? std::clamp((target - acc) / change[j], 0.f, 1.f) : 0.5f;
        T.push_back(S[j] + (S[j + 1] - S[j]) * f);
      }
    }
    // The items' own extent: the planes that cut off empty space.
    if (minLower > lo && minLower < hi) T.push_back(minLower);
    if (maxUpper > lo && maxUpper < hi) T.push_back(maxUpper);
    std::sort(T.begin(), T.end());
    T.erase(std::unique(T.begin(), T.end()), T.end());
    countAt(items, a, T, &below, &above);
    // The cost at each inner sample, and the quadratic's minimum between samples.
    const Vec3f d = box.diagonal();
    const int a1 = (a + 1) % 3, a2 = (a + 2) % 3;
    const float cross = d[a1] * d[a2], perimeter = d[a1] + d[a2];
    const float scale = opt.intersectionCost * 2 / box.surfaceArea();
    for (size_t j = 0; j + 1 < T.size(); ++j) {
      if (T[j] > lo && T[j] < hi) {
        const float c = splitCost(opt, box, a, T[j], below[j], above[j]);
        if (c < best.cost) best = {a, T[j], c};
      }
      // Between T[j] and T[j+1]: x = T[j] + s h, counts linear in s, areas linear in s.
      const float h = T[j + 1] - T[j];
      if (!(h > 0)) continue;
      const float l0 = below[j], dl = below[j + 1] - below[j];
      const float r0 = above[j], dr = above[j + 1] - above[j];
      const float al0 = cross + (T[j] - lo) * perimeter, ar0 = cross + (hi - T[j]) * perimeter;
      const float dA = h * perimeter;  // d(areaBelow)/ds = +dA, d(areaAbove)/ds = -dA (halved)
      // f(s) = (al0 + dA s)(l0 + dl s) + (ar0 - dA s)(r0 + dr s): quadratic q2 s^2 + q1 s + q0.
      const float q2 = dA * dl - dA * dr;
      const float q1 = al0 * dl + dA * l0 + ar0 * dr - dA * r0;
      if (!(q2 > 0)) continue;  // concave or linear: the minimum is at a sample
      const float s = -q1 / (2 * q2);
      if (!(s > 0 && s < 1)) continue;
      const float x = T[j] + s * h;
      if (!(x > lo && x < hi)) continue;
      const float c = opt.traversalCost +
                      scale * ((al0 + dA * s) * (l0 + dl * s) + (ar0 - dA * s) * (r0 + dr * s));
      if (c < best.cost) best = {a, x, c};
    }
  }
  return best;
}

}  // namespace razor::kd
