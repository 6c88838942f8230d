// The generators' shared tools (internal to razor/scene/generators/): a seeded random source
// whose numbers do not depend on the standard library, a cage builder that shares vertices
// between adjacent faces, lattice boxes, tubes, planes and leaves, materials, lights calibrated
// by their irradiance, camera keys and node keyframes. Each scene's generator has its own file
// beside this one; razor/scene/generators.h is the interface (and says what each scene is).
#pragma once

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "razor/core/error.h"
#include "razor/scene/generators.h"
#include "razor/scene/irradiance.h"

namespace razor::generators {

constexpr int kFrameCount = 60;

// Random numbers -------------------------------------------------------------------------------

// std::mt19937_64's output sequence is fixed by the standard, but the standard distributions'
// is not; numbers are therefore made from the raw engine output by our own arithmetic.
class Random {
 public:
  explicit Random(uint64_t seed) : engine_(seed) {}
  float uniform() { return float(engine_() >> 40) * 0x1p-24f; }  // [0, 1)
  float uniform(float lo, float hi) { return lo + (hi - lo) * uniform(); }
  int index(int n) { return int(((engine_() >> 32) * uint64_t(n)) >> 32); }  // [0, n)
  bool coin() { return (engine_() >> 63) != 0; }
  template <typename T>
  void shuffle(std::vector<T>& v) {
    for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[index(int(i))]);
  }

 private:
  std::mt19937_64 engine_;
};

// Cage building --------------------------------------------------------------------------------

// Collects the quads of one cage. Adjacent faces share vertex indices by construction (grids
// of indices, never by comparing floats), so shared edges are exact and the cage watertight.
class CageBuilder {
 public:
  void reserve(size_t quads) {
    mesh_.restPositions.reserve(quads);
    mesh_.uvs.reserve(quads);
    mesh_.faceVertexCounts.reserve(quads);
    mesh_.faceVertexIndices.reserve(4 * quads);
    mesh_.faceUvIndices.reserve(4 * quads);
  }
  int vertex(Vec3f p) {
    mesh_.restPositions.push_back(p);
    return int(mesh_.restPositions.size()) - 1;
  }
  int uv(Vec2f t) {
    mesh_.uvs.push_back(t);
    return int(mesh_.uvs.size()) - 1;
  }
  Vec3f position(int v) const { return mesh_.restPositions[v]; }
  // Vertex and texture-coordinate indices, counter-clockwise seen from outside.
  void quad(const std::array<int, 4>& v, const std::array<int, 4>& uv) {
    mesh_.faceVertexCounts.push_back(4);
    mesh_.faceVertexIndices.insert(mesh_.faceVertexIndices.end(), v.begin(), v.end());
    mesh_.faceUvIndices.insert(mesh_.faceUvIndices.end(), uv.begin(), uv.end());
  }
  void tag(MeshTag t) { mesh_.tags.push_back(std::move(t)); }
  Mesh finish(std::string name, SubdivisionScheme scheme, int material) {
    mesh_.name = std::move(name);
    mesh_.sourceFile = "generated";
    mesh_.scheme = scheme;
    mesh_.material = material;
    return std::move(mesh_);
  }

 private:
  Mesh mesh_;
};

// One axis of a box lattice: increasing plane coordinates, and a tag per cell (the interval
// between two planes) that says what the cell is (a window, a pier, a mortar joint, ...).
struct LatticeAxis {
  std::vector<float> planes;
  std::vector<int> cellTags;
  explicit LatticeAxis(float start = 0) : planes{start} {}
  LatticeAxis& add(float length, int subdivisions, int tag = 0) {
    const float start = planes.back();
    for (int i = 1; i <= subdivisions; ++i) {
      planes.push_back(i == subdivisions ? start + length : start + length * float(i) / subdivisions);
      cellTags.push_back(tag);
    }
    return *this;
  }
  int cells() const { return int(cellTags.size()); }
  int tag(int cell) const { return cellTags[cell]; }
};

inline LatticeAxis uniformAxis(float lo, float hi, int cells) { return LatticeAxis(lo).add(hi - lo, cells); }

// Faces of a box: 2 * axis + (1 on the positive side).
enum BoxFace { kMinusX, kPlusX, kMinusY, kPlusY, kMinusZ, kPlusZ };

