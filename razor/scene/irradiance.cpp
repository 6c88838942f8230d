#include "razor/scene/irradiance.h"

#include <cmath>

namespace razor {

double unitQuadLightIrradiance(const QuadLight& light, Vec3f p, Vec3f n, int k) {
  const Vec3f ln = light.normal();
  double sum = 0;
  for (int i = 0; i < k; ++i)
    for (int j = 0; j < k; ++j) {
      const Vec3f q = light.corner + light.edge0 * ((i + 0.5f) / k) + light.edge1 * ((j + 0.5f) / k);
      const Vec3f d = q - p;
      const float d2 = dot(d, d);
      if (!(d2 > 0)) continue;
      const Vec3f w = d / std::sqrt(d2);
      sum += std::max(0.f, dot(n, w)) * std::max(0.f, -dot(ln, w)) / d2;
    }
  return sum * light.area() / (double(k) * k);
}

}  // namespace razor
