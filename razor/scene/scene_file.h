// The scene file: one JSON document (camera, film, materials, lights, a node hierarchy that
// instances OBJ cages, animation, render settings) described field by field in
// docs/scene-format.md. Loading checks everything a user can get wrong, so a renderer that gets
// a Scene from here can trust it; saving writes a directory that loads back to the same scene
// (how generated scenes are exported for other renderers).
#pragma once

#include <string>

#include "razor/scene/scene.h"

namespace razor {

// Reads the scene file at `path` and the OBJ and texture files it names (relative to its
// directory). Nodes whose meshes name the same file, scheme, material and deformations share
// one Mesh. The scene comes back validated, with world transforms and bounds up to date and
// animated nodes at frame 0. Throws razor::Error naming `path` and the line and column (JSON
// syntax) or the field ("field 'nodes[2].mesh.scheme': ...") and what was expected.
Scene loadSceneFile(const std::string& path);

// Writes `directory`/scene.json and one OBJ per mesh a node uses (its rest cage and tags), so
// that loadSceneFile(directory + "/scene.json") gives an equivalent scene. Texture paths are
// written relative to `directory`; the textures themselves are not copied. Throws
// razor::Error when the directory or a file cannot be written.
void saveSceneFile(const Scene& scene, const std::string& directory);

}  // namespace razor
