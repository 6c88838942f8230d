// The persistent scene graph (paper 4.2): hierarchy nodes with transforms and bounds, meshes
// whose faces are the base patches, materials, lights and the camera. Animation changes only
// this upper graph (node transforms, and mesh vertices for non-rigid deformation); everything
// built from it for a frame (kD-tree, grids, shading caches) is discarded after that frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "razor/core/vecmath.h"

namespace razor {

enum class SubdivisionScheme { Bilinear, CatmullClark };
const char* schemeName(SubdivisionScheme s);

// An OBJ `t` tag line, kept as OpenSubdiv's own OBJ reader reads it: `t crease 2/1/0 v0 v1 s`
// gives name "crease", ints {v0, v1}, floats {s}.
struct MeshTag {
  std::string name;
  std::vector<int> ints;
  std::vector<float> floats;
  std::vector<std::string> strings;
  int line = 0;  // line of the source file, for messages
};

// A base patch of the planar system: a bilinear quad over four mesh vertices. Triangles and
// polygons are fanned from their first vertex into triangles, each stored as a degenerate quad
// (v0, v1, v2, v2) whose last edge has zero length: it shares its three real edges exactly
// with its neighbours, so the mesh stays watertight.
struct QuadPatch {
  int v[4];
  int uv[4];   // -1 when the mesh has no texture coordinates
  int face;    // the source face
};

// The most vertices a face may have: OpenSubdiv's limit on face size and valence
// (Bfr::Limits::MaxFaceSize(), 2^16 - 1; a Catmull-Clark n-gon's first refinement puts a vertex
// of valence n at its centre). A bilinear n-gon fans into n - 2 base patches; a larger face is
// far more likely a corrupt file than a model, and would otherwise end in bad_alloc.
inline constexpr int kMaxFaceVertices = (1 << 16) - 1;

struct Mesh {
  std::string name;
  std::string sourceFile;
  SubdivisionScheme scheme = SubdivisionScheme::Bilinear;
  int material = 0;

  // The control cage in object space. `restPositions` as loaded; `positions` after this
  // frame's deformation (equal to rest when the mesh is not deformed).
  std::vector<Vec3f> restPositions;
  std::vector<Vec3f> positions;
  std::vector<Vec2f> uvs;
  std::vector<int> faceVertexCounts;
  std::vector<int> faceVertexIndices;
  std::vector<int> faceUvIndices;  // empty, or one per face-vertex
  std::vector<MeshTag> tags;

  // Derived by finalize() and refresh():
  std::vector<QuadPatch> patches;  // the base patches
  std::vector<Vec3f> normals;      // per vertex, area weighted, object space
  Bounds3f objectBounds;