// A closed box whose surface is the lattice of its three axes. A face cell may be recessed
// (moved inwards by the face's depth, with reveal quads joining it to its flush neighbours):
// windows, mortar joints, a roof terrace or a basin. Cells on a face's border are never
// recessed, so the box's edges and corners stay flush and shared. Recessed regions should not
// touch each other only at a corner (a checkerboard), which would make that vertex
// non-manifold; rectangles and joint lines never do.
struct LatticeBox {
  std::array<LatticeAxis, 3> axes;
  std::array<float, 6> recessDepth{};
  // cell[axis] is the cell index along each of the face's two axes; the face's own axis is -1.
  std::function<bool(int face, const std::array<int, 3>& cell)> recessed;
};

// Vertex indices of a lattice box's surface points, flush and recessed (a recessed point lies
// inside one face, so its lattice coordinates name it). Dense arrays rather than a hash map:
// a finely detailed wall welds millions of corners, and hashing them costs cache misses.
class LatticeVertices {
 public:
  LatticeVertices(const LatticeBox& box, CageBuilder& builder) : box_(box), builder_(builder) {
    for (int a = 0; a < 3; ++a) points_[a] = box.axes[a].cells() + 1;
    const size_t count = size_t(points_[0]) * points_[1] * points_[2];
    if (count > (size_t(1) << 28)) throw Error("generated box lattice of {} points is too large", count);
    flush_.assign(count, -1);
    recessed_.assign(count, -1);
  }
  int at(const std::array<int, 3>& l, int face, bool recessed) {
    int& v = (recessed ? recessed_ : flush_)[(size_t(l[0]) * points_[1] + l[1]) * points_[2] + l[2]];
    if (v < 0) {
      Vec3f p(box_.axes[0].planes[l[0]], box_.axes[1].planes[l[1]], box_.axes[2].planes[l[2]]);
      if (recessed) p[face / 2] += face % 2 ? -box_.recessDepth[face] : box_.recessDepth[face];
      v = builder_.vertex(p);
    }
    return v;
  }

 private:
  const LatticeBox& box_;
  CageBuilder& builder_;
  std::array<int, 3> points_;
  std::vector<int> flush_, recessed_;
};

inline void addLatticeFace(const LatticeBox& box, int face, LatticeVertices& vertices, CageBuilder& builder) {
  const int a = face / 2, u = (a + 1) % 3, v = (a + 2) % 3;  // e_u x e_v = e_a
  const bool positive = face % 2 == 1;
  const int plane = positive ? box.axes[a].cells() : 0;
  const int nu = box.axes[u].cells(), nv = box.axes[v].cells();
  const float depth = box.recessDepth[face];

  auto isRecessed = [&](int i, int j) {
    if (!box.recessed || depth == 0 || i <= 0 || j <= 0 || i >= nu - 1 || j >= nv - 1) return false;
    std::array<int, 3> cell;
    cell[a] = -1, cell[u] = i, cell[v] = j;
    return box.recessed(face, cell);
  };
  auto corner = [&](std::array<int, 2> c, bool recessed) {
    std::array<int, 3> l;
    l[a] = plane, l[u] = c[0], l[v] = c[1];
    return vertices.at(l, face, recessed);
  };
  // Texture coordinates: the face's own lattice coordinates, shared by the cells of the face.
  std::vector<int> faceUv((nu + 1) * (nv + 1), -1);
  auto uvPoint = [&](std::array<int, 2> c) {
    return Vec2f{box.axes[u].planes[c[0]], box.axes[v].planes[c[1]]};
  };
  auto uvAt = [&](std::array<int, 2> c) {
    int& t = faceUv[c[1] * (nu + 1) + c[0]];
    if (t < 0) t = builder.uv(uvPoint(c));
    return t;
  };

  for (int j = 0; j < nv; ++j)
    for (int i = 0; i < nu; ++i) {
      const bool recessed = isRecessed(i, j);
      std::array<std::array<int, 2>, 4> c;
      if (positive) c = {{{i, j}, {i + 1, j}, {i + 1, j + 1}, {i, j + 1}}};
      else c = {{{i, j}, {i, j + 1}, {i + 1, j + 1}, {i + 1, j}}};
      builder.quad(
          {corner(c[0], recessed), corner(c[1], recessed), corner(c[2], recessed), corner(c[3], recessed)},
          {uvAt(c[0]), uvAt(c[1]), uvAt(c[2]), uvAt(c[3])});
      if (!recessed) continue;
      // A reveal on each edge towards a flush neighbour. The flush cell runs along the shared
      // edge opposite to this one, so (c0 flush, c1 flush, c1 recessed, c0 recessed) keeps the
      // orientation consistent and faces into the recess.
      for (int k = 0; k < 4; ++k) {
        const auto c0 = c[k], c1 = c[(k + 1) % 4];
        int ni = i, nj = j;
        Vec2f inward{0, 0};
        if (c0[0] == c1[0]) {
          ni = c0[0] == i ? i - 1 : i + 1;
          inward.x = c0[0] == i ? depth : -depth;
        } else {
          nj = c0[1] == j ? j - 1 : j + 1;
          inward.y = c0[1] == j ? depth : -depth;
        }
        if (isRecessed(ni, nj)) continue;
        builder.quad(
            {corner(c0, false), corner(c1, false), corner(c1, true), corner(c0, true)},
            {uvAt(c0), uvAt(c1), builder.uv(uvPoint(c1) + inward), builder.uv(uvPoint(c0) + inward)});
      }
    }
}

