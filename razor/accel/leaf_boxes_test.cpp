#include "razor/accel/leaf_boxes.h"

#include <gtest/gtest.h>

#include <memory>
#include <new>
#include <random>
#include <vector>

#include "razor/accel/accelerator.h"

namespace razor {

namespace {

// A leaf's boxes in their own memory.
struct Filled {
  std::unique_ptr<std::byte[]> memory;
  LeafBoxes* boxes;
  Filled(const Bounds3f& leaf, const std::vector<Bounds3f>& items)
      : memory(std::make_unique<std::byte[]>(LeafBoxes::bytes(uint32_t(items.size())))),
        boxes(new (memory.get()) LeafBoxes) {
    boxes->fill(leaf, uint32_t(items.size()), [&](uint32_t k) { return items[k]; });
  }
  bool hits(uint32_t k, const Ray& ray, float tMax = kInfinity) const {
    const Vec3f inv = reciprocal(ray.direction);
    const float o[3] = {ray.origin.x, ray.origin.y, ray.origin.z}, i[3] = {inv.x, inv.y, inv.z};
    return (boxes->hits(k / LeafBoxes::kGroup, o, i, ray.tMin, tMax) >> (k % LeafBoxes::kGroup)) & 1;
  }
};

Bounds3f clipped(const Bounds3f& item, const Bounds3f& leaf) {
  return {max(item.lower, leaf.lower), min(item.upper, leaf.upper)};
}

// Leaves near and far from the origin, wide and a few ulps thin, with items that overlap them
// (some reaching past the leaf, some flat, some a point).
struct Case {
  Bounds3f leaf;
  std::vector<Bounds3f> items;
};
std::vector<Case> cases(std::mt19937_64& rng) {
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  std::vector<Case> out;
  for (float offset : {0.f, -3.f, 1.5e5f, -2.5e7f})
    for (float size : {1.f, 1e-2f, 3e-7f * std::max(1.f, std::abs(offset))}) {
      for (int rep = 0; rep < 4; ++rep) {
        Case c;
        const Vec3f lo(offset + unit(rng) * size, offset - unit(rng) * size, offset + 0.5f * size);
        Vec3f extent(size * (0.2f + unit(rng)), size * (0.2f + unit(rng)), rep == 3 ? 0.f : size * unit(rng));
        c.leaf = {lo, lo + extent};
        const Vec3f d = c.leaf.diagonal();
        for (int k = 0; k < 19; ++k) {
          Vec3f a, b;
          for (int axis = 0; axis < 3; ++axis) {
            // Corners from 20% before the leaf to 20% past it, so that clipping matters.
            a[axis] = c.leaf.lower[axis] + d[axis] * (1.4f * unit(rng) - 0.2f);
            b[axis] = k % 5 == 0 ? a[axis] : a[axis] + d[axis] * 0.6f * unit(rng);
          }
          Bounds3f item(min(a, b), max(a, b));
          // Keep only items that overlap the leaf, as the tree does.
          if (!item.overlaps(c.leaf)) item = Bounds3f(c.leaf.center());
          c.items.push_back(item);
        }
        out.push_back(c);
      }
    }
  return out;
}

}  // namespace

// Every quantized box holds its item's part in the leaf, as the test computes coordinates.
TEST(LeafBoxes, QuantizedBoxesHoldTheClippedBoxes) {
  std::mt19937_64 rng(7);
  for (const Case& c : cases(rng)) {
    const Filled f(c.leaf, c.items);
    for (uint32_t k = 0; k < c.items.size(); ++k) {
      const Bounds3f want = clipped(c.items[k], c.leaf), got = f.boxes->box(k);
      for (int a = 0; a < 3; ++a) {
        EXPECT_LE(got.lower[a], want.lower[a]) << "item " << k << " axis " << a;
        EXPECT_GE(got.upper[a], want.upper[a]) << "item " << k << " axis " << a;
      }
    }
  }
}

// A ray through any point of an item's part in the leaf (inside, on a face, at a corner; along
// a face's plane with zero direction components) is never filtered out.
TEST(LeafBoxes, NeverFilterARayThroughTheClippedBox) {
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<float> unit(0.f, 1.f);
  int tested = 0;
  for (const Case& c : cases(rng)) {
    const Filled f(c.leaf, c.items);
    const float scale = maxComponent(max(abs(c.leaf.lower), abs(c.leaf.upper)));
    for (uint32_t k = 0; k < c.items.size(); ++k) {
      const Bounds3f box = clipped(c.items[k], c.leaf);
      for (int rep = 0; rep < 40; ++rep) {
        Vec3f p;
        for (int a = 0; a < 3; ++a) {
          const float u = rep % 4 == 0 ? float(rng() & 1) : unit(rng);  // corners and faces too
          p[a] = box.lower[a] + (box.upper[a] - box.lower[a]) * u;
          p[a] = std::clamp(p[a], box.lower[a], box.upper[a]);
        }
        Ray ray;
        if (rep % 5 == 1) {
          // Along an axis through p: the other two components of the direction are zero.
          const int axis = int(rng() % 3);
          ray.origin = p;
          ray.origin[axis] -= std::max(1.f, scale) * (1 + unit(rng));
          ray.direction = Vec3f(0.f);
          ray.direction[axis] = 1;
        } else {
          // From around the leaf (within a factor 2 of p's coordinates far from the origin, so
          // that p - o is exact there), aimed at p well inside the box.
          const float around = 4 * maxComponent(c.leaf.diagonal());
          const Vec3f o = c.leaf.center() + Vec3f(unit(rng) - 0.5f, unit(rng) - 0.5f, unit(rng) - 0.5f) * around;
          ray.origin = o;
          ray.direction = p - o;
          if (!(dot(ray.direction, ray.direction) > 0)) continue;
          // Accept the aim only when p is well inside the box in every axis it spans, or the
          // line from o to p meets p exactly (o and p differing in one axis only).
          bool inside = true;
          for (int a = 0; a < 3; ++a) {
            const float margin = 1e-3f * (box.upper[a] - box.lower[a]);
            if (box.upper[a] > box.lower[a] && (p[a] < box.lower[a] + margin || p[a] > box.upper[a] - margin)) inside = false;
            if (box.upper[a] == box.lower[a] && ray.direction[a] != 0) inside = false;
          }
          if (!inside) continue;
        }
        ++tested;
        EXPECT_TRUE(f.hits(k, ray)) << "item " << k << " leaf lower " << c.leaf.lower.x << " rep " << rep;
      }
    }
  }
  EXPECT_GT(tested, 5000);
}

// The filter is sharp: rays through the leaf that pass well clear of an item's part in it are
// filtered out (and rays stopped short of the box, by tMax, too).
TEST(LeafBoxes, FilterRaysThatMissTheClippedBox) {
  const Bounds3f leaf(Vec3f(0.f), Vec3f(1.f));
  const std::vector<Bounds3f> items = {Bounds3f(Vec3f(0.1f, 0.1f, 0.1f), Vec3f(0.3f, 0.3f, 0.3f)),
                                       Bounds3f(Vec3f(0.5f, -2.f, 0.5f), Vec3f(0.6f, 5.f, 0.6f))};
  const Filled f(leaf, items);
  Ray through;  // along x at y = z = 0.8: misses both
  through.origin = Vec3f(-1, 0.8f, 0.8f);
  through.direction = Vec3f(1, 0, 0);
  EXPECT_FALSE(f.hits(0, through));
  EXPECT_FALSE(f.hits(1, through));
  Ray down;  // along y through the second item's clipped part, above the first
  down.origin = Vec3f(0.55f, 3, 0.55f);
  down.direction = Vec3f(0, -1, 0);
  EXPECT_FALSE(f.hits(0, down));
  EXPECT_TRUE(f.hits(1, down));
  EXPECT_FALSE(f.hits(1, down, 1.5f));  // it reaches the leaf (y = 1) only at t = 2
  // The group's lanes past the count stay clear.
  const float o[3] = {0.5f, 0.5f, -1}, inv[3] = {kInfinity, kInfinity, 1};
  EXPECT_EQ(f.boxes->hits(0, o, inv, 0, kInfinity) & ~3u, 0u);
}

}  // namespace razor