  // Validates the topology (throws razor::Error naming the mesh and the face) and derives the
  // base patches, normals and bounds. Call once after filling the cage.
  void finalize();
  // Recomputes normals and bounds after `positions` changed.
  void refresh();
};

struct Displacement {
  enum class Kind { None, Waves, Noise, Texture } kind = Kind::None;
  float amplitude = 0;   // object units along the unit object normal (the node's transform scales it)
  float frequency = 1;   // cycles per unit of texture coordinate or world distance
  std::string texture;   // for Kind::Texture
};

enum class MaterialType { Diffuse, Mirror, Schlick };
const char* materialTypeName(MaterialType t);

struct Material {
  std::string name;
  MaterialType type = MaterialType::Diffuse;
  Vec3f albedo{0.5f};      // diffuse reflectance
  std::string texture;     // optional albedo texture (replaces albedo)
  Vec3f reflectance{1.f};  // mirror reflectance, or Schlick's R0
  float roughness = 0;     // Schlick: 0 is a perfect specular coat over the diffuse base
  std::string bumpTexture;
  float bumpScale = 0;
  Displacement displacement;
};

// A one-sided quad light; it emits on the side of cross(edge0, edge1).
struct QuadLight {
  Vec3f corner, edge0, edge1;
  Vec3f radiance;  // W / (m^2 sr)
  Vec3f normal() const { return normalize(cross(edge0, edge1)); }
  float area() const { return length(cross(edge0, edge1)); }
};

struct PointLight {
  Vec3f position;
  Vec3f intensity;  // W / sr
};

struct Camera {
  Vec3f eye{0, 0, 5}, target{0, 0, 0}, up{0, 1, 0};
  float fovYDegrees = 45;
  float aperture = 0;       // lens radius; 0 is a pinhole (depth of field is reserved)
  float focusDistance = 0;  // 0: the distance to the target
};

struct CameraKey {
  float frame = 0;
  Camera camera;
};

struct Film {
  int width = 512, height = 512;
  int samplesPerPixel = 0;  // 0: from the quality preset
};

struct RenderSettings {
  std::string quality = "balanced";  // fast | balanced | high (render/quality.h)
  int shadowRays = 0;                // per area light per primary ray; 0: from the preset
  int aoRays = 0;                    // 0: from the preset (and only when ambient occlusion is on)
  float micropolygonPixels = 0;      // micropolygon edge target in pixels; 0: from the preset
  int maxDepth = 4;                  // mirror bounces
  Vec3f background{0.f};
  // Effects the file switches on or off explicitly, by name ("soft_shadows", "mirror", ...).
  std::vector<std::pair<std::string, bool>> effects;
};

struct Keyframe {
  float frame = 0;
  Vec3f translate{0.f};
  Vec3f rotateAxis{0, 1, 0};
  float rotateDegrees = 0;
  Vec3f scale{1.f};
  Transform toTransform() const;  // translate * rotate * scale
};

// Piecewise-linear keyframes of a node's local transform (held before the first key and after
// the last).
struct NodeAnimation {
  int node = -1;
  std::vector<Keyframe> keys;
  Transform at(float frame) const;
};

// A non-rigid per-vertex deformation of a mesh's cage in object space.
struct Deformation {
  enum class Kind { Wave, Bend } kind = Kind::Wave;
  int mesh = -1;
  Vec3f axis{0, 1, 0};     // Wave: displacement direction; Bend: the bend direction
  float amplitude = 0;     // object units (the cage is deformed before the node's transform)
  float wavelength = 1;    // Wave: along x/z; Bend: height over which the bend grows
  float speed = 0.05f;     // phase (cycles) per frame
  Vec3f deform(Vec3f rest, float frame) const;
};

struct SceneNode {
  std::string name;
  Transform local;        // relative to the parent
  Transform world;        // derived by Scene::updateWorld
  Bounds3f worldBounds;   // derived: everything below this node, conservative
  int parent = -1;
  std::vector<int> children;
  int mesh = -1;          // a leaf instances a mesh
};

class Scene {
 public:
  Scene();  // holds a root node (index 0)

  std::string name;
  std::string sourcePath;
  std::vector<SceneNode> nodes;
  std::vector<Mesh> meshes;
  std::vector<Material> materials;
  std::vector<QuadLight> quadLights;
  std::vector<PointLight> pointLights;
  Camera camera;
  std::vector<CameraKey> cameraKeys;  // optional camera animation
  Film film;
  RenderSettings settings;
  std::vector<NodeAnimation> nodeAnimations;
  std::vector<Deformation> deformations;
  int frameCount = 1;

  static constexpr int kRoot = 0;

  int addNode(int parent, std::string name, const Transform& local = {}, int mesh = -1);
  int addMaterial(Material m);
  int addMesh(Mesh m);  // finalizes it

  // Applies the keyframes and deformations of `frame`, then updates world transforms and
  // bounds. Only the upper graph changes.
  void animate(float frame);
  // Recomputes world transforms and bounds from the root down and up.
  void updateWorld();
  Bounds3f bounds() const { return nodes[kRoot].worldBounds; }
  size_t basePatchCount() const;  // over all instances
  // Checks cross references (materials, meshes, nodes); throws razor::Error.
  void validate() const;
};

}  // namespace razor