inline Mesh buildLatticeBox(const LatticeBox& box, std::string name, SubdivisionScheme scheme, int material) {
  CageBuilder builder;
  const size_t nx = box.axes[0].cells(), ny = box.axes[1].cells(), nz = box.axes[2].cells();
  builder.reserve(2 * (nx * ny + ny * nz + nz * nx));
  LatticeVertices vertices(box, builder);
  for (int face = 0; face < 6; ++face) addLatticeFace(box, face, vertices, builder);
  return builder.finish(std::move(name), scheme, material);
}

// A plain subdivided box between `lo` and `hi`.
inline Mesh buildBox(Vec3f lo, Vec3f hi, std::array<int, 3> cells, std::string name, SubdivisionScheme scheme,
              int material) {
  LatticeBox box;
  for (int a = 0; a < 3; ++a) box.axes[a] = uniformAxis(lo[a], hi[a], cells[a]);
  return buildLatticeBox(box, std::move(name), scheme, material);
}

// A closed tapered tube along +y: `segments` rings of `sides` vertices, each cap a fan of quads
// around a centre vertex (so `sides` must be even).
struct Tube {
  int sides = 8, segments = 4;
  float bottom = 0, height = 1;
  float radiusBottom = 0.5f, radiusTop = 0.5f;
  float topCreaseSharpness = 0;  // > 0: `crease` tags on the top cap's rim edges
};

inline Mesh buildTube(const Tube& t, std::string name, SubdivisionScheme scheme, int material) {
  CageBuilder b;
  std::vector<int> ring((t.segments + 1) * t.sides), sideUv((t.segments + 1) * (t.sides + 1));
  for (int j = 0; j <= t.segments; ++j) {
    const float s = float(j) / t.segments;
    const float r = (1 - s) * t.radiusBottom + s * t.radiusTop;
    for (int k = 0; k <= t.sides; ++k) {
      const float phi = 2 * kPi * k / t.sides;
      if (k < t.sides)
        ring[j * t.sides + k] = b.vertex({r * std::cos(phi), t.bottom + s * t.height, r * std::sin(phi)});
      sideUv[j * (t.sides + 1) + k] = b.uv({float(k) / t.sides, s});  // k = sides: the seam
    }
  }
  auto at = [&](int j, int k) { return ring[j * t.sides + (k % t.sides)]; };
  auto uvAt = [&](int j, int k) { return sideUv[j * (t.sides + 1) + k]; };
  for (int j = 0; j < t.segments; ++j)
    for (int k = 0; k < t.sides; ++k)  // the angle grows clockwise seen from +y
      b.quad({at(j, k), at(j + 1, k), at(j + 1, k + 1), at(j, k + 1)},
             {uvAt(j, k), uvAt(j + 1, k), uvAt(j + 1, k + 1), uvAt(j, k + 1)});
  auto capUv = [&](int v) {
    Vec3f p = b.position(v);
    return b.uv({p.x, p.z});
  };
  const int bottomCentre = b.vertex({0, t.bottom, 0});
  const int topCentre = b.vertex({0, t.bottom + t.height, 0});
  for (int k = 0; k < t.sides; k += 2) {
    const int c = bottomCentre, r0 = at(0, k), r1 = at(0, k + 1), r2 = at(0, k + 2);
    b.quad({c, r0, r1, r2}, {capUv(c), capUv(r0), capUv(r1), capUv(r2)});
    const int d = topCentre, s0 = at(t.segments, k), s1 = at(t.segments, k + 1), s2 = at(t.segments, k + 2);
    b.quad({d, s2, s1, s0}, {capUv(d), capUv(s2), capUv(s1), capUv(s0)});
  }
  if (t.topCreaseSharpness > 0)
    for (int k = 0; k < t.sides; ++k)
      b.tag(MeshTag{"crease", {at(t.segments, k), at(t.segments, k + 1)}, {t.topCreaseSharpness}, {}, 0});
  return b.finish(std::move(name), scheme, material);
}

