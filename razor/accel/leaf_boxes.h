// A kD leaf's primitive boxes, clipped to the leaf and quantized to 8 bits per coordinate
// relative to it (issue 16: "compressed or quantized boxes relative to the grid"), stored beside
// the leaf's primitive list, so that a ray tests 8 primitives' boxes in one SIMD slab test at
// the leaf instead of fetching each primitive's own box (a patch's every-level bounds, a grid's
// lattice node: a dependent cache miss each) one at a time.
//
// The test is a filter in front of the primitive's own test, never a replacement: a primitive
// whose quantized box the ray misses cannot be hit inside this leaf, and where the ray meets
// it elsewhere, that point lies in another leaf the walk visits (every leaf a primitive's box
// overlaps holds it), so filtering keeps every hit. Clipping to the leaf is what makes the
// filter sharper than the primitive's box: a long thin branch or a big wall crosses many
// leaves, and a ray through one of them usually misses the branch's part in it.
//
// Conservative by construction: each quantized box is checked, with the same float operations
// the test performs, to hold the clipped box, and the slab test is the rounding-safe one of
// intersectBox (far distances grown by 1 + 2 gamma(3), NaN never narrowing the interval): hits()
// is it for 8 boxes and one ray, lanesHit() boxLanes' for one box and W rays.
#pragma once

#include <cstdint>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>

#include "razor/core/lanes.h"
#include "razor/core/vecmath.h"
#include "razor/intersect/box.h"

namespace razor {

struct LeafBoxes {
  static constexpr uint32_t kGroup = 8;  // boxes per slab test
  float base[3];   // the leaf box's lower corner
  float step[3];   // one quantum per axis: coordinate q is base + q * step
  uint32_t count;  // boxes; groups of kGroup follow this header: uint8 lo[3][8], hi[3][8]

  static constexpr size_t kGroupBytes = 6 * kGroup;
  static uint32_t groups(uint32_t count) { return (count + kGroup - 1) / kGroup; }
  static size_t bytes(uint32_t count) { return sizeof(LeafBoxes) + kGroupBytes * groups(count); }

  const uint8_t* group(uint32_t g) const { return reinterpret_cast<const uint8_t*>(this + 1) + kGroupBytes * g; }
  uint8_t* group(uint32_t g) { return reinterpret_cast<uint8_t*>(this + 1) + kGroupBytes * g; }

  // Coordinate q of axis a, exactly as hits() computes it (the build uses -ffp-contract=off).
  float coordinate(int a, uint32_t q) const { return base[a] + float(q) * step[a]; }

  // The quantum nearest below (or above) x along axis a, as a first guess (double precision).
  int quantum(float x, int a, bool up) const {
    const double q = step[a] > 0 ? (double(x) - double(base[a])) / double(step[a]) : 0.0;
    const double r = up ? std::ceil(q) : std::floor(q);
    return r >= 0 ? (r <= 255 ? int(r) : 255) : 0;  // NaN: 0
  }

  // Fills the header and the boxes of `count` primitives, `box(k)` the k-th's box, for the leaf
  // `leaf` (finite). The memory is bytes(count) long.
  template <typename BoxOf>
  void fill(const Bounds3f& leaf, uint32_t n, BoxOf&& box);

  // The bit mask of group g's boxes that the ray (origin, reciprocal direction) meets within
  // [tMin, tMax]; bits past `count` are clear.
  uint32_t hits(uint32_t g, const float origin[3], const float inverse[3], float tMin, float tMax) const {
    using L = Lanes<8>;
    using F = L::F;
    using I = L::I;
    typedef uint8_t Bytes __attribute__((vector_size(8)));
    const uint8_t* q = group(g);
    F t0 = L::splat(tMin), t1 = L::splat(tMax);
    for (int a = 0; a < 3; ++a) {
      Bytes qLo, qHi;
      std::memcpy(&qLo, q + kGroup * a, sizeof qLo);
      std::memcpy(&qHi, q + kGroup * (3 + a), sizeof qHi);
      const F lo = base[a] + __builtin_convertvector(qLo, F) * step[a];
      const F hi = base[a] + __builtin_convertvector(qHi, F) * step[a];
      const F tLower = (lo - origin[a]) * inverse[a];
      const F tUpper = (hi - origin[a]) * inverse[a];
      const I positive = L::splat(inverse[a]) >= 0.f;
      const F tNear = L::select(positive, tLower, tUpper);
      const F tFar = L::select(positive, tUpper, tLower) * (1 + 2 * gamma(3));
      t0 = L::select(tNear > t0, tNear, t0);
      t1 = L::select(tFar < t1, tFar, t1);
    }
    const uint32_t left = count - g * kGroup;
    const uint32_t valid = left >= kGroup ? 0xffu : (1u << left) - 1;
    return L::mask(t0 <= t1) & valid;
  }

  // Box k as the tests see it (its quantized coordinates).
  Bounds3f box(uint32_t k) const {
    const uint8_t* q = group(k / kGroup);
    const uint32_t lane = k % kGroup;
    Bounds3f b;
    for (int a = 0; a < 3; ++a) {
      b.lower[a] = coordinate(a, q[kGroup * a + lane]);
      b.upper[a] = coordinate(a, q[kGroup * (3 + a) + lane]);
    }
    return b;
  }

  // The lanes of `m` whose rays meet box k within their [t0, t1]: boxLanes, whose operations
  // are hits()'s lane by lane (so both give each ray the same answer), W rays per instruction.
  template <int W>
  uint32_t lanesHit(uint32_t k, const typename Lanes<W>::F origin[3], const typename Lanes<W>::F inverse[3],
                    typename Lanes<W>::F t0, typename Lanes<W>::F t1, uint32_t m) const {
    typename Lanes<W>::F enter, exit;
    return boxLanes<W>(box(k), origin, inverse, t0, t1, m, &enter, &exit);
  }
};

template <typename BoxOf>
void LeafBoxes::fill(const Bounds3f& leaf, uint32_t n, BoxOf&& box) {
  count = n;
  for (int a = 0; a < 3; ++a) {
    base[a] = leaf.lower[a];
    const float extent = leaf.upper[a] - leaf.lower[a];
    step[a] = extent / 255;
    // Coordinate 255 reaches the leaf's upper face, so every clipped box has a quantized hull
    // (grown geometrically: a leaf a few ulps wide far from the origin needs a relative step).
    float grow = std::max(step[a] * 0x1p-20f, std::numeric_limits<float>::denorm_min());
    while (coordinate(a, 255) < leaf.upper[a]) step[a] += grow, grow *= 2;
  }
  std::memset(group(0), 0, kGroupBytes * groups(n));
  for (uint32_t k = 0; k < n; ++k) {
    const Bounds3f b = box(k);
    uint8_t* q = group(k / kGroup);
    const uint32_t lane = k % kGroup;
    for (int a = 0; a < 3; ++a) {
      const float lo = std::max(b.lower[a], leaf.lower[a]), hi = std::min(b.upper[a], leaf.upper[a]);
      // The guess from the division, then moved until the quantized coordinates hold [lo, hi]
      // as the test computes them.
      int qLo = quantum(lo, a, false), qHi = quantum(hi, a, true);
      while (qLo > 0 && coordinate(a, uint32_t(qLo)) > lo) --qLo;
      while (qHi < 255 && coordinate(a, uint32_t(qHi)) < hi) ++qHi;
      q[kGroup * a + lane] = uint8_t(qLo);
      q[kGroup * (3 + a) + lane] = uint8_t(qHi);
    }
  }
}

}  // namespace razor
