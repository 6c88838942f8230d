// Vectors, points, boxes and affine transforms in single precision.
#pragma once

#include <algorithm>
#include <bit>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <limits>

namespace razor {

constexpr float kPi = 3.14159265358979323846f;
constexpr float kInfinity = std::numeric_limits<float>::infinity();

// gamma(n) bounds the relative error of n floating-point operations (pbrt-v4, 6.8).
constexpr float gamma(int n) {
  constexpr float eps = std::numeric_limits<float>::epsilon() * 0.5f;
  return (n * eps) / (1 - n * eps);
}

// log2 of a positive, finite, normal x to within 5e-6 (a degree-6 polynomial on the mantissa),
// exact at powers of two; for hot paths that need a smooth logarithm, not the correctly rounded
// one (the geomorph weights: one per vertex per ray). Returns NaN for x <= 0 or NaN, like log2.
inline float fastLog2(float x) {
  if (!(x > 0) || !std::isfinite(x) || x < std::numeric_limits<float>::min()) return std::log2(x);
  const uint32_t bits = std::bit_cast<uint32_t>(x);
  const int exponent = int(bits >> 23) - 127;
  const float t = std::bit_cast<float>((bits & 0x007fffffu) | 0x3f800000u) - 1;  // mantissa - 1
  const float p = t * (1.44251704f + t * (-0.717898369f + t * (0.456894159f + t * (-0.277365059f +
                  t * (0.121914141f + t * -0.0260663014f)))));
  return float(exponent) + p;
}

inline float nextFloatUp(float v) {
  if (std::isinf(v) && v > 0) return v;
  if (v == -0.f) v = 0.f;
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  bits = v >= 0 ? bits + 1 : bits - 1;
  std::memcpy(&v, &bits, 4);
  return v;
}

inline float nextFloatDown(float v) {
  if (std::isinf(v) && v < 0) return v;
  if (v == 0.f) v = -0.f;
  uint32_t bits;
  std::memcpy(&bits, &v, 4);
  bits = v > 0 ? bits - 1 : bits + 1;
  std::memcpy(&v, &bits, 4);
  return v;
}

struct Vec3f {
  float x = 0, y = 0, z = 0;
  constexpr Vec3f() = default;
  constexpr Vec3f(float x_, float y_, float z_) : x(x_), y(y_), z(z_) {}
  constexpr explicit Vec3f(float v) : x(v), y(v), z(v) {}
  constexpr float operator[](int i) const { return i == 0 ? x : (i == 1 ? y : z); }
  constexpr float& operator[](int i) { return i == 0 ? x : (i == 1 ? y : z); }
  constexpr Vec3f operator+(Vec3f b) const { return {x + b.x, y + b.y, z + b.z}; }
  constexpr Vec3f operator-(Vec3f b) const { return {x - b.x, y - b.y, z - b.z}; }
  constexpr Vec3f operator-() const { return {-x, -y, -z}; }
  constexpr Vec3f operator*(float s) const { return {x * s, y * s, z * s}; }
  constexpr Vec3f operator*(Vec3f b) const { return {x * b.x, y * b.y, z * b.z}; }
  constexpr Vec3f operator/(float s) const { return {x / s, y / s, z / s}; }
  constexpr Vec3f& operator+=(Vec3f b) { x += b.x; y += b.y; z += b.z; return *this; }
  constexpr Vec3f& operator-=(Vec3f b) { x -= b.x; y -= b.y; z -= b.z; return *this; }
  constexpr Vec3f& operator*=(float s) { x *= s; y *= s; z *= s; return *this; }
  constexpr bool operator==(const Vec3f& b) const = default;
};

constexpr Vec3f operator*(float s, Vec3f v) { return v * s; }
constexpr float dot(Vec3f a, Vec3f b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
constexpr Vec3f cross(Vec3f a, Vec3f b) {
  return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x};
}
inline float length(Vec3f v) { return std::sqrt(dot(v, v)); }
inline float distance(Vec3f a, Vec3f b) { return length(a - b); }
inline Vec3f normalize(Vec3f v) { return v / length(v); }
inline Vec3f abs(Vec3f v) { return {std::abs(v.x), std::abs(v.y), std::abs(v.z)}; }
inline Vec3f min(Vec3f a, Vec3f b) { return {std::min(a.x, b.x), std::min(a.y, b.y), std::min(a.z, b.z)}; }
inline Vec3f max(Vec3f a, Vec3f b) { return {std::max(a.x, b.x), std::max(a.y, b.y), std::max(a.z, b.z)}; }
inline float maxComponent(Vec3f v) { return std::max(v.x, std::max(v.y, v.z)); }
inline int maxDimension(Vec3f v) { return (v.x > v.y) ? (v.x > v.z ? 0 : 2) : (v.y > v.z ? 1 : 2); }
inline bool isFinite(Vec3f v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }
constexpr Vec3f lerp(float t, Vec3f a, Vec3f b) { return a * (1 - t) + b * t; }

// An orthonormal basis around a unit vector n (Duff et al. 2017).
inline void coordinateSystem(Vec3f n, Vec3f* s, Vec3f* t) {
  float sign = std::copysign(1.f, n.z);
  float a = -1 / (sign + n.z);
  float b = n.x * n.y * a;
  *s = {1 + sign * n.x * n.x * a, sign * b, -sign * n.x};
  *t = {b, sign + n.y * n.y * a, -n.y};
}

// A unit vector in 32 bits: its octahedral map (the octahedron |x| + |y| + |z| = 1, its lower
// half folded out over the square's corners) with each coordinate a 16-bit signed fraction.
// The direction comes back within 1e-4 rad (6.3e-5 at worst over the sphere: PackedNormal
// test); a lattice's shading normals are stored so (a third of the 12 bytes of a Vec3f).
struct PackedNormal {
  uint32_t bits = 0;

