#include "razor/scene/generators.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <functional>
#include <map>
#include <random>
#include <utility>

#include "razor/core/error.h"
#include "razor/scene/irradiance.h"

namespace razor {
namespace {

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

LatticeAxis uniformAxis(float lo, float hi, int cells) { return LatticeAxis(lo).add(hi - lo, cells); }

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

void addLatticeFace(const LatticeBox& box, int face, LatticeVertices& vertices, CageBuilder& builder) {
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

Mesh buildLatticeBox(const LatticeBox& box, std::string name, SubdivisionScheme scheme, int material) {
  CageBuilder builder;
  const size_t nx = box.axes[0].cells(), ny = box.axes[1].cells(), nz = box.axes[2].cells();
  builder.reserve(2 * (nx * ny + ny * nz + nz * nx));
  LatticeVertices vertices(box, builder);
  for (int face = 0; face < 6; ++face) addLatticeFace(box, face, vertices, builder);
  return builder.finish(std::move(name), scheme, material);
}

// A plain subdivided box between `lo` and `hi`.
Mesh buildBox(Vec3f lo, Vec3f hi, std::array<int, 3> cells, std::string name, SubdivisionScheme scheme,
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

Mesh buildTube(const Tube& t, std::string name, SubdivisionScheme scheme, int material) {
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
Mesh buildPlane(float halfX, float halfZ, int nx, int nz, bool unitUv, std::string name, int material) {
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
void addLeaf(CageBuilder& b, const Transform& toCluster, float length, float width, float bend) {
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

Material diffuse(std::string name, Vec3f albedo) {
  Material m;
  m.name = std::move(name);
  m.albedo = albedo;
  return m;
}

Material schlick(std::string name, Vec3f albedo, float r0, float roughness) {
  Material m = diffuse(std::move(name), albedo);
  m.type = MaterialType::Schlick;
  m.reflectance = Vec3f(r0);
  m.roughness = roughness;
  return m;
}

Material mirror(std::string name, Vec3f reflectance) {
  Material m = diffuse(std::move(name), Vec3f(0.f));
  m.type = MaterialType::Mirror;
  m.reflectance = reflectance;
  return m;
}

// Irradiance at `p` on a surface with normal `n` from `light` with unit radiance (unoccluded).
float unitIrradiance(const QuadLight& light, Vec3f p, Vec3f n) {
  return float(unitQuadLightIrradiance(light, p, n, 32));
}

// A width x height quad centred at `centre` emitting along `emit`, whose radiance (of the hue
// `colour`) gives irradiance `irradiance` at `reference` on a surface with normal
// `referenceNormal` (zero: facing the light's centre). A Lambertian surface of albedo a then
// reads a / pi * irradiance.
QuadLight calibratedQuadLight(Vec3f centre, Vec3f emit, float width, float height, Vec3f colour,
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
Vec3f skyDirection(float elevationDegrees, float azimuthDegrees) {
  const float el = elevationDegrees * kPi / 180, az = azimuthDegrees * kPi / 180;
  return {std::cos(el) * std::sin(az), std::sin(el), std::cos(el) * std::cos(az)};
}

// A distant "sun": a square quad at `distance` from `target` towards `towards`, subtending
// about `angularSize` radians, so shadows are soft but directional.
QuadLight sunLight(Vec3f target, Vec3f towards, float distance, float angularSize, Vec3f colour,
                   float irradiance) {
  const Vec3f centre = target + normalize(towards) * distance;
  const float side = distance * angularSize;
  return calibratedQuadLight(centre, -towards, side, side, colour, irradiance, target);
}

CameraKey cameraKey(float frame, Vec3f eye, Vec3f target, float fovYDegrees) {
  CameraKey k;
  k.frame = frame;
  k.camera.eye = eye;
  k.camera.target = target;
  k.camera.fovYDegrees = fovYDegrees;
  return k;
}

Keyframe keyframe(float frame, Vec3f translate, float degrees = 0, Vec3f axis = {0, 1, 0},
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
void animateNode(Scene& scene, int node, std::vector<Keyframe> keys) {
  NodeAnimation a;
  a.node = node;
  a.keys = std::move(keys);
  scene.nodes[node].local = a.at(a.keys.front().frame);
  scene.nodeAnimations.push_back(std::move(a));
}

Transform translate(float x, float y, float z) { return Transform::translate({x, y, z}); }
Transform rotateY(float degrees) { return Transform::rotate(degrees, {0, 1, 0}); }

void setCommon(Scene& scene, std::string name) {
  scene.name = std::move(name);
  scene.sourcePath = "generated:" + scene.name;
  scene.film = Film{};
  scene.frameCount = kFrameCount;
}

// Poses the finished scene at frame 0 (camera from its path, deformations, world transforms).
void finish(Scene& scene) {
  if (!scene.cameraKeys.empty()) scene.camera = scene.cameraKeys.front().camera;
  scene.animate(0);
}

// Courtyard -------------------------------------------------------------------------------------

namespace courtyard {

constexpr float kPitch = 48;  // courtyard to courtyard
constexpr float kInner = 13.5f;  // half-width of the open square
constexpr float kBlockLength = 11;  // along the square's side
constexpr float kBlockDepth = 8;
constexpr float kFloorHeight = 3;
constexpr int kGroundCells = 35;  // per side of a courtyard's ground tile
constexpr int kOccupants = 6;

enum CellTag { kPier, kWindow, kBorder, kBase, kParapet };

// One building: a closed cage with recessed windows on all four sides and a roof terrace
// behind a parapet. Local frame: centred on x and z, standing on y = 0 (sunk 0.1 m), its
// courtyard side facing -z.
Mesh buildingShell(int floors, std::string name, int material) {
  LatticeBox box;
  LatticeAxis x(-kBlockLength / 2);
  x.add(0.3f, 1, kBorder).add(0.6f, 1, kPier);
  for (int w = 0; w < 5; ++w) x.add(1.2f, 1, kWindow).add(w < 4 ? 0.8f : 0.6f, 1, kPier);
  x.add(0.3f, 1, kBorder);
  LatticeAxis z(-kBlockDepth / 2);
  z.add(0.3f, 1, kBorder).add(1.1f, 1, kPier).add(1.2f, 1, kWindow).add(2.8f, 2, kPier);
  z.add(1.2f, 1, kWindow).add(1.1f, 1, kPier).add(0.3f, 1, kBorder);
  LatticeAxis y(-0.1f);
  y.add(0.1f, 1, kBase);
  for (int f = 0; f < floors; ++f) y.add(0.9f, 1, kPier).add(1.5f, 1, kWindow).add(0.6f, 1, kPier);
  y.add(0.5f, 1, kParapet);
  box.axes = {x, y, z};
  box.recessDepth = {0.25f, 0.25f, 0, 0.4f, 0.25f, 0.25f};
  box.recessed = [&box](int face, const std::array<int, 3>& c) {
    const auto& ax = box.axes;
    if (face == kPlusY) return ax[0].tag(c[0]) != kBorder && ax[2].tag(c[2]) != kBorder;  // terrace
    if (face == kMinusY) return false;
    const int along = face / 2 == 0 ? ax[2].tag(c[2]) : ax[0].tag(c[0]);
    return along == kWindow && ax[1].tag(c[1]) == kWindow;
  };
  return buildLatticeBox(box, std::move(name), SubdivisionScheme::Bilinear, material);
}

// The stone basin of the pool (its water is a separate mirror box inside the recess).
Mesh poolBasin(int material) {
  LatticeBox box;
  box.axes[0] = LatticeAxis(-4.5f).add(0.4f, 1, kBorder).add(8.2f, 8).add(0.4f, 1, kBorder);
  box.axes[1] = uniformAxis(-0.05f, 0.45f, 1);
  box.axes[2] = LatticeAxis(-3).add(0.4f, 1, kBorder).add(5.2f, 5).add(0.4f, 1, kBorder);
  box.recessDepth[kPlusY] = 0.3f;
  box.recessed = [](int face, const std::array<int, 3>&) { return face == kPlusY; };
  return buildLatticeBox(box, "courtyard/pool_basin", SubdivisionScheme::Bilinear, material);
}

struct Shared {
  std::vector<int> plasters;  // materials
  std::vector<int> shirts, trousers, skins;
  int ground = -1, basin = -1, water = -1, column = -1, porticoRoof = -1;  // meshes
  std::map<std::pair<int, int>, int> shells;  // (floors, material) -> mesh
  std::map<int, int> bodyBoxes;  // material -> unit box mesh
};

void addMaterials(Scene& scene, Shared& s) {
  const Vec3f plasters[] = {
      {0.72f, 0.62f, 0.48f}, {0.62f, 0.45f, 0.36f}, {0.68f, 0.68f, 0.62f}, {0.55f, 0.52f, 0.42f}};
  for (size_t i = 0; i < std::size(plasters); ++i)
    s.plasters.push_back(scene.addMaterial(diffuse(fmt::format("plaster_{}", i), plasters[i])));
  const Vec3f shirts[] = {{0.6f, 0.1f, 0.1f},
                          {0.1f, 0.25f, 0.6f},
                          {0.8f, 0.7f, 0.2f},
                          {0.2f, 0.5f, 0.25f},
                          {0.75f, 0.75f, 0.75f}};
  for (size_t i = 0; i < std::size(shirts); ++i)
    s.shirts.push_back(scene.addMaterial(diffuse(fmt::format("shirt_{}", i), shirts[i])));
  const Vec3f trousers[] = {{0.1f, 0.1f, 0.15f}, {0.3f, 0.25f, 0.2f}, {0.2f, 0.25f, 0.4f}};
  for (size_t i = 0; i < std::size(trousers); ++i)
    s.trousers.push_back(scene.addMaterial(diffuse(fmt::format("trousers_{}", i), trousers[i])));
  const Vec3f skins[] = {{0.8f, 0.6f, 0.5f}, {0.55f, 0.38f, 0.28f}, {0.35f, 0.22f, 0.15f}};
  for (size_t i = 0; i < std::size(skins); ++i)
    s.skins.push_back(scene.addMaterial(schlick(fmt::format("skin_{}", i), skins[i], 0.03f, 0.5f)));
}

void addSharedMeshes(Scene& scene, Shared& s) {
  const int paving = scene.addMaterial(diffuse("paving", {0.4f, 0.38f, 0.35f}));
  const int stone = scene.addMaterial(diffuse("basin_stone", {0.5f, 0.5f, 0.48f}));
  const int water = scene.addMaterial(mirror("pool_water", {0.8f, 0.85f, 0.9f}));
  const int marble = scene.addMaterial(schlick("polished_stone", {0.75f, 0.73f, 0.7f}, 0.04f, 0.15f));
  const float half = kPitch / 2;
  s.ground =
      scene.addMesh(buildPlane(half, half, kGroundCells, kGroundCells, false, "courtyard/ground", paving));
  s.basin = scene.addMesh(poolBasin(stone));
  s.water = scene.addMesh(buildBox({-4.08f, 0.16f, -2.58f}, {4.08f, 0.36f, 2.58f}, {1, 1, 1},
                                   "courtyard/pool_water", SubdivisionScheme::Bilinear, water));
  Tube column;
  column.sides = 8, column.segments = 4, column.bottom = -0.05f, column.height = 3.65f;
  column.radiusBottom = 0.24f, column.radiusTop = 0.2f;
  s.column = scene.addMesh(buildTube(column, "courtyard/column", SubdivisionScheme::Bilinear, marble));
  s.porticoRoof =
      scene.addMesh(buildBox({-5.3f, 3.55f, -6.5f}, {5.3f, 3.9f, -3.9f}, {8, 1, 2}, "courtyard/portico_roof",
                             SubdivisionScheme::Bilinear, s.plasters[2]));
}

int shellMesh(Scene& scene, Shared& s, int floors, int material) {
  auto [it, inserted] = s.shells.try_emplace({floors, material}, -1);
  if (inserted)
    it->second = scene.addMesh(
        buildingShell(floors, fmt::format("courtyard/building_f{}_m{}", floors, material), material));
  return it->second;
}

// A unit box x, z in [-0.5, 0.5], y in [-1, 0]: its pivot is the middle of its top, where a
// limb hangs from its joint.
int bodyBox(Scene& scene, Shared& s, int material) {
  auto [it, inserted] = s.bodyBoxes.try_emplace(material, -1);
  if (inserted)
    it->second = scene.addMesh(buildBox({-0.5f, -1, -0.5f}, {0.5f, 0, 0.5f}, {1, 1, 1},
                                        fmt::format("courtyard/body_m{}", material),
                                        SubdivisionScheme::Bilinear, material));
  return it->second;
}

// The eight buildings of a courtyard: centre and turn so that local -z faces the square.
struct Placement {
  float x, z, yaw;
  int side;  // 0 north/south, 1 east/west
};
std::array<Placement, 8> buildingPlacements() {
  const float c = kInner + kBlockDepth / 2, o = 2.5f + kBlockLength / 2;  // gates 5 m wide
  return {{{-o, c, 0, 0},
           {o, c, 0, 0},
           {-o, -c, 180, 0},
           {o, -c, 180, 0},
           {c, -o, 90, 1},
           {c, o, 90, 1},
           {-c, -o, -90, 1},
           {-c, o, -90, 1}}};
}

void addPortico(Scene& scene, const Shared& s, int building) {
  const int portico = scene.addNode(building, "portico");
  for (int i = 0; i < 4; ++i)
    scene.addNode(portico, fmt::format("column_{}", i), translate(-4.5f + 3 * i, 0, -6.1f), s.column);
  scene.addNode(portico, "portico_roof", {}, s.porticoRoof);
}

// A point on a rectangle of half extents (hx, hz) round the pool, `s` metres along it.
Vec3f ringPoint(float hx, float hz, float s) {
  const float perimeter = 4 * (hx + hz);
  s = std::fmod(s, perimeter);
  if (s < 0) s += perimeter;
  if (s < 2 * hx) return {-hx + s, 0, -hz};
  s -= 2 * hx;
  if (s < 2 * hz) return {hx, 0, -hz + s};
  s -= 2 * hz;
  if (s < 2 * hx) return {hx - s, 0, hz};
  return {-hx, 0, hz - (s - 2 * hx)};
}

// An occupant walks a loop round the pool (keys every 5 frames, turning to face the way it
// walks) swinging its arms and legs; body parts are children of the walking node.
void addOccupant(Scene& scene, Shared& s, int parent, int index, Random& rng) {
  const float hx = rng.uniform(6, 9.5f), hz = rng.uniform(5, 9.5f);
  const float start = rng.uniform(0, 4 * (hx + hz)), speed = rng.uniform(0.18f, 0.3f) * (rng.coin() ? 1 : -1);
  const float swing = rng.uniform(15, 28), phase = rng.coin() ? 1.f : -1.f;
  const int shirt = s.shirts[rng.index(int(s.shirts.size()))];
  const int trousers = s.trousers[rng.index(int(s.trousers.size()))];
  const int skin = s.skins[rng.index(int(s.skins.size()))];

  constexpr int kStep = 5;
  std::vector<Keyframe> walk;
  float heading = 0;
  for (int f = 0; f <= kFrameCount; f += kStep) {
    const Vec3f p = ringPoint(hx, hz, start + speed * f), q = ringPoint(hx, hz, start + speed * (f + kStep));
    float h = std::atan2(q.x - p.x, q.z - p.z) * 180 / kPi;  // rotating +z onto the walking direction
    if (!walk.empty()) h = heading + std::remainder(h - heading, 360.f);  // no spins through 360
    heading = h;
    walk.push_back(keyframe(float(f), p, h));
  }
  const int body = scene.addNode(parent, fmt::format("occupant_{}", index));
  animateNode(scene, body, std::move(walk));

  auto part = [&](const char* name, int material, Transform local) {
    return scene.addNode(body, name, local, bodyBox(scene, s, material));
  };
  part("torso", shirt, translate(0, 1.5f, 0) * Transform::scale({0.42f, 0.6f, 0.24f}));
  part("head", skin, translate(0, 1.76f, 0) * Transform::scale({0.2f, 0.24f, 0.22f}));
  auto limb = [&](const char* name, int material, Vec3f joint, Vec3f dims, float sign) {
    const int node = part(name, material, {});
    std::vector<Keyframe> keys;
    for (int f = 0, k = 0; f <= kFrameCount; f += kStep, ++k)
      keys.push_back(keyframe(float(f), joint, (k % 2 ? swing : -swing) * sign * phase, {1, 0, 0}, dims));
    animateNode(scene, node, std::move(keys));
  };
  limb("leg_left", trousers, {-0.11f, 0.92f, 0}, {0.17f, 0.92f, 0.19f}, 1);
  limb("leg_right", trousers, {0.11f, 0.92f, 0}, {0.17f, 0.92f, 0.19f}, -1);
  limb("arm_left", shirt, {-0.28f, 1.48f, 0}, {0.12f, 0.66f, 0.13f}, -1);
  limb("arm_right", shirt, {0.28f, 1.48f, 0}, {0.12f, 0.66f, 0.13f}, 1);
}

void addCourtyard(Scene& scene, Shared& s, int index, Vec3f origin, Random& rng) {
  const int yard =
      scene.addNode(Scene::kRoot, fmt::format("courtyard_{}", index), Transform::translate(origin));
  scene.addNode(yard, "ground", {}, s.ground);
  const int pool = scene.addNode(yard, "pool");
  scene.addNode(pool, "basin", {}, s.basin);
  scene.addNode(pool, "water", {}, s.water);

  // Heights are balanced per courtyard (the same multiset shuffled), so every courtyard has the
  // same base patch count and the total grows exactly linearly with size.
  std::vector<int> floors{2, 2, 3, 3, 3, 3, 4, 4};
  rng.shuffle(floors);
  const int porticoSide = rng.index(2);
  const int buildings = scene.addNode(yard, "buildings");
  const auto placements = buildingPlacements();
  for (size_t b = 0; b < placements.size(); ++b) {
    const Placement& p = placements[b];
    const int material = s.plasters[rng.index(int(s.plasters.size()))];
    const int building =
        scene.addNode(buildings, fmt::format("building_{}", b), translate(p.x, 0, p.z) * rotateY(p.yaw));
    scene.addNode(building, "shell", {}, shellMesh(scene, s, floors[b], material));
    if (p.side == porticoSide) addPortico(scene, s, building);
  }
  const int occupants = scene.addNode(yard, "occupants");
  for (int i = 0; i < kOccupants; ++i) addOccupant(scene, s, occupants, i, rng);
}

void addCameraPath(Scene& scene) {
  // Frame 0 stands in the west gate, in line with the gates of the first row.
  const Vec3f f0eye{-17, 1.6f, 0.4f}, f0target{90, 2.5f, 0.4f};
  scene.cameraKeys = {
      cameraKey(0, f0eye, f0target, 40),
      cameraKey(10, {-4, 2.5f, -7}, {12, 3, 9}, 55),
      cameraKey(20, {-6, 22, -26}, {2, 2, 4}, 55),
      cameraKey(30, {0, 70, -20}, {0, 0, 2}, 50),
      cameraKey(40, {-7, 1.8f, -5}, {12, 2.5f, 4}, 55),
      cameraKey(50, {5, 1.7f, 6}, {-4, 3, -12}, 55),
      cameraKey(59, f0eye, f0target, 40),
  };
}

void addLights(Scene& scene, int columns, int rows) {
  const Vec3f centre{(columns - 1) * kPitch / 2, 0, (rows - 1) * kPitch / 2};
  const float radius = 0.5f * kPitch * std::sqrt(float(columns * columns + rows * rows)) + 20;
  // Far enough that its irradiance varies little over the grid (about 15% at the corners).
  const float distance = std::max(300.f, 6 * radius);
  scene.quadLights.push_back(
      sunLight(centre, skyDirection(55, -35), distance, 0.12f, {1, 0.93f, 0.8f}, 3.0f));
  // A small cool lamp over the first courtyard's pool.
  scene.quadLights.push_back(
      calibratedQuadLight({0, 24, 0}, {0, -1, 0}, 4, 4, {0.8f, 0.9f, 1}, 0.7f, {0, 0, 0}, {0, 1, 0}));
}

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "courtyard");
  Random rng(options.seed);
  Shared shared;
  addMaterials(scene, shared);
  addSharedMeshes(scene, shared);
  const int columns = int(std::ceil(std::sqrt(double(options.size))));
  const int rows = (options.size + columns - 1) / columns;
  for (int i = 0; i < options.size; ++i)
    addCourtyard(scene, shared, i, {(i % columns) * kPitch, 0, (i / columns) * kPitch}, rng);
  addLights(scene, columns, rows);
  addCameraPath(scene);
  scene.settings.background = {0.35f, 0.45f, 0.6f};
  finish(scene);
  return scene;
}

}  // namespace courtyard

// Forest ----------------------------------------------------------------------------------------

namespace forest {

constexpr float kSpacing = 7;
constexpr int kTrunkVariants = 3, kBranchVariants = 2, kLeafVariants = 2;

struct Trunk {
  int mesh;
  float height;
  Vec3f swayAxis;
  float swayAmplitude, swaySpeed;
};

struct Shared {
  std::vector<Trunk> trunks;
  std::vector<int> branches;  // meshes, along +y from the origin
  std::vector<float> branchLengths;
  std::vector<int> leafClusters;
};

Mesh leafCluster(int variant, int material, Random& rng) {
  CageBuilder b;
  constexpr int kLeaves = 24;
  for (int i = 0; i < kLeaves; ++i) {
    const Vec3f offset{rng.uniform(-0.7f, 0.7f), rng.uniform(-0.35f, 0.5f), rng.uniform(-0.7f, 0.7f)};
    const Transform place = Transform::translate(offset) * rotateY(rng.uniform(0, 360)) *
                            Transform::rotate(rng.uniform(-35, 35), {1, 0, 0}) *
                            Transform::rotate(rng.uniform(-20, 30), {0, 0, 1});
    addLeaf(b, place, rng.uniform(0.32f, 0.46f), rng.uniform(0.15f, 0.22f), rng.uniform(0.03f, 0.09f));
  }
  return b.finish(fmt::format("forest/leaves_{}", variant), SubdivisionScheme::CatmullClark, material);
}

void addSharedMeshes(Scene& scene, Shared& s, Random& rng) {
  const int bark = scene.addMaterial(diffuse("bark", {0.3f, 0.2f, 0.13f}));
  const int leaf = scene.addMaterial(schlick("leaf", {0.18f, 0.42f, 0.12f}, 0.04f, 0.4f));
  for (int v = 0; v < kTrunkVariants; ++v) {
    Tube t;
    t.sides = 8, t.segments = 6, t.bottom = -0.4f, t.height = 5.9f + 1.0f * v;
    t.radiusBottom = 0.3f, t.radiusTop = 0.1f, t.topCreaseSharpness = 2.0f;
    const int mesh =
        scene.addMesh(buildTube(t, fmt::format("forest/trunk_{}", v), SubdivisionScheme::CatmullClark, bark));
    const float azimuth = rng.uniform(0, 2 * kPi);
    s.trunks.push_back({mesh,
                        t.bottom + t.height,
                        {std::cos(azimuth), 0, std::sin(azimuth)},
                        0.15f,
                        rng.uniform(0.02f, 0.04f)});
  }
  for (int v = 0; v < kBranchVariants; ++v) {
    Tube t;
    t.sides = 6, t.segments = 3, t.bottom = 0, t.height = v == 0 ? 2.4f : 1.6f;
    t.radiusBottom = 0.09f, t.radiusTop = 0.035f;
    s.branches.push_back(scene.addMesh(
        buildTube(t, fmt::format("forest/branch_{}", v), SubdivisionScheme::CatmullClark, bark)));
    s.branchLengths.push_back(t.height);
  }
  for (int v = 0; v < kLeafVariants; ++v) s.leafClusters.push_back(scene.addMesh(leafCluster(v, leaf, rng)));
  for (const Trunk& t : s.trunks) {
    Deformation d;
    d.kind = Deformation::Kind::Bend;
    d.mesh = t.mesh;
    d.axis = t.swayAxis;
    d.amplitude = t.swayAmplitude;
    d.wavelength = t.height;
    d.speed = t.swaySpeed;
    scene.deformations.push_back(d);
  }
}

// A leaf cluster rocking a few degrees about a random axis at `at` in its parent's frame.
void addLeafCluster(Scene& scene, const Shared& s, int parent, Vec3f at, Random& rng) {
  const int node = scene.addNode(parent, "leaves", {}, s.leafClusters[rng.index(int(s.leafClusters.size()))]);
  const Vec3f axis = normalize(Vec3f{rng.uniform(-1, 1), 0.3f, rng.uniform(-1, 1)});
  const float base = rng.uniform(0, 360), rock = rng.uniform(3, 7);
  const int period = 10 + rng.index(10);
  std::vector<Keyframe> keys;
  for (int f = 0, k = 0; f <= kFrameCount; f += period, ++k) {
    // A fixed random turn about the tilted axis, rocking a few degrees either side of it.
    keys.push_back(keyframe(float(f), at, base + (k % 2 ? rock : -rock), axis));
  }
  animateNode(scene, node, std::move(keys));
}

// The crown (branches and their leaves) follows the trunk's Bend at the mean branch height by
// keyframes every 2 frames, so branches stay rooted in the swaying trunk.
void animateCrown(Scene& scene, int crown, const Trunk& trunk, float branchHeight) {
  const float h = branchHeight / trunk.height;
  std::vector<Keyframe> keys;
  for (int f = 0; f <= kFrameCount; f += 2) {
    const float sway = trunk.swayAmplitude * h * h * std::sin(2 * kPi * trunk.swaySpeed * f);
    keys.push_back(keyframe(float(f), trunk.swayAxis * sway));
  }
  animateNode(scene, crown, std::move(keys));
}

void addTree(Scene& scene, const Shared& s, int parent, int index, Vec3f position, Random& rng) {
  const Trunk& trunk = s.trunks[rng.index(int(s.trunks.size()))];
  const float scale = rng.uniform(0.85f, 1.15f);
  const int tree = scene.addNode(
      parent, fmt::format("tree_{}", index),
      Transform::translate(position) * rotateY(rng.uniform(0, 360)) * Transform::scale(Vec3f(scale)));
  scene.addNode(tree, "trunk", {}, trunk.mesh);
  const int crown = scene.addNode(tree, "crown");
  const int branchCount = 5 + rng.index(3);
  float meanHeight = 0;
  for (int b = 0; b < branchCount; ++b) {
    const float t = (b + rng.uniform(0.f, 0.8f)) / branchCount;
    const float height = trunk.height * (0.45f + 0.4f * t);
    meanHeight += height / branchCount;
    const int variant =
        b + 2 >= branchCount ? 1 : rng.index(int(s.branches.size()));  // shorter ones near the top
    const float azimuth = 137.5f * b + rng.uniform(-20, 20), tilt = rng.uniform(45, 65);
    const int branch =
        scene.addNode(crown, fmt::format("branch_{}", b),
                      translate(0, height, 0) * rotateY(azimuth) * Transform::rotate(-tilt, {0, 0, 1}),
                      s.branches[variant]);
    const float length = s.branchLengths[variant];
    for (float along : {0.45f, 0.75f, 1.0f}) addLeafCluster(scene, s, branch, {0, along * length, 0}, rng);
  }
  addLeafCluster(scene, s, crown, {0, trunk.height * 0.97f, 0}, rng);
  animateCrown(scene, crown, trunk, meanHeight);
}

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "forest");
  Random rng(options.seed);
  Shared shared;
  addSharedMeshes(scene, shared, rng);

  const int trees = 4 * options.size;
  const int perRow = int(std::ceil(std::sqrt(double(trees))));
  const int rows = (trees + perRow - 1) / perRow;
  const float halfX = perRow * kSpacing / 2 + 6, halfZ = rows * kSpacing / 2 + 6;
  const int soil = scene.addMaterial(diffuse("forest_floor", {0.32f, 0.27f, 0.18f}));
  const int ground = scene.addMesh(buildPlane(halfX, halfZ, int(std::ceil(halfX / 0.75f)),
                                              int(std::ceil(halfZ / 0.75f)), false, "forest/ground", soil));
  scene.addNode(Scene::kRoot, "ground", {}, ground);
  const int woods = scene.addNode(Scene::kRoot, "trees");
  for (int i = 0; i < trees; ++i) {
    const float x = ((i % perRow) - (perRow - 1) / 2.f) * kSpacing + rng.uniform(-1.8f, 1.8f);
    const float z = ((i / perRow) - (rows - 1) / 2.f) * kSpacing + rng.uniform(-1.8f, 1.8f);
    addTree(scene, shared, woods, i, {x, 0, z}, rng);
  }

  const Vec3f centre{0, 0, 0};
  scene.quadLights.push_back(sunLight(centre, skyDirection(50, 30),
                                      std::max(300.f, 6 * std::hypot(halfX, halfZ)), 0.12f, {1, 0.94f, 0.82f},
                                      3.0f));
  scene.quadLights.push_back(calibratedQuadLight({0, 40, 0}, {0, -1, 0}, 2 * halfX, 2 * halfZ,
                                                 {0.7f, 0.8f, 1}, 0.6f, centre, {0, 1, 0}));
  // An aisle between two columns of trees, walked from the edge inwards, then risen.
  const float aisle = perRow % 2 ? kSpacing / 2 : 0;
  scene.cameraKeys = {
      cameraKey(0, {aisle, 1.7f, -halfZ + 1}, {aisle, 2.6f, 0}, 55),
      cameraKey(30, {aisle, 1.9f, -halfZ / 3}, {aisle + 4, 3, halfZ / 2}, 60),
      cameraKey(59, {aisle, 9 + halfZ / 4, -halfZ - 4}, {aisle, 0, -halfZ / 4}, 55),
  };
  scene.settings.background = {0.4f, 0.5f, 0.65f};
  finish(scene);
  return scene;
}

}  // namespace forest

// Shadow wall -----------------------------------------------------------------------------------

namespace shadow_wall {

constexpr float kWallLength = 40, kWallHeight = 8, kWallThickness = 0.6f, kWallZ = 20;
enum CellTag { kStone, kJoint, kOtherJoint, kFrame };

// The wall, facing -z (towards the foreground) with its base on the ground: a frame round a
// relief of stones in courses separated by recessed mortar joints. Along x the lattice repeats
// (joint, stone, joint, stone); each course recesses one of the two joints of every unit (a
// random half bond), so stones are two lattice units long.
Mesh stoneWall(int size, int material, Random& rng) {
  const float detail = std::sqrt(float(size));
  const int units = int(std::lround(25 * detail)), courses = int(std::lround(10 * detail));
  const float frame = 0.3f, mortar = 0.04f;
  const float unit = (kWallLength - 2 * frame) / units;
  const float course = (kWallHeight - 2 * frame - mortar) / courses;
  LatticeAxis x(-kWallLength / 2);
  x.add(frame, 1, kFrame);
  for (int u = 0; u < units; ++u)
    x.add(mortar, 1, u % 2 ? kOtherJoint : kJoint).add(unit - mortar, 2, kStone);
  x.add(frame, 1, kFrame);
  LatticeAxis y(-0.2f);
  y.add(frame + 0.2f, 1, kFrame);
  std::vector<int> bond;  // per y cell: which joint tag is recessed in that course's stone row
  bond.push_back(-1);
  for (int c = 0; c < courses; ++c) {
    y.add(mortar, 1, kJoint);
    bond.push_back(-1);
    y.add(course - mortar, 1, kStone);
    bond.push_back(rng.coin() ? kJoint : kOtherJoint);
  }
  y.add(mortar, 1, kJoint).add(frame, 1, kFrame);
  bond.push_back(-1);
  bond.push_back(-1);
  LatticeBox box;
  box.axes = {x, y, uniformAxis(kWallZ - kWallThickness / 2, kWallZ + kWallThickness / 2, 1)};
  box.recessDepth[kMinusZ] = 0.06f;
  box.recessed = [&box, bond](int face, const std::array<int, 3>& c) {
    if (face != kMinusZ) return false;
    const int xt = box.axes[0].tag(c[0]), yt = box.axes[1].tag(c[1]);
    if (xt == kFrame || yt == kFrame) return false;
    return yt == kJoint || xt == bond[c[1]];
  };
  return buildLatticeBox(box, "shadow_wall/wall", SubdivisionScheme::Bilinear, material);
}

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "shadow_wall");
  Random rng(options.seed);
  const int sandstone = scene.addMaterial(diffuse("sandstone", {0.6f, 0.5f, 0.38f}));
  const int grass = scene.addMaterial(diffuse("ground", {0.45f, 0.45f, 0.4f}));
  const int red = scene.addMaterial(diffuse("red", {0.6f, 0.15f, 0.1f}));
  const int white = scene.addMaterial(diffuse("white", {0.7f, 0.7f, 0.7f}));
  const int lacquer = scene.addMaterial(schlick("blue_lacquer", {0.1f, 0.2f, 0.5f}, 0.05f, 0.1f));

  const int ground = scene.addMesh(buildPlane(30, 30, 30, 30, false, "shadow_wall/ground", grass));
  const int wall = scene.addMesh(stoneWall(options.size, sandstone, rng));
  const std::array<int, 3> boxMaterials{red, white, lacquer};
  std::vector<int> boxes;
  for (int i = 0; i < 3; ++i)
    boxes.push_back(scene.addMesh(buildBox({-0.5f, 0, -0.5f}, {0.5f, 1, 0.5f}, {2, 2, 2},
                                           fmt::format("shadow_wall/box_{}", i), SubdivisionScheme::Bilinear,
                                           boxMaterials[i])));
  Tube t;
  t.sides = 12, t.segments = 6, t.bottom = -0.05f, t.height = 2.4f, t.radiusBottom = 0.3f,
  t.radiusTop = 0.25f;
  const int column = scene.addMesh(buildTube(t, "shadow_wall/column", SubdivisionScheme::Bilinear, white));

  scene.addNode(Scene::kRoot, "ground", {}, ground);
  const int wallGroup = scene.addNode(Scene::kRoot, "wall_group");
  scene.addNode(wallGroup, "wall", {}, wall);
  const int foreground = scene.addNode(Scene::kRoot, "foreground");
  auto sway = [&](int node, Vec3f at, float yaw) {
    const Vec3f drift{rng.uniform(-0.3f, 0.3f), 0, rng.uniform(-0.3f, 0.3f)};
    const float turn = rng.uniform(-12, 12);
    animateNode(scene, node,
                {keyframe(0, at, yaw), keyframe(kFrameCount / 2.f, at + drift, yaw + turn),
                 keyframe(kFrameCount, at, yaw)});
  };
  const Vec3f boxSizes[] = {{1.2f, 1.2f, 1.2f}, {0.8f, 1.8f, 0.8f}, {1.6f, 0.7f, 1.0f}};
  for (int i = 0; i < 3; ++i) {
    const Vec3f at{-2.6f + 2.6f * i + rng.uniform(-0.4f, 0.4f), 0, rng.uniform(-2.5f, 1.5f)};
    const int node = scene.addNode(foreground, fmt::format("box_{}", i));
    sway(node, at, rng.uniform(0, 90));
    scene.addNode(node, "shape", Transform::scale(boxSizes[i]), boxes[i]);
  }
  for (int i = 0; i < 2; ++i) {
    const int node = scene.addNode(foreground, fmt::format("column_{}", i), {}, column);
    sway(node, {-1.3f + 2.6f * i + rng.uniform(-0.3f, 0.3f), 0, -3.5f + rng.uniform(-0.5f, 0.5f)}, 0);
  }

  // The light, behind and above the wall, faces the foreground. Seen from the ground at z, the
  // wall's top (8 m at z = 19.7) hides the light (y = 13..20.3 at z = 41) below
  // 8 (41 - z) / (19.7 - z): about 80% of it at z = 4 (the bottom of the image), 50% at the
  // foreground's centre, 30% at z = -4 and none beyond z = -15: a penumbra across the view.
  const Vec3f lightCentre{0, 16.6f, 41};
  const Vec3f toForeground = normalize(Vec3f{0, 0.5f, 0} - lightCentre);
  scene.quadLights.push_back(
      calibratedQuadLight(lightCentre, toForeground, 24, 7.9f, {1, 0.95f, 0.88f}, 5.0f, {0, 0.5f, 0}));
  // A weak fill from the camera's side, so the umbra is not black.
  scene.quadLights.push_back(calibratedQuadLight({0, 12, -12}, normalize(Vec3f{0, -12, 12}), 4, 4,
                                                 {0.75f, 0.85f, 1}, 0.5f, {0, 0, 0}, {0, 1, 0}));
  scene.cameraKeys = {cameraKey(0, {0, 2.2f, 9}, {0, 0.8f, -1}, 40)};
  scene.settings.background = {0.3f, 0.35f, 0.45f};
  finish(scene);
  return scene;
}

}  // namespace shadow_wall

// Displacement ----------------------------------------------------------------------------------

namespace displacement {

Scene generate(const GeneratorOptions& options) {
  Scene scene;
  setCommon(scene, "displacement");
  Random rng(options.seed);
  const float detail = std::sqrt(float(options.size));

  Material ground = diffuse("displaced_ground", {0.55f, 0.5f, 0.45f});
  ground.displacement = {Displacement::Kind::Waves, 0.15f, 8, ""};
  Material blob = schlick("displaced_blob", {0.6f, 0.35f, 0.2f}, 0.04f, 0.3f);
  blob.displacement = {Displacement::Kind::Noise, 0.08f, 3, ""};
  Material rock = diffuse("displaced_rock", {0.4f, 0.4f, 0.42f});
  rock.displacement = {Displacement::Kind::Noise, 0.04f, 6, ""};
  const int groundMaterial = scene.addMaterial(ground), blobMaterial = scene.addMaterial(blob),
            rockMaterial = scene.addMaterial(rock);

  const int planeCells = int(std::lround(32 * detail)), cubeCells = int(std::lround(4 * detail));
  const int plane =
      scene.addMesh(buildPlane(8, 8, planeCells, planeCells, true, "displacement/plane", groundMaterial));
  const int cube =
      scene.addMesh(buildBox(Vec3f(-1.f), Vec3f(1.f), {cubeCells, cubeCells, cubeCells}, "displacement/blob",
                             SubdivisionScheme::CatmullClark, blobMaterial));
  const int rockMesh = scene.addMesh(buildBox(Vec3f(-0.5f), Vec3f(0.5f), {2, 2, 2}, "displacement/rock",
                                              SubdivisionScheme::CatmullClark, rockMaterial));

  scene.addNode(Scene::kRoot, "plane", {}, plane);
  Deformation swell;
  swell.kind = Deformation::Kind::Wave;
  swell.mesh = plane;
  swell.axis = {0, 1, 0};
  swell.amplitude = 0.08f;
  swell.wavelength = 6;
  swell.speed = 0.02f;
  scene.deformations.push_back(swell);

  const int spinner = scene.addNode(Scene::kRoot, "blob", {}, cube);
  animateNode(scene, spinner,
              {keyframe(0, {0, 1.5f, 0}, 0, {0.2f, 1, 0.1f}),
               keyframe(kFrameCount, {0, 1.5f, 0}, 360, {0.2f, 1, 0.1f})});
  const int rocks = scene.addNode(Scene::kRoot, "rocks");
  for (int i = 0; i < 4; ++i) {
    const float angle = rng.uniform(0, 2 * kPi), radius = rng.uniform(2.5f, 5);
    const float s = rng.uniform(0.5f, 1.1f);
    scene.addNode(rocks, fmt::format("rock_{}", i),
                  translate(radius * std::cos(angle), 0.2f * s, radius * std::sin(angle)) *
                      rotateY(rng.uniform(0, 360)) * Transform::scale({s, 0.7f * s, s}),
                  rockMesh);
  }

  // Grazing light from -x, 12 degrees above the horizon; long shadows from every ridge.
  const Vec3f toLight = skyDirection(12, -90);
  scene.quadLights.push_back(
      calibratedQuadLight(toLight * 60, -toLight, 12, 4, {1, 0.9f, 0.75f}, 3.6f, {0, 0, 0}));
  scene.quadLights.push_back(
      calibratedQuadLight({0, 20, 0}, {0, -1, 0}, 6, 6, {0.7f, 0.8f, 1}, 0.45f, {0, 0, 0}, {0, 1, 0}));
  scene.cameraKeys = {
      cameraKey(0, {0, 5, 12}, {0, 0.6f, 0}, 45),
      cameraKey(30, {8, 4, 9}, {0, 0.6f, 0}, 45),
      cameraKey(59, {0, 5, 12}, {0, 0.6f, 0}, 45),
  };
  scene.settings.background = {0.25f, 0.3f, 0.4f};
  finish(scene);
  return scene;
}

}  // namespace displacement

using Generator = Scene (*)(const GeneratorOptions&);

const std::vector<std::pair<std::string, Generator>>& generators() {
  static const std::vector<std::pair<std::string, Generator>> table{
      {"courtyard", courtyard::generate},
      {"forest", forest::generate},
      {"shadow_wall", shadow_wall::generate},
      {"displacement", displacement::generate},
  };
  return table;
}

}  // namespace

std::vector<std::string> generatorNames() {
  std::vector<std::string> names;
  for (const auto& [name, generator] : generators()) names.push_back(name);
  return names;
}

bool isGeneratorName(const std::string& name) {
  for (const auto& [known, generator] : generators())
    if (known == name) return true;
  return false;
}

Scene generateScene(const std::string& name, const GeneratorOptions& options) {
  for (const auto& [known, generator] : generators()) {
    if (known != name) continue;
    if (options.size < 1 || options.size > kMaxGeneratorSize)
      throw Error("scene generator '{}': size {} is out of range (1..{})", name, options.size,
                  kMaxGeneratorSize);
    return generator(options);
  }
  std::string valid;
  for (const std::string& known : generatorNames()) valid += (valid.empty() ? "" : ", ") + known;
  throw Error("unknown scene generator '{}' (valid: {})", name, valid);
}

}  // namespace razor
