#include "razor/core/sobol02.h"

#include <gtest/gtest.h>

#include <vector>

namespace razor {

// The net property: any 2^k consecutive points from a multiple of 2^k, shifted or not, put
// exactly one point in each elementary interval [a 2^-j, (a+1) 2^-j) x [b 2^-(k-j), (b+1)
// 2^-(k-j)), for every split j of k. Jittered strata of one set would pass only one split.
TEST(Sobol02, AlignedRunsOfPowersOfTwoAreNetsForEveryShift) {
  for (auto [shiftX, shiftY] : {std::pair{0u, 0u}, std::pair{0x9e3779b9u, 0x7f4a7c15u}}) {
    for (int k = 0; k <= 8; ++k) {
      const uint32_t n = 1u << k;
      for (uint32_t start : {0u, n, 5 * n}) {
        for (int j = 0; j <= k; ++j) {
          std::vector<int> count(n, 0);
          for (uint32_t i = start; i < start + n; ++i) {
            float u, v;
            Sobol02::sample(i, shiftX, shiftY, &u, &v);
            ASSERT_GE(u, 0.f);
            ASSERT_LT(u, 1.f);
            ASSERT_LT(v, 1.f);
            const uint32_t a = uint32_t(u * float(1u << j)), b = uint32_t(v * float(1u << (k - j)));
            ++count[a * (1u << (k - j)) + b];
          }
          for (int c : count) ASSERT_EQ(c, 1) << "k " << k << " split " << j << " start " << start;
        }
      }
    }
  }
}

// Against the closed form of the first points: van der Corput 0, 1/2, 1/4, 3/4; Sobol's second
// dimension 0, 1/2, 3/4, 1/4.
TEST(Sobol02, FirstPointsAreTheKnownOnes) {
  const float expected[4][2] = {{0, 0}, {0.5f, 0.5f}, {0.25f, 0.75f}, {0.75f, 0.25f}};
  for (uint32_t i = 0; i < 4; ++i) {
    float u, v;
    Sobol02::sample(i, 0, 0, &u, &v);
    EXPECT_EQ(u, expected[i][0]) << i;
    EXPECT_EQ(v, expected[i][1]) << i;
  }
}

}  // namespace razor
