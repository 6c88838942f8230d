// The (0,2)-sequence of Sobol's first two dimensions (van der Corput in base 2, and Sobol's
// second), randomised by a digital shift (an XOR of each coordinate's bits with a random
// word): every prefix of 2^k points, and every aligned run of 2^k, has exactly one point in
// each elementary interval of area 2^-k (the net property survives the shift), and every
// point is uniform on the unit square. A progressive render draws each half's pixel positions
// from one of these (Renderer::renderToTarget): a pass of any size continues the sequence, so
// the samples so far stay stratified however they were split into passes, which stratified
// sets of one pass at a time are not (Kollig and Keller, "Efficient multidimensional sampling",
// 2002).
#pragma once

#include <cstdint>

namespace razor {

struct Sobol02 {
  static uint32_t reverseBits(uint32_t v) {
    v = ((v >> 1) & 0x55555555u) | ((v & 0x55555555u) << 1);
    v = ((v >> 2) & 0x33333333u) | ((v & 0x33333333u) << 2);
    v = ((v >> 4) & 0x0f0f0f0fu) | ((v & 0x0f0f0f0fu) << 4);
    v = ((v >> 8) & 0x00ff00ffu) | ((v & 0x00ff00ffu) << 8);
    return (v >> 16) | (v << 16);
  }
  // Sobol's second dimension: the generator matrix of Pascal's triangle mod 2, column by column.
  static uint32_t secondDimension(uint32_t index) {
    uint32_t bits = 0;
    for (uint32_t v = 1u << 31; index != 0; index >>= 1, v ^= v >> 1)
      if (index & 1) bits ^= v;
    return bits;
  }
  // The top 24 bits, exactly: a float rounding up could cross an interval's edge, or reach 1.
  static float toUnit(uint32_t bits) { return float(bits >> 8) * 0x1p-24f; }

  // Point `index` of the sequence shifted by (shiftX, shiftY), in [0, 1)^2.
  static void sample(uint32_t index, uint32_t shiftX, uint32_t shiftY, float* u, float* v) {
    *u = toUnit(reverseBits(index) ^ shiftX);
    *v = toUnit(secondDimension(index) ^ shiftY);
  }
};

}  // namespace razor
