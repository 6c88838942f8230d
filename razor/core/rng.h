// Counter-based random numbers: every sample is a pure function of (pixel, sample index,
// dimension, seed), so an image does not depend on thread count or tile order.
#pragma once

#include <cstdint>

namespace razor {

// A strong 64-bit mix (the finaliser of SplitMix64 / MurmurHash3).
constexpr uint64_t mix64(uint64_t z) {
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// The sample stream of one (pixel, sample) pair; `dimension` selects independent numbers.
class SampleStream {
 public:
  SampleStream(uint32_t pixelIndex, uint32_t sampleIndex, uint64_t seed = 0)
      : key_(mix64(seed ^ mix64((uint64_t(pixelIndex) << 32) | sampleIndex))) {}

  // A uniform float in [0, 1) for the given dimension.
  float uniform(uint32_t dimension) const {
    uint64_t bits = mix64(key_ + 0x9e3779b97f4a7c15ULL * (uint64_t(dimension) + 1));
    return float(bits >> 40) * 0x1p-24f;
  }
  // The next dimension in sequence, for code that draws numbers one after another.
  float next() { return uniform(counter_++); }
  void skipTo(uint32_t dimension) { counter_ = dimension; }

 private:
  uint64_t key_;
  uint32_t counter_ = 0;
};

// Jittered stratum `index` of an n x m grid over [0,1)^2 (n*m strata).
struct Stratified2D {
  static void sample(uint32_t index, uint32_t nx, uint32_t ny, float jx, float jy, float* u, float* v) {
    uint32_t ix = index % nx, iy = (index / nx) % ny;
    *u = (ix + jx) / nx;
    *v = (iy + jy) / ny;
  }
};

}  // namespace razor
