// Procedural, animated test scenes (the paper's Figure 6 and Figure 9 scenes, re-created).
//
// Each generator builds a complete Scene: a node hierarchy whose leaves instance a few shared
// control cages (a cage is built once and placed many times, so the graph stays small even at
// paper scale), materials, quad area lights calibrated in W/(m^2 sr), a camera path, film,
// frame count, keyframed node animation and non-rigid deformation. Cages are quads only, with
// vertices shared between adjacent faces (never duplicated), consistently oriented; all are
// closed except ground planes, the displacement plane and leaves. A generator is a pure
// function of (name, size, seed): every random choice comes from one std::mt19937_64 seeded
// with `seed` and turned into numbers by our own arithmetic (not the library's
// distributions, whose output differs between standard libraries), so the same triple gives
// the identical scene bit for bit.
//
// Conventions: y is up, the ground is y = 0, lengths are metres; every scene has frameCount 60
// and a 512x512 film. Light radiances are computed (by quadrature of the quad's irradiance at
// a reference point) so that a Lambertian surface of albedo 0.5 facing the main light reads
// 0.5 to 0.8, unoccluded; sun-like lights are square quads far away (0.12 rad across).
//
// courtyard (the paper's Courtyard64 at size 64)
//   `size` courtyards on a square-ish grid (ceil(sqrt(size)) per row, 48 m apart along +x,
//   rows along +z). Each courtyard is its own subtree: courtyard -> buildings -> {shell,
//   portico -> columns, portico roof}, plus ground, pool (stone basin + mirror water) and
//   occupants -> body parts. A courtyard is a 27 m square closed by eight buildings (two per
//   side, a 5 m gate between them, open alleys at the corners); the gates of one row line up,
//   so a low view along +x looks through every courtyard of the row. Buildings are closed,
//   bilinear cages with recessed windows and a roof terrace behind a parapet, 2 to 4 floors
//   (balanced per courtyard, so every courtyard has the same base patch count: about 9.45K,
//   hence about 605K base patches at size 64). Porticos (Schlick "polished stone" columns)
//   stand before the buildings of two opposite sides, chosen per courtyard. Six occupants per
//   courtyard walk loops round the pool, swinging arms and legs (keyframes on a hierarchy).
//   Lights: a large warm sun-like quad far away (soft shadows) and a small cool quad lamp above
//   the first courtyard. Camera path through the first courtyard (keys every 10 frames):
//     frame  0: low (1.6 m) eye in the west gate looking along +x through the gates of the
//               whole first row: high depth complexity, few visible polygons (the role of
//               the paper's Figure 8 frame 230);
//     frame 10: turning towards the corner of the courtyard;
//     frame 20: rising over the buildings;
//     frame 30: 70 m above the first courtyard looking down: low depth complexity, many
//               visible polygons (the role of Figure 8 frame 460);
//     frame 40: low again, looking across the mirror pool at the sunlit east side;
//     frame 50: at the pool's edge looking at the sunlit south side;
//     frame 59: back at the frame 0 viewpoint (the path loops).
//
// forest (the paper's Forest)
//   4 * size trees on a jittered grid 7 m apart, on a bilinear subdivided ground plane whose
//   resolution grows with the forest. Trees are Catmull-Clark cages: a tapered 8-sided trunk
//   with caps whose top rim carries `crease` tags (three trunk variants, each with its own
//   Bend deformation, so trees sway at different phases), 5 to 7 branches (6-sided tubes,
//   two variants, instanced with rotations) and clusters of 24 small bent leaf cages (3x2 quads
//   each, two cluster variants) at three places along each branch and on top. A tree's crown
//   node follows its trunk's sway by keyframes and its leaf clusters rock slightly. Lights:
//   sun-like quad and a dim blue sky panel. Camera: walks from the forest's edge along an aisle
//   between tree columns (frame 0: low, looking in; frame 30: inside; frame 59: risen above
//   the canopy's edge, looking down into it).
//
// shadow_wall (the paper's Figure 9)
//   A 40 m by 8 m stone wall stands behind the camera (outside its view) between a large quad
//   light and a few foreground boxes and columns on a ground plane; the wall's top cuts through
//   the light, so the foreground lies in its penumbra (about 80% of the light hidden at the
//   bottom of the image, 50% at the objects, none near the horizon). The wall is one closed
//   bilinear cage with a relief of stones and recessed mortar joints (random half bond from
//   the seed); its detail (stones per course, courses) grows with sqrt(size), so its base
//   patch count grows linearly with size while only shadow rays ever reach it. The foreground objects
//   shift and turn slightly over the frames; the camera is fixed.
//
// displacement
//   A 16 m subdivided bilinear plane (displacement: waves, 0.15 m, 8 cycles per texture unit;
//   uv spans [0,1] over the plane) that also undulates by a Wave deformation, a rotating
//   Catmull-Clark cube cage (becomes sphere-like; displacement: noise) and a few small
//   displaced rocks, under a quad light at a grazing angle (12 degrees above the horizon) so
//   the relief casts long shadows, plus a dim fill panel. Resolution grows with sqrt(size) per
//   side. The camera orbits slowly.
//
// `size` must lie in 1..256. Unknown names and sizes out of range throw razor::Error.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "razor/scene/scene.h"

namespace razor {

struct GeneratorOptions {
  int size = 1;
  uint64_t seed = 1;
};

constexpr int kMaxGeneratorSize = 256;

// The names generateScene accepts, in a fixed order.
std::vector<std::string> generatorNames();
bool isGeneratorName(const std::string& name);

// Builds the named scene, posed at frame 0 (node transforms, deformed cages, camera, world
// transforms and bounds up to date; call scene.animate(frame) for any other frame). Throws
// razor::Error for an unknown name (the message lists the valid ones) or a size out of range.
Scene generateScene(const std::string& name, const GeneratorOptions& options);

}  // namespace razor
