// W lanes of floats and of int32 comparison results for ray packets (GCC/Clang vector
// extensions: one instruction per step on SSE, AVX2 or AVX-512 for W = 4, 8, 16; a wider W than
// the ISA's becomes two or four instructions). The width is a template parameter, as in Embree,
// so each packet width is compiled for the instruction set of the build.
//
// Casts between F and I (same size) reinterpret the bits, as GCC defines vector casts; they
// cost nothing, where std::bit_cast of a vector wider than the registers goes through memory.
//
// Every operation is the lane-wise IEEE operation of the scalar code it mirrors (the build uses
// -ffp-contract=off), so a packet kernel written step for step like its scalar twin gives the
// same bits in every lane.
#pragma once

#include <bit>
#include <cstdint>
#include <cstring>

#include <immintrin.h>

namespace razor {

namespace detail {
// Apart from Lanes: GCC drops a dependent vector_size attribute inside the class template that
// declares it.
template <int W>
struct LaneTypes {
  typedef float F __attribute__((vector_size(4 * W)));
  typedef int32_t I __attribute__((vector_size(4 * W)));
};
}  // namespace detail

template <int W>
struct Lanes {
  static_assert(W == 4 || W == 8 || W == 16, "packet widths are 4, 8 or 16 lanes");
  using F = typename detail::LaneTypes<W>::F;
  using I = typename detail::LaneTypes<W>::I;
  using Mask = uint32_t;  // bit i: lane i
#if defined(__AVX512F__)
  static constexpr bool kNative = W <= 16;
#elif defined(__AVX__)
  static constexpr bool kNative = W <= 8;
#else
  static constexpr bool kNative = W <= 4;
#endif

  static F load(const float* x) {
    F v;
    std::memcpy(&v, x, sizeof v);
    return v;
  }
  static void store(float* x, F v) { std::memcpy(x, &v, sizeof v); }
  static F splat(float x) { return F{} + x; }
  // Bit i set where lane i of the comparison result (all ones or zero) is true: the sign bits,
  // one movemask instruction where the ISA has one (this runs at every node a packet visits).
  static Mask mask(I v) {
#if defined(__AVX512F__)
    if constexpr (W == 16) return Mask(_mm512_cmplt_epi32_mask(std::bit_cast<__m512i>(v), _mm512_setzero_si512()));
#endif
#if defined(__AVX__)
    if constexpr (W == 8) return Mask(_mm256_movemask_ps(std::bit_cast<__m256>(v)));
    if constexpr (W == 16) {
      typename detail::LaneTypes<8>::I half[2];
      std::memcpy(half, &v, sizeof v);
      return Lanes<8>::mask(half[0]) | Lanes<8>::mask(half[1]) << 8;
    }
#endif
#if defined(__SSE__)
    if constexpr (W == 4) return Mask(_mm_movemask_ps(std::bit_cast<__m128>(v)));
#endif
    Mask m = 0;
    for (int i = 0; i < W; ++i) m |= Mask(v[i] & 1) << i;
    return m;
  }
  // All ones in the lanes of `m`.
  static I fromMask(Mask m) {
    I lane;
    for (int i = 0; i < W; ++i) lane[i] = i;
    return ((I{} + int32_t(m)) >> lane & 1) != 0;
  }
  // cond ? a : b lane by lane (cond all ones or zero per lane). Within the ISA's registers a
  // vector ?: is one blend instruction; wider (16 lanes on AVX2) GCC lowers ?: lane by lane
  // through memory, so there bit operations, which split into register-wide halves.
  static F select(I cond, F a, F b) {
    if constexpr (kNative) return cond ? a : b;
    else return F(((I)a & cond) | ((I)b & ~cond));
  }
  static I select(I cond, I a, I b) {
    if constexpr (kNative) return cond ? a : b;
    else return (a & cond) | (b & ~cond);
  }
  // std::max(a, b) and std::min(a, b) lane by lane, NaN handling included: (a < b) ? b : a.
  static F max(F a, F b) { return select(a < b, b, a); }
  static F min(F a, F b) { return select(b < a, b, a); }
  static F abs(F a) { return F((I)a & 0x7fffffff); }
  // std::sqrt lane by lane (correctly rounded, as the scalar one).
  static F sqrt(F x) {
#if defined(__AVX512F__)
    if constexpr (W == 16) return std::bit_cast<F>(_mm512_sqrt_ps(std::bit_cast<__m512>(x)));
#endif
#if defined(__AVX__)
    if constexpr (W == 8) return std::bit_cast<F>(_mm256_sqrt_ps(std::bit_cast<__m256>(x)));
#endif
#if defined(__SSE__)
    if constexpr (W == 4) return std::bit_cast<F>(_mm_sqrt_ps(std::bit_cast<__m128>(x)));
#endif
    F r;
    for (int i = 0; i < W; ++i) r[i] = __builtin_sqrtf(x[i]);
    return r;
  }
  // Lane-wise fastLog2 (core/vecmath.h) for positive, finite, normal x: the same bits.
  static F fastLog2(F x) {
    const I bits = (I)x;
    const F exponent = __builtin_convertvector((bits >> 23) - 127, F);
    const F t = F((bits & 0x007fffff) | 0x3f800000) - 1.f;
    const F p = t * (1.44251704f + t * (-0.717898369f + t * (0.456894159f + t * (-0.277365059f +
                t * (0.121914141f + t * -0.0260663014f)))));
    return exponent + p;
  }
};

}  // namespace razor