  static PackedNormal pack(Vec3f n) {
    const float l1 = std::abs(n.x) + std::abs(n.y) + std::abs(n.z);
    float u = l1 > 0 ? n.x / l1 : 0, v = l1 > 0 ? n.y / l1 : 0;
    if (n.z < 0) {
      const float fu = (1 - std::abs(v)) * (u >= 0 ? 1.f : -1.f), fv = (1 - std::abs(u)) * (v >= 0 ? 1.f : -1.f);
      u = fu, v = fv;
    }
    return {quantize(u) | (quantize(v) << 16)};
  }
  Vec3f unpack() const {
    const float u = float(int16_t(uint16_t(bits))) / 32767.f, v = float(int16_t(uint16_t(bits >> 16))) / 32767.f;
    Vec3f n(u, v, 1 - std::abs(u) - std::abs(v));
    if (n.z < 0) {
      n.x = (1 - std::abs(v)) * (u >= 0 ? 1.f : -1.f);
      n.y = (1 - std::abs(u)) * (v >= 0 ? 1.f : -1.f);
    }
    return normalize(n);
  }
  bool operator==(const PackedNormal&) const = default;

 private:
  static uint32_t quantize(float f) {
    return uint32_t(uint16_t(int16_t(std::lround(std::clamp(f, -1.f, 1.f) * 32767.f))));
  }
};

struct Vec2f {
  float x = 0, y = 0;
  constexpr Vec2f operator+(Vec2f b) const { return {x + b.x, y + b.y}; }
  constexpr Vec2f operator-(Vec2f b) const { return {x - b.x, y - b.y}; }
  constexpr Vec2f operator*(float s) const { return {x * s, y * s}; }
  constexpr bool operator==(const Vec2f& b) const = default;
};

// An axis-aligned box; empty boxes have lower > upper.
struct Bounds3f {
  Vec3f lower{kInfinity}, upper{-kInfinity};
  constexpr Bounds3f() = default;
  constexpr Bounds3f(Vec3f lo, Vec3f hi) : lower(lo), upper(hi) {}
  explicit Bounds3f(Vec3f p) : lower(p), upper(p) {}
  bool empty() const { return lower.x > upper.x || lower.y > upper.y || lower.z > upper.z; }
  void extend(Vec3f p) { lower = min(lower, p); upper = max(upper, p); }
  void extend(const Bounds3f& b) { lower = min(lower, b.lower); upper = max(upper, b.upper); }
  Vec3f diagonal() const { return upper - lower; }
  Vec3f center() const { return (lower + upper) * 0.5f; }
  float surfaceArea() const {
    if (empty()) return 0;
    Vec3f d = diagonal();
    return 2 * (d.x * d.y + d.y * d.z + d.z * d.x);
  }
  bool overlaps(const Bounds3f& b) const {
    return lower.x <= b.upper.x && upper.x >= b.lower.x && lower.y <= b.upper.y &&
           upper.y >= b.lower.y && lower.z <= b.upper.z && upper.z >= b.lower.z;
  }
  bool contains(Vec3f p) const {
    return p.x >= lower.x && p.x <= upper.x && p.y >= lower.y && p.y <= upper.y &&
           p.z >= lower.z && p.z <= upper.z;
  }
  // Grows the box by a relative and an absolute margin, so rounding in traversal cannot let a
  // ray slip past geometry the box holds.
  Bounds3f conservative() const {
    Vec3f margin = max(abs(lower), abs(upper)) * (4 * gamma(3));
    return {lower - margin, upper + margin};
  }
};

inline Bounds3f unite(Bounds3f a, const Bounds3f& b) { a.extend(b); return a; }
inline Bounds3f intersectBounds(const Bounds3f& a, const Bounds3f& b) {
  return {max(a.lower, b.lower), min(a.upper, b.upper)};
}

// Row-major affine transform: the last row is implicitly (0 0 0 1).
struct Transform {
  float m[3][4] = {{1, 0, 0, 0}, {0, 1, 0, 0}, {0, 0, 1, 0}};

