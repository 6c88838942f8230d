#include "razor/geometry/lod.h"

#include <bit>

namespace razor {

LevelScales::LevelScales(const LevelSet& levels, float micropolygonPixels) : count(levels.count) {
  logE0m = std::log2(levels.e0 / micropolygonPixels);
  for (int l = 0; l < kMaxLevels; ++l) {
    // The scale s at which lambda = l: E_0 / (m 2^l).
    scale[l] = std::ldexp(double(levels.e0) / micropolygonPixels, -l);
    scale2[l] = float(scale[l] * scale[l]);
  }
}

int lodSegments(const Ray& ray, const RayLod& lod, const LevelScales& scales, int fixedLevel, LodSegment* out) {
  if (!(ray.tMax > ray.tMin)) return 0;
  if (fixedLevel >= 0 || scales.count == 1) {
    out[0] = {ray.tMin, ray.tMax, std::max(fixedLevel, 0)};
    return 1;
  }
  if (lod.pinhole && ray.tMin >= 0) {
    // Camera and light rays: the neighbours leave from the same origin, so the scale
    // s(t) = max(s_0, k t) grows with t and lambda falls: level l is crossed at S_l / k.
    const double k = std::sqrt(std::min(double(dot(lod.bx, lod.bx)), double(dot(lod.by, lod.by))));
    const double s0 = std::sqrt(double(lod.originScale2));
    int count = 0;
    double start = ray.tMin;
    // S_l / k = (S_0 / k) 2^-l exactly (a power of two scales without rounding): one division.
    // The crossings grow as l falls; those of the levels above `top` lie before tMin (top is
    // floor(log2(C / tMin)) + 1 or more), and the walk down stops at the first beyond tMax.
    const double C = scales.scale[0] / k;
    int top = scales.count - 2;
    if (start > 0 && std::isfinite(C / start) && C / start > 0) top = std::min(top, std::ilogb(C / start) + 1);
    // C 2^-top, the power of two made from its bits (std::ldexp is a library call per ray).
    double crossing = top >= 0 ? C * std::bit_cast<double>(uint64_t(1023 - top) << 52) : 0.0;
    // Three runs down from `top`, each a prefix of the next (the scales S_l grow as l falls, and
    // so do the crossings): levels whose S_l never exceeds the origin's scale (lambda <= l all
    // along: never crossed), then crossings at or before the start, then those before tMax.
    int l = top;
    if (k > 0) {
      for (; l >= 0 && !(scales.scale[l] > s0); --l) crossing *= 2;
      for (; l >= 0 && !(crossing > start) && crossing < double(ray.tMax); --l) crossing *= 2;
      for (; l >= 0 && crossing < double(ray.tMax); --l, crossing *= 2) {
        // Before the crossing lambda lies in (l, l + 1]: the pair (l, l + 1).
        out[count++] = {float(start), float(crossing), l + 1};
        start = crossing;
      }
    }
    const int last = count > 0 ? out[count - 1].fine - 1
                               : int(std::ceil(lod.lambda(float(std::isfinite(ray.tMax) ? 0.5 * (start + ray.tMax)
                                                                                       : start + std::max(1.0, start)))));
    out[count++] = {float(start), ray.tMax, last};
    return count;
  }
  // In general ceil(lambda) changes only where one of the widths crosses a level's scale
  // S_l = E_0 / (m 2^l), l = 0 .. L - 2: |a + b t|^2 = S_l^2, a quadratic in t.
  double roots[2 * 2 * (kMaxLevels - 1)];
  int n = 0;
  const double tMin = ray.tMin, tMax = ray.tMax;
  for (int d = 0; d < 2; ++d) {
    const Vec3f a = d == 0 ? lod.ax : lod.ay, b = d == 0 ? lod.bx : lod.by;
    const double A = double(b.x) * b.x + double(b.y) * b.y + double(b.z) * b.z;
    const double B = double(a.x) * b.x + double(a.y) * b.y + double(a.z) * b.z;
    const double C0 = double(a.x) * a.x + double(a.y) * a.y + double(a.z) * a.z;
    if (!(A > 0) || !std::isfinite(A) || !std::isfinite(B) || !std::isfinite(C0)) continue;
    // The width's square f(t) = A t^2 + 2 B t + C0 spans [low, high] over (tMin, tMax), so only
    // the levels whose S^2 lies in that span can have a root there: most rays cross a few of the
    // 13 (a shadow ray from a hit point to a light one or two), so the others' square roots are
    // skipped. The span is widened by far more than the rounding of f, disc and the roots, so a
    // level whose computed root would land inside is never skipped (the same roots as before).
    auto f = [&](double t) { return (A * t + 2 * B) * t + C0; };
    const double vertex = -B / A;
    const double atMin = f(tMin), atMax = std::isfinite(tMax) ? f(tMax) : kInfinity;
    const double low = vertex > tMin && vertex < tMax ? C0 - B * B / A : std::min(atMin, atMax);
    const double high = std::max(atMin, atMax);
    const double slack =
        1e-9 * std::max({B * B / A, std::abs(C0), std::abs(atMin), std::isfinite(atMax) ? std::abs(atMax) : 0.0}) +
        1e-300;
    for (int l = 0; l + 1 < scales.count; ++l) {
      const double S = scales.scale[l];
      if (S * S < low - slack || S * S > high + slack) continue;
      const double C = C0 - S * S;
      const double disc = B * B - A * C;
      if (!(disc >= 0)) continue;
      const double q = -(B + std::copysign(std::sqrt(disc), B));
      for (double t : {q / A, q != 0 ? C / q : q / A})
        if (t > tMin && t < tMax) roots[n++] = t;
    }
  }
  std::sort(roots, roots + n);
  n = int(std::unique(roots, roots + n) - roots);
  auto fineLevel = [&](float lambda) { return int(std::ceil(lambda)); };  // lambda is clamped
  auto inside = [](double a, double b) {
    if (std::isfinite(a) && std::isfinite(b)) return 0.5 * (a + b);
    if (std::isfinite(a)) return a + std::max(1.0, std::abs(a));
    if (std::isfinite(b)) return b - std::max(1.0, std::abs(b));
    return 0.0;
  };
  int count = 0;
  double start = tMin;
  for (int k = 0; k <= n; ++k) {
    const double end = k < n ? roots[k] : tMax;
    const int fine = fineLevel(lod.lambda(float(inside(start, end))));
    if (count > 0 && out[count - 1].fine == fine) {
      out[count - 1].t1 = float(end);
    } else {
      out[count++] = {float(start), float(end), fine};
    }
    start = end;
  }
  return count;
}

}  // namespace razor