// A subdivided plane at y = 0 facing +y; uv spans [0,1] (`unitUv`) or is in metres.
inline Mesh buildPlane(float halfX, float halfZ, int nx, int nz, bool unitUv, std::string name, int material) {
  CageBuilder b;
  b.reserve(size_t(nx + 1) * (nz + 1));
  auto at = [&](int i, int j) { return j * (nx + 1) + i; };  // vertex i equals its uv index
  for (int j = 0; j <= nz; ++j)
    for (int i = 0; i <= nx; ++i) {
      const float s = float(i) / nx, t = float(j) / nz;
      const Vec3f p{-halfX + 2 * halfX * s, 0, -halfZ + 2 * halfZ * t};
      b.vertex(p);
      b.uv(unitUv ? Vec2f{s, t} : Vec2f{p.x, p.z});
    }
  for (int j = 0; j < nz; ++j)
    for (int i = 0; i < nx; ++i) {
      const std::array<int, 4> q{at(i, j), at(i, j + 1), at(i + 1, j + 1), at(i + 1, j)};
      b.quad(q, q);
    }
  return b.finish(std::move(name), SubdivisionScheme::Bilinear, material);
}

// A small leaf: a 3 x 2 quad sheet along +x from the stalk, narrow at both ends, bent up along
// its length and cupped across it, placed by `toCluster`.
inline void addLeaf(CageBuilder& b, const Transform& toCluster, float length, float width, float bend) {
  constexpr int kAlong = 3, kAcross = 2;
  int v[kAlong + 1][kAcross + 1], t[kAlong + 1][kAcross + 1];
  for (int i = 0; i <= kAlong; ++i)
    for (int j = 0; j <= kAcross; ++j) {
      const float s = float(i) / kAlong, w = float(j) / kAcross * 2 - 1;
      const float halfWidth = 0.5f * width * (0.3f + 0.7f * std::sin(kPi * (0.15f + 0.7f * s)));
      const Vec3f p{length * s, bend * s * s + 0.15f * width * w * w, halfWidth * w};
      v[i][j] = b.vertex(toCluster.point(p));
      t[i][j] = b.uv({s, float(j) / kAcross});
    }
  for (int i = 0; i < kAlong; ++i)
    for (int j = 0; j < kAcross; ++j)
      b.quad({v[i][j], v[i][j + 1], v[i + 1][j + 1], v[i + 1][j]},
             {t[i][j], t[i][j + 1], t[i + 1][j + 1], t[i + 1][j]});
}

// Materials, lights, cameras, animation ---------------------------------------------------------

inline Material diffuse(std::string name, Vec3f albedo) {
  Material m;
  m.name = std::move(name);
  m.albedo = albedo;
  return m;
}

inline Material schlick(std::string name, Vec3f albedo, float r0, float roughness) {
  Material m = diffuse(std::move(name), albedo);
  m.type = MaterialType::Schlick;
  m.reflectance = Vec3f(r0);
  m.roughness = roughness;
  return m;
}

