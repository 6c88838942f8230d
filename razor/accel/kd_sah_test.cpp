#include "razor/accel/kd_sah.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

namespace razor::kd {
namespace {

// The scan build's branch-free plane counts are the binary searches they replace, for every
// kind of value an item's bound can be: between planes, on a plane, on a repeated plane, beyond
// both ends, infinite and NaN, for plane counts around the vector width.
TEST(SamplePlanes, CountsAreTheBinarySearches) {
  std::mt19937 rng(7);
  const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
  for (int m = 1; m <= 30; ++m) {
    std::vector<float> S(static_cast<size_t>(m));
    std::uniform_real_distribution<float> u(-10.f, 10.f);
    for (float& s : S) s = u(rng);
    if (m > 3) S[1] = S[2];  // a repeated plane (rounded samples of a box a few ulps wide)
    std::sort(S.begin(), S.end());
    const SamplePlanes planes(S);
    std::vector<float> probes = {inf, -inf, nan, 0.f, -0.f, S.front(), S.back(), std::nextafter(S.front(), -inf),
                                 std::nextafter(S.back(), inf)};
    for (float s : S) probes.insert(probes.end(), {s, std::nextafter(s, -inf), std::nextafter(s, inf)});
    for (int k = 0; k < 200; ++k) probes.push_back(u(rng) * 1.2f);
    for (float x : probes) {
      const size_t upper = size_t(std::upper_bound(S.begin(), S.end(), x) - S.begin());
      const size_t lower = size_t(std::lower_bound(S.begin(), S.end(), x) - S.begin());
      ASSERT_EQ(planes.notAbove(x), upper) << "m " << m << " x " << x;
      ASSERT_EQ(planes.below(x), lower) << "m " << m << " x " << x;
    }
  }
}

}  // namespace
}  // namespace razor::kd