  static Transform translate(Vec3f t) {
    Transform x;
    x.m[0][3] = t.x; x.m[1][3] = t.y; x.m[2][3] = t.z;
    return x;
  }
  static Transform scale(Vec3f s) {
    Transform x;
    x.m[0][0] = s.x; x.m[1][1] = s.y; x.m[2][2] = s.z;
    return x;
  }
  // Rotation by `degrees` about `axis` (right-handed).
  static Transform rotate(float degrees, Vec3f axis) {
    Vec3f a = normalize(axis);
    float r = degrees * kPi / 180, s = std::sin(r), c = std::cos(r);
    Transform x;
    x.m[0][0] = a.x * a.x + (1 - a.x * a.x) * c;
    x.m[0][1] = a.x * a.y * (1 - c) - a.z * s;
    x.m[0][2] = a.x * a.z * (1 - c) + a.y * s;
    x.m[1][0] = a.x * a.y * (1 - c) + a.z * s;
    x.m[1][1] = a.y * a.y + (1 - a.y * a.y) * c;
    x.m[1][2] = a.y * a.z * (1 - c) - a.x * s;
    x.m[2][0] = a.x * a.z * (1 - c) - a.y * s;
    x.m[2][1] = a.y * a.z * (1 - c) + a.x * s;
    x.m[2][2] = a.z * a.z + (1 - a.z * a.z) * c;
    return x;
  }
  Transform operator*(const Transform& b) const {
    Transform r;
    for (int i = 0; i < 3; ++i)
      for (int j = 0; j < 4; ++j) {
        r.m[i][j] = m[i][0] * b.m[0][j] + m[i][1] * b.m[1][j] + m[i][2] * b.m[2][j] +
                    (j == 3 ? m[i][3] : 0.f);
      }
    return r;
  }
  Vec3f point(Vec3f p) const {
    return {m[0][0] * p.x + m[0][1] * p.y + m[0][2] * p.z + m[0][3],
            m[1][0] * p.x + m[1][1] * p.y + m[1][2] * p.z + m[1][3],
            m[2][0] * p.x + m[2][1] * p.y + m[2][2] * p.z + m[2][3]};
  }
  Vec3f vector(Vec3f v) const {
    return {m[0][0] * v.x + m[0][1] * v.y + m[0][2] * v.z,
            m[1][0] * v.x + m[1][1] * v.y + m[1][2] * v.z,
            m[2][0] * v.x + m[2][1] * v.y + m[2][2] * v.z};
  }
  // Normals transform by the inverse transpose of the linear part, times its determinant (the
  // cofactor matrix): unnormalized, and flipped by a mirror as winding-derived normals are.
  Vec3f normal(Vec3f n) const;
  // How far a unit vector can move along each world axis under the linear part: a per-axis
  // bound for offsets of bounded length given in object space (displacement pads).
  Vec3f axisReach() const;
  Bounds3f bounds(const Bounds3f& b) const;
  bool isIdentity() const;
  // Component-wise blend of two transforms (for keyframes that do not rotate much).
  static Transform lerp(float t, const Transform& a, const Transform& b);
};

}  // namespace razor
