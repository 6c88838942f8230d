#include "razor/scene/scene.h"

#include <cmath>

#include "razor/core/error.h"

namespace razor {

const char* schemeName(SubdivisionScheme s) {
  return s == SubdivisionScheme::Bilinear ? "bilinear" : "catmull-clark";
}

const char* materialTypeName(MaterialType t) {
  switch (t) {
    case MaterialType::Diffuse: return "diffuse";
    case MaterialType::Mirror: return "mirror";
    case MaterialType::Schlick: return "schlick";
  }
  return "?";
}

// Mesh ---------------------------------------------------------------------------------------

void Mesh::finalize() {
  if (positions.empty()) positions = restPositions;
  if (restPositions.empty()) restPositions = positions;
  if (positions.size() != restPositions.size())
    throw Error("mesh '{}': {} positions but {} rest positions", name, positions.size(),
                restPositions.size());
  for (size_t i = 0; i < restPositions.size(); ++i)
    if (!isFinite(restPositions[i]))
      throw Error("mesh '{}' ({}): vertex {} is not finite", name, sourceFile, i);
  const bool hasUv = !faceUvIndices.empty();
  if (hasUv && faceUvIndices.size() != faceVertexIndices.size())
    throw Error("mesh '{}': {} texture indices for {} face vertices", name, faceUvIndices.size(),
                faceVertexIndices.size());
  patches.clear();
  size_t offset = 0;
  const int vertexCount = int(restPositions.size());
  for (size_t f = 0; f < faceVertexCounts.size(); ++f) {
    const int n = faceVertexCounts[f];
    if (n < 3) throw Error("mesh '{}' ({}): face {} has {} vertices (at least 3 needed)", name, sourceFile, f, n);
    if (n > kMaxFaceVertices)
      throw Error("mesh '{}' ({}): face {} has {} vertices, over the limit of {} (OpenSubdiv's largest face)", name,
                  sourceFile, f, n, kMaxFaceVertices);
    if (offset + n > faceVertexIndices.size())
      throw Error("mesh '{}': face {} runs past the index list", name, f);
    const int* idx = &faceVertexIndices[offset];
    const int* uvi = hasUv ? &faceUvIndices[offset] : nullptr;
    for (int k = 0; k < n; ++k) {
      if (idx[k] < 0 || idx[k] >= vertexCount)
        throw Error("mesh '{}' ({}): face {} uses vertex {} but the mesh has {} vertices", name,
                    sourceFile, f, idx[k], vertexCount);
      if (uvi && (uvi[k] < 0 || uvi[k] >= int(uvs.size())))
        throw Error("mesh '{}' ({}): face {} uses texture coordinate {} but the mesh has {}", name,
                    sourceFile, f, uvi[k], uvs.size());
    }
    auto uvAt = [&](int k) { return uvi ? uvi[k] : -1; };
    if (n == 4) {
      patches.push_back({{idx[0], idx[1], idx[2], idx[3]}, {uvAt(0), uvAt(1), uvAt(2), uvAt(3)}, int(f)});
    } else {
      for (int k = 1; k + 1 < n; ++k)
        patches.push_back({{idx[0], idx[k], idx[k + 1], idx[k + 1]},
                           {uvAt(0), uvAt(k), uvAt(k + 1), uvAt(k + 1)}, int(f)});
    }
    offset += n;
  }
  if (offset != faceVertexIndices.size())
    throw Error("mesh '{}': {} face-vertex indices but the faces use {}", name,
                faceVertexIndices.size(), offset);
  refresh();
}

void Mesh::refresh() {
  normals.assign(positions.size(), Vec3f(0.f));
  for (const QuadPatch& p : patches) {
    // The cross product of the diagonals is twice the (projected) quad area times its normal.
    Vec3f n = cross(positions[p.v[2]] - positions[p.v[0]], positions[p.v[3]] - positions[p.v[1]]);
    if (p.v[2] == p.v[3]) n = cross(positions[p.v[1]] - positions[p.v[0]], positions[p.v[2]] - positions[p.v[0]]);
    for (int k = 0; k < 4; ++k)
      if (k < 3 || p.v[3] != p.v[2]) normals[p.v[k]] += n;
  }
  for (Vec3f& n : normals) {
    float len = length(n);
    n = len > 0 && std::isfinite(len) ? n / len : Vec3f(0, 0, 1);
  }
  objectBounds = Bounds3f();
  for (Vec3f p : positions) objectBounds.extend(p);
}

// Animation ----------------------------------------------------------------------------------

Transform Keyframe::toTransform() const {
  Transform t = Transform::translate(translate);
  if (rotateDegrees != 0) t = t * Transform::rotate(rotateDegrees, rotateAxis);
  return t * Transform::scale(scale);
}

Transform NodeAnimation::at(float frame) const {
  if (keys.empty()) return {};
  if (frame <= keys.front().frame) return keys.front().toTransform();
  if (frame >= keys.back().frame) return keys.back().toTransform();
  size_t i = 1;
  while (keys[i].frame < frame) ++i;
  const Keyframe& a = keys[i - 1];
  const Keyframe& b = keys[i];
  float t = (frame - a.frame) / (b.frame - a.frame);
  Keyframe k;
  k.translate = lerp(t, a.translate, b.translate);
  k.scale = lerp(t, a.scale, b.scale);
  // Blend rotations about a shared axis by angle; differing axes blend the axis as well.
  k.rotateAxis = length(lerp(t, a.rotateAxis, b.rotateAxis)) > 0 ? lerp(t, a.rotateAxis, b.rotateAxis) : b.rotateAxis;
  k.rotateDegrees = (1 - t) * a.rotateDegrees + t * b.rotateDegrees;
  return k.toTransform();
}

Vec3f Deformation::deform(Vec3f rest, float frame) const {
  const float phase = 2 * kPi * speed * frame;
  switch (kind) {
    case Kind::Wave: {
      float s = std::sin(2 * kPi * (rest.x + rest.z) / wavelength + phase);
      return rest + normalize(axis) * (amplitude * s);
    }
    case Kind::Bend: {
      // Sway: displacement grows quadratically with height (y), so the base stays put.
      float h = std::max(rest.y, 0.f) / wavelength;
      return rest + normalize(axis) * (amplitude * h * h * std::sin(phase));
    }
  }
  return rest;
}

// Scene --------------------------------------------------------------------------------------

Scene::Scene() { nodes.push_back(SceneNode{"root", {}, {}, {}, -1, {}, -1}); }

int Scene::addNode(int parent, std::string nodeName, const Transform& local, int mesh) {
  if (parent < 0 || parent >= int(nodes.size())) throw Error("node '{}': no parent node {}", nodeName, parent);
  SceneNode n;
  n.name = std::move(nodeName);
  n.local = local;
  n.parent = parent;
  n.mesh = mesh;
  nodes.push_back(std::move(n));
  int index = int(nodes.size()) - 1;
  nodes[parent].children.push_back(index);
  return index;
}

int Scene::addMaterial(Material m) {
  materials.push_back(std::move(m));
  return int(materials.size()) - 1;
}

int Scene::addMesh(Mesh m) {
  m.finalize();
  meshes.push_back(std::move(m));
  return int(meshes.size()) - 1;
}

void Scene::animate(float frame) {
  for (const NodeAnimation& a : nodeAnimations) nodes[a.node].local = a.at(frame);
  // Meshes deformed this frame start again from their rest cage.
  std::vector<char> touched(meshes.size(), 0);
  for (const Deformation& d : deformations) {
    Mesh& m = meshes[d.mesh];
    if (!touched[d.mesh]) m.positions = m.restPositions;
    touched[d.mesh] = 1;
    for (size_t i = 0; i < m.positions.size(); ++i) m.positions[i] = d.deform(m.positions[i], frame);
  }
  for (size_t i = 0; i < meshes.size(); ++i)
    if (touched[i]) meshes[i].refresh();
  if (!cameraKeys.empty()) {
    const CameraKey* a = &cameraKeys.front();
    const CameraKey* b = a;
    for (const CameraKey& k : cameraKeys) {
      if (k.frame <= frame) a = &k;
      if (k.frame >= frame) { b = &k; break; }
      b = &k;
    }
    float t = b->frame > a->frame ? (frame - a->frame) / (b->frame - a->frame) : 0.f;
    t = std::clamp(t, 0.f, 1.f);
    camera = a->camera;
    camera.eye = lerp(t, a->camera.eye, b->camera.eye);
    camera.target = lerp(t, a->camera.target, b->camera.target);
    camera.up = lerp(t, a->camera.up, b->camera.up);
    camera.fovYDegrees = (1 - t) * a->camera.fovYDegrees + t * b->camera.fovYDegrees;
  }
  updateWorld();
}

void Scene::updateWorld() {
  // Nodes are stored parents first (addNode appends children after their parent), so one
  // forward pass sets world transforms and one backward pass gathers bounds.
  for (size_t i = 0; i < nodes.size(); ++i) {
    SceneNode& n = nodes[i];
    n.world = n.parent < 0 ? n.local : nodes[n.parent].world * n.local;
    n.worldBounds = Bounds3f();
  }
  for (size_t i = nodes.size(); i-- > 0;) {
    SceneNode& n = nodes[i];
    if (n.mesh >= 0) n.worldBounds.extend(n.world.bounds(meshes[n.mesh].objectBounds));
    if (n.parent >= 0) nodes[n.parent].worldBounds.extend(n.worldBounds);
  }
}

size_t Scene::basePatchCount() const {
  size_t count = 0;
  for (const SceneNode& n : nodes)
    if (n.mesh >= 0) count += meshes[n.mesh].patches.size();
  return count;
}

void Scene::validate() const {
  for (size_t i = 0; i < nodes.size(); ++i) {
    const SceneNode& n = nodes[i];
    if (n.mesh >= int(meshes.size())) throw Error("node '{}' refers to mesh {} of {}", n.name, n.mesh, meshes.size());
    if (n.parent >= int(i)) throw Error("node '{}' comes before its parent", n.name);
  }
  for (const Mesh& m : meshes)
    if (m.material < 0 || m.material >= int(materials.size()))
      throw Error("mesh '{}' refers to material {} but the scene has {}", m.name, m.material, materials.size());
  for (const NodeAnimation& a : nodeAnimations)
    if (a.node <= 0 || a.node >= int(nodes.size())) throw Error("animation of node {}: no such node", a.node);
  for (const Deformation& d : deformations)
    if (d.mesh < 0 || d.mesh >= int(meshes.size())) throw Error("deformation of mesh {}: no such mesh", d.mesh);
  if (film.width <= 0 || film.height <= 0 || film.width > 32768 || film.height > 32768)
    throw Error("film resolution {}x{} is out of range (1..32768)", film.width, film.height);
}

}  // namespace razor
