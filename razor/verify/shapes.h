// The verifier's geometry: meshes the cases generate, the topology checks that orient a closed
// mesh outward (or say why it is not closed), and the catalogue of closed shapes the
// watertightness sweep takes (procedural ones and the corpus's closed cages).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "razor/scene/scene.h"
#include "razor/verify/engine_probe.h"

namespace razor::verify {

// ---------------------------------------------------------------------------------------------
// Geometry the cases generate (object space; every face wound counter-clockwise seen from
// outside, i.e. normals by the right-hand rule point out)

// A UV sphere of `segments` longitudes and `rings` latitude bands: quads, with triangle fans
// at the poles (stored as faces of 3 vertices).
Mesh uvSphere(int segments, int rings, float radius, const std::string& name = "sphere");
// A closed axis-aligned box of six quads.
Mesh boxMesh(Vec3f lower, Vec3f upper, const std::string& name = "box");
// An n x n grid of quads over [-size/2, size/2]^2 in z = 0, facing +z.
Mesh planeMesh(int n, float size, const std::string& name = "plane");
// `n` triangles around a centre vertex (vertex 0) at the origin in z = 0, radius `radius`.
Mesh fanMesh(int n, float radius, const std::string& name = "fan");
// A closed square pyramid whose apex (vertex 4) is shared by four triangles.
Mesh pyramidMesh(const std::string& name = "pyramid");

// A scene holding `mesh` once under `toWorld`, one diffuse material, world data up to date.
Scene singleMeshScene(Mesh mesh, const Transform& toWorld = {});

// ---------------------------------------------------------------------------------------------
// Topology

// Why the mesh is not closed (an edge not used by exactly two faces, naming the edge, its
// vertices and faces), or nullopt when it is.
std::optional<std::string> openEdgeProblem(const Mesh& mesh);
// Per face +1 or -1 so that every face, flipped by it, is wound counter-clockwise seen from
// outside (each connected part oriented by the sign of its enclosed volume). Throws
// razor::Error when the mesh is not closed, cannot be oriented, or encloses no volume.
std::vector<int> outwardFaceSense(const Mesh& mesh);
// The mesh with every face wound outward (outwardFaceSense; texture coordinates follow), so that
// every engine's triangles, wound like their faces, have outward normals by the right-hand rule.
Mesh orientedOutward(const Mesh& mesh);
// +1, or -1 where `toWorld` mirrors (a negative determinant turns the winding inward).
int orientationOf(const Transform& toWorld);

// Warnings for geometry no renderer can trace: nodes whose world transform or bounds are not
// finite (e.g. scale 1e30 under scale 1e30), meshes with non-finite positions after
// deformation. Empty when all is well.
std::vector<std::string> geometryWarnings(const Scene& scene);

// ---------------------------------------------------------------------------------------------
// Closed shapes

// A closed shape to sweep: its mesh (with its scheme) and the scale it is placed at.
struct ClosedShape {
  std::string name;
  Mesh mesh;
  float scale = 1;
};
// Procedural closed shapes that break tracers: a 64-valent pole, thin, tiny, nested, n-gon
// faces, and Catmull-Clark limit surfaces with creases (a creased cube, a twisted torus).
std::vector<ClosedShape> closedShapes();
// Every closed, orientable cage of the corpus with its own scheme (catmark_*: Catmull-Clark);
// the others are named in `skipped` with the reason (open, holes, not orientable).
std::vector<ClosedShape> corpusClosedShapes(const std::string& corpusDir, std::vector<std::string>* skipped);


}  // namespace razor::verify