inline Material mirror(std::string name, Vec3f reflectance) {
  Material m = diffuse(std::move(name), Vec3f(0.f));
  m.type = MaterialType::Mirror;
  m.reflectance = reflectance;
  return m;
}

// Irradiance at `p` on a surface with normal `n` from `light` with unit radiance (unoccluded).
inline float unitIrradiance(const QuadLight& light, Vec3f p, Vec3f n) {
  return float(unitQuadLightIrradiance(light, p, n, 32));
}

// A width x height quad centred at `centre` emitting along `emit`, whose radiance (of the hue
// `colour`) gives irradiance `irradiance` at `reference` on a surface with normal
// `referenceNormal` (zero: facing the light's centre). A Lambertian surface of albedo a then
// reads a / pi * irradiance.
inline QuadLight calibratedQuadLight(Vec3f centre, Vec3f emit, float width, float height, Vec3f colour,
                              float irradiance, Vec3f reference, Vec3f referenceNormal = Vec3f(0.f)) {
  const Vec3f w = normalize(emit);
  const Vec3f helper = std::abs(w.y) < 0.9f ? Vec3f(0, 1, 0) : Vec3f(1, 0, 0);
  const Vec3f e0 = normalize(cross(helper, w)), e1 = cross(w, e0);  // cross(e0, e1) = w
  QuadLight light;
  light.edge0 = e0 * width;
  light.edge1 = e1 * height;
  light.corner = centre - light.edge0 * 0.5f - light.edge1 * 0.5f;
  const Vec3f n = referenceNormal == Vec3f(0.f) ? normalize(centre - reference) : normalize(referenceNormal);
  light.radiance = colour * (irradiance / unitIrradiance(light, reference, n));
  return light;
}

// A direction `elevation` degrees above the horizon, `azimuth` degrees from +z towards +x.
inline Vec3f skyDirection(float elevationDegrees, float azimuthDegrees) {
  const float el = elevationDegrees * kPi / 180, az = azimuthDegrees * kPi / 180;
  return {std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)};
}

// A distant "sun": a square quad at `distance` from `target` towards `towards`, subtending
// about `angularSize` radians, so shadows are soft but directional.
inline QuadLight sunLight(Vec3f target, Vec3f towards, float distance, float angularSize, Vec3f colour,
                   float irradiance) {
  const Vec3f centre = target + normalize(towards) * distance;
  const float side = distance * angularSize;
  return calibratedQuadLight(centre, -towards, side, side, colour, irradiance, target);
}

inline CameraKey cameraKey(float frame, Vec3f eye, Vec3f target, float fovYDegrees) {
  CameraKey k;
  k.frame = frame;
  k.camera.eye = eye;
  k.camera.target = target;
  k.camera.fovYDegrees = fovYDegrees;
  return k;
}

inline Keyframe keyframe(float frame, Vec3f translate, float degrees = 0, Vec3f axis = {0, 1, 0},
                  Vec3f scale = Vec3f(1.f)) {
  Keyframe k;
  k.frame = frame;
  k.translate = translate;
  k.rotateAxis = axis;
  k.rotateDegrees = degrees;
  k.scale = scale;
  return k;
}

// Animates `node` by `keys` and poses it at the first key.
inline void animateNode(Scene& scene, int node, std::vector<Keyframe> keys) {
  NodeAnimation a;
  a.node = node;
  a.keys = std::move(keys);
  scene.nodes[node].local = a.at(a.keys.front().frame);
  scene.nodeAnimations.push_back(std::move(a));
}

inline Transform translate(float x, float y, float z) { return Transform::translate({x, y, z}); }
inline Transform rotateY(float degrees) { return Transform::rotate(degrees, {0, 1, 0}); }

inline void setCommon(Scene& scene, std::string name) {
  scene.name = std::move(name);
  scene.sourcePath = "generated:" + scene.name;
  scene.film = Film{};
  scene.frameCount = kFrameCount;
}

// Poses the finished scene at frame 0 (camera from its path, deformations, world transforms).
inline void finish(Scene& scene) {
  if (!scene.cameraKeys.empty()) scene.camera = scene.cameraKeys.front().camera;
  scene.animate(0);
}


}  // namespace razor::generators
