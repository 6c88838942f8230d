// Wavefront OBJ control cages, with OpenSubdiv's `t` tag lines (docs/scene-format.md).
//
// tinyobjloader reads the geometry, with triangulation off so quads and n-gons stay as
// written. It does not keep everything, so a light scan of the same text checks each line and
// recovers what it loses: the line numbers (for messages), values it reads as 0 without a word
// ("nan", "x"), face sizes over 255 (it stores them in a byte), and `t` tags (it drops those
// after the last group and neither checks nor keeps their counts). All groups and objects merge
// into one mesh; normals and materials in the file are ignored (the scene file gives materials).
#pragma once

#include <string>

#include "razor/scene/scene.h"

namespace razor {

// Reads `path` into a finalized Mesh named `meshName`. Tag indices are 0-based (OpenSubdiv's
// convention): `t crease 2/1/0 v0 v1 s` names vertices, `t hole 1/0/0 f` a face. Throws
// razor::Error whose message starts with `path` and, where one is to blame, its line:
// "meshes/bad.obj:17: face index 40 is out of range (the file has 12 vertices)".
Mesh readObj(const std::string& path, SubdivisionScheme scheme, const std::string& meshName);

// Writes the rest cage of `mesh` (positions, texture coordinates, faces, tags) so that readObj
// gives the same mesh back. Throws razor::Error when the file cannot be written.
void writeObj(const Mesh& mesh, const std::string& path);

}  // namespace razor
