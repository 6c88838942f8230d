// The verifier's small tools shared by its cases (verify.cpp) and its engine probe
// (engine_probe.cpp): double-precision vectors for aiming, and a seeded generator whose stream k
// of seed s gives the same numbers on every machine and for every thread count (each ray draws
// from its own stream).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "razor/core/rng.h"
#include "razor/core/vecmath.h"

namespace razor::verify {

struct Vec3d {
  double x = 0, y = 0, z = 0;
  Vec3d() = default;
  Vec3d(double x_, double y_, double z_) : x(x_), y(y_), z(z_) {}
  explicit Vec3d(Vec3f v) : x(v.x), y(v.y), z(v.z) {}
  Vec3d operator+(Vec3d b) const { return {x + b.x, y + b.y, z + b.z}; }
  Vec3d operator-(Vec3d b) const { return {x - b.x, y - b.y, z - b.z}; }
  Vec3d operator*(double s) const { return {x * s, y * s, z * s}; }
  Vec3f toFloat() const { return {float(x), float(y), float(z)}; }
};
inline double dot(Vec3d a, Vec3d b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
inline Vec3d cross(Vec3d a, Vec3d b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
inline double length(Vec3d a) { return std::sqrt(dot(a, a)); }

class Rng {
 public:
  Rng(uint64_t seed, uint64_t stream) : state_(mix64(seed * 0x9e3779b97f4a7c15ULL ^ mix64(stream + 1))) {}
  uint64_t bits() { return mix64(state_ += 0x9e3779b97f4a7c15ULL); }
  double uniform() { return double(bits() >> 11) * 0x1p-53; }
  int below(int n) { return int(uniform() * n) % std::max(n, 1); }
  // A uniform direction.
  Vec3d sphere() {
    const double z = 2 * uniform() - 1, phi = 2 * M_PI * uniform(), r = std::sqrt(std::max(0.0, 1 - z * z));
    return {r * std::cos(phi), r * std::sin(phi), z};
  }
  // Uniform within the cone of half-angle `angle` about unit `axis`.
  Vec3f cone(Vec3f axis, double angle) {
    const double cosMax = std::cos(angle), z = 1 - uniform() * (1 - cosMax), phi = 2 * M_PI * uniform();
    const double r = std::sqrt(std::max(0.0, 1 - z * z));
    Vec3f u, v;
    coordinateSystem(axis, &u, &v);
    return normalize(u * float(r * std::cos(phi)) + v * float(r * std::sin(phi)) + axis * float(z));
  }

 private:
  uint64_t state_;
};

}  // namespace razor::verify
