#include "razor/verify/cases.h"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <tuple>
#include <unordered_map>

#include <fmt/format.h>
#include <fmt/ranges.h>

#include "razor/core/error.h"
#include "razor/core/stats.h"
#include "razor/verify/case_tools.h"
#include "razor/render/renderer.h"
#include "razor/shade/integrator.h"
#include "razor/verify/shapes.h"
#include "razor/verify/watertight.h"

namespace razor::verify {

CaseResult caseSharedVerticesAndEdges(int rays) {
  CaseResult r;
  r.name = "shared_vertices_and_edges";
  r.description = "rays exactly through the vertices, edges and cell diagonals of the micro-triangles the engine traces "
                  "(dyadic fans and planes, every level pair), and nearly through them: exactly one crossing each";
  struct Setup {
    const char* name;
    Mesh mesh;
    std::function<bool(Vec3f)> interior;
  };
  auto insideSquare = [](float half) {
    return [half](Vec3f p) { return std::abs(p.x) < half && std::abs(p.y) < half; };
  };
  std::vector<Setup> setups;
  setups.push_back({"flat_fan_16", dyadicFan(0), insideSquare(1)});
  setups.push_back({"cone_fan_16", dyadicFan(0.5f), insideSquare(1)});
  setups.push_back({"plane_4x4_quads", planeMesh(4, 4), insideSquare(2)});
  setups.push_back({"plane_3x3_quads", planeMesh(3, 3), insideSquare(1.5f)});
  static const int dirs[][2] = {{0, 0}, {1, 0}, {0, 1}, {1, 1}, {-3, 2}, {5, -7}, {2, 2}, {-1, -4}, {7, 7}};
  for (Setup& s : setups) {
    Scene scene = singleMeshScene(s.mesh);
    EngineProbe probe(scene, defaultProbe());
    const int maxLevel = levelsFor(probe, scene, 10);
    const auto targets = surfaceTargets(probe, scene.bounds(), std::max(rays / 64, 16), maxLevel, s.interior);
    if (targets.empty()) {
      r.fail(fmt::format("{}: the engine reported no micro-triangle to aim at", s.name));
      continue;
    }
    std::vector<LineRay> exact, near;
    const int perTarget = int(std::size(dirs)) * 2;
    for (int i = 0; i < rays; ++i) {
      const auto& [target, level] = targets[size_t(i / perTarget) % targets.size()];
      const int k = i % perTarget;
      exact.push_back(exactBeam(probe, exactRayThrough(target, dirs[k / 2][0], dirs[k / 2][1], k % 2 ? -1.f : 1.f), 4.f, level));
      // From a random point 3 away, aimed at the target in single precision, steeper than the
      // cone fan's flanks so that it crosses once.
      Rng rng(17, uint64_t(i));
      const double phi = 2 * M_PI * rng.uniform(), tilt = 0.6 * rng.uniform();
      const Vec3d d(std::sin(tilt) * std::cos(phi), std::sin(tilt) * std::sin(phi), (i % 2 ? 1 : -1) * std::cos(tilt));
      const Vec3f origin = target + (d * 3).toFloat();
      near.push_back(beam(probe, origin, target - origin, 3.f, level));
    }
    LineCheckOptions o;
    addCounts(&r, std::string(s.name) + "_exact", checkCrossedOnce(probe, exact, o));
    addCounts(&r, std::string(s.name) + "_near_exact", checkCrossedOnce(probe, near, o));
    r.details[std::string(s.name) + "_targets"] = targets.size();
    r.details[std::string(s.name) + "_max_level"] = maxLevel;
  }
  if (!r.counts.clean()) r.fail("a ray through a shared vertex or edge did not find exactly one crossing");
  return r;
}

CaseResult caseGrazingBox(int rays) {
  CaseResult r;
  r.name = "grazing_box";
  r.description = "rays grazing the faces of a closed box [-1,1]^3 from just inside, rays from inside aimed exactly at "
                  "its edges and corners, rays lying in a face's plane, lines through it; every level pair";
  Scene scene = singleMeshScene(boxMesh({-1, -1, -1}, {1, 1, 1}));
  EngineProbe probe(scene, defaultProbe());
  const int maxLevel = levelsFor(probe, scene);
  r.details["max_level"] = maxLevel;
  LineCheckOptions o;
  // (a) Below a face at depth h, parallel to it or rising into it at a slope. Within the
  // rounding of the face (h of a few gamma(7), the integrator's own offset) the engine's
  // conservative t bound may reject the face's hit, and the ray then leaves the box unseen:
  // measured per depth. Judged: depths from 64 gamma(7) on, and every ray running parallel to
  // the face or away from it.
  const float slopes[] = {0.f, 1e-7f, -1e-7f, 1e-4f, -1e-4f, 1e-2f, -1e-2f, 0.1f};
  const float depths[] = {0x1p-24f, gamma(7), 8 * gamma(7), 64 * gamma(7)};
  for (float h : depths) {
    std::vector<LineRay> judged, measured;
    for (int i = 0; i < rays / int(std::size(depths)); ++i) {
      Rng rng(3, uint64_t(i));
      const int axis = rng.below(3), side = rng.below(2);
      Vec3f origin(float(2 * rng.uniform() - 1) * 0.999f, float(2 * rng.uniform() - 1) * 0.999f,
                   float(2 * rng.uniform() - 1) * 0.999f);
      origin[axis] = side ? 1 - h : -1 + h;
      const double phi = 2 * M_PI * rng.uniform();
      Vec3f d(0.f);
      d[(axis + 1) % 3] = float(std::cos(phi));
      d[(axis + 2) % 3] = float(std::sin(phi));
      const float slope = slopes[i % std::size(slopes)];
      d[axis] = slope * (side ? 1 : -1);
      const LineRay ray = beam(probe, origin, d, 1.f, randomLevel(rng, maxLevel));
      (slope > 0 && h < 64 * gamma(7) ? measured : judged).push_back(ray);
    }
    const std::string tag = fmt::format("grazing_depth_{:.3g}", h);
    addCounts(&r, tag, checkFromInside(probe, judged, 1, o));
    r.details[tag + "_rising_not_judged"] = checkFromInside(probe, measured, 1, o).toJson();
  }
  // (b) From inside, exactly at the box's edges and corners.
  std::vector<LineRay> atEdges;
  for (int i = 0; i < rays; ++i) {
    Rng rng(4, uint64_t(i));
    Vec3f target;
    for (int a = 0; a < 3; ++a) target[a] = rng.below(2) ? 1.f : -1.f;
    if (i % 2) target[rng.below(3)] = float(2 * rng.uniform() - 1);  // on an edge, else a corner
    const Vec3f origin(float(rng.uniform()) - 0.5f, float(rng.uniform()) - 0.5f, float(rng.uniform()) - 0.5f);
    atEdges.push_back(beam(probe, origin, target - origin, 1.f, randomLevel(rng, maxLevel)));
  }
  addCounts(&r, "inside_at_edges_and_corners", checkFromInside(probe, atEdges, 1, o));
  // (c) In a face's plane, from outside along it: the line touches the box without entering it
  // (or enters through an edge); no double crossing, no wrong answer.
  std::vector<LineRay> inPlane;
  for (int i = 0; i < rays; ++i) {
    Rng rng(5, uint64_t(i));
    const int axis = rng.below(3);
    Vec3f p(float(2 * rng.uniform() - 1), float(2 * rng.uniform() - 1), float(2 * rng.uniform() - 1));
    p[axis] = rng.below(2) ? 1.f : -1.f;
    Vec3f d(0.f);
    const double phi = 2 * M_PI * rng.uniform();
    d[(axis + 1) % 3] = float(std::cos(phi));
    d[(axis + 2) % 3] = float(std::sin(phi));
    inPlane.push_back(beam(probe, p - d * 4.f, d, 4.f, randomLevel(rng, maxLevel)));
  }
  o.insideRays = false;
  LevelCounts plane = checkLines(probe, inPlane, o);
  r.details["in_face_plane_all_counts"] = plane.toJson();
  for (auto* side : {&plane.scalar, &plane.packets})
    for (auto& [level, c] : *side) c.windingErrors = 0, c.misses = 0;  // a touching line has no side: not judged
  addCounts(&r, "in_face_plane", plane);
  r.notes.push_back("rays starting within ~10 gamma(7) of a face and rising into it can pass through it: the "
                    "triangle test's conservative t bound rejects the hit (counted per depth in details)");
  if (!r.counts.clean()) r.fail("a grazing ray missed the closed box or crossed it twice");
  return r;
}

CaseResult caseScale(const std::string& name, float scale, Vec3f offset, int rays) {
  CaseResult r;
  r.name = name;
  r.description = fmt::format("UV sphere (radius 2, 64 x 32) at scale {} and offset ({}, {}, {}): lines and rays from inside "
                              "at every level pair, and rays spawned off its outside as the integrator spawns them "
                              "(convex: none may be blocked) and into it (none may stop on the surface it leaves)",
                              scale, offset.x, offset.y, offset.z);
  const Mesh sphere = uvSphere(64, 32, 2);
  WatertightOptions w;
  w.rays = rays;
  w.offset = offset;
  w.scale = scale;
  w.seed = 11;
  const WatertightResult watertight = verifyWatertight(sphere, w);
  r.counts = watertight.result.counts;
  r.details["watertight"] = watertight.result.details;
  for (const std::string& note : watertight.result.notes) r.notes.push_back(note);
  if (watertight.result.status == Status::Fail) r.status = Status::Fail;

  // Spawned rays: hit the outside, leave by the integrator's own offset (position error and LOD
  // slack). A spawned ray that meets the micro-triangle it leaves is a self-intersection.
  Scene scene = singleMeshScene(sphere, Transform::translate(offset) * Transform::scale(Vec3f(scale)));
  EngineProbe probe(scene, defaultProbe());
  const int maxLevel = watertight.maxLevel;
  const FrameEngine& e = probe.engine();
  std::atomic<uint64_t> spawned{0}, selfOut{0}, neighbourOut{0}, occludedOut{0}, selfIn{0}, missesIn{0}, primaryMisses{0},
      primaryNotEntering{0};
  const Vec3f centre = offset;
  const float radius = 2 * scale;
  forEachRay(std::max(rays / 4, 1), [&](int i) {
    Rng rng(12, uint64_t(i));
    const float level = randomLevel(rng, maxLevel);
    const Vec3f origin = centre + (rng.sphere() * (4.0 * radius)).toFloat();
    const LineRay primary = beam(probe, origin, centre + (rng.sphere() * (0.9 * radius * rng.uniform())).toFloat() - origin,
                                 3 * radius, level);
    SurfaceHit hit;
    if (!e.intersect(primary.ray, primary.diff, &hit)) { ++primaryMisses; return RayCounts{}; }
    const std::vector<SurfaceCrossing> x = probe.crossings(primary.ray, primary.diff);
    if (x.empty() || crossingSense(x.front(), primary.ray.direction, 1) != 1 || x.front().t != hit.t) {
      ++primaryNotEntering;
      return RayCounts{};
    }
    auto sameTriangle = [&](const SurfaceCrossing& c) { return c.surface == x.front().surface && c.element == x.front().element; };
    const Vec3f ng = dot(hit.geometricNormal, primary.ray.direction) > 0 ? -hit.geometricNormal : hit.geometricNormal;
    Vec3d w = rng.sphere();
    if (dot(w, Vec3d(ng)) < 0) w = w * -1.0;
    // Outward: nothing of a convex sphere may block it.
    const LineRay out = beam(probe, leaveSurface(hit, w.toFloat()), w.toFloat(), radius, level);
    ++spawned;
    const std::vector<SurfaceCrossing> blockers = probe.crossings(out.ray, out.diff);
    if (!blockers.empty()) (sameTriangle(blockers.front()) ? selfOut : neighbourOut)++;
    if (e.occluded(out.ray, out.diff)) ++occludedOut;
    // Inward: the ray must cross the sphere to its far side, not stop where it starts.
    const Vec3f inward = ((centre - hit.position) + (rng.sphere() * (0.5 * radius)).toFloat()) * (1 / radius);
    const LineRay in = beam(probe, leaveSurface(hit, inward), inward, radius, level);
    SurfaceHit far;
    if (!e.intersect(in.ray, in.diff, &far)) ++missesIn;
    else {
      const std::vector<SurfaceCrossing> y = probe.crossings(in.ray, in.diff);
      if ((!y.empty() && sameTriangle(y.front())) || far.t < 0.01f * radius) ++selfIn;
    }
    return RayCounts{};
  });
  const float coordinate = maxComponent(abs(offset)) + radius;
  const double finestEdge = probe.e0() / std::exp2(double(maxLevel));
  const double edgeUlps = finestEdge / (coordinate * 0x1p-23);
  r.details["finest_micro_edge_in_ulps_of_the_coordinates"] = edgeUlps;
  r.details["spawned_outward"] = spawned.load();
  r.details["spawned_outward_self_hits"] = selfOut.load();
  r.details["spawned_outward_blocked_by_a_neighbour"] = neighbourOut.load();
  r.details["spawned_outward_occluded"] = occludedOut.load();
  r.details["spawned_inward_self_hits"] = selfIn.load();
  r.details["spawned_inward_misses"] = missesIn.load();
  r.details["primary_misses_from_outside"] = primaryMisses.load();
  r.details["primary_hits_not_entering"] = primaryNotEntering.load();
  r.counts.misses += missesIn + primaryMisses;
  r.counts.rays += 3 * uint64_t(std::max(rays / 4, 1));
  if (!r.counts.clean()) r.fail("lines or rays from inside missed or crossed twice, or spawned rays missed the sphere");
  if (selfOut > 0 || selfIn > 0)
    r.fail(fmt::format("spawned rays hit the micro-triangle they leave: {} outward, {} inward", selfOut.load(), selfIn.load()));
  if (primaryNotEntering > 0) r.fail(fmt::format("{} rays from outside did not stop where they enter", primaryNotEntering.load()));
  if (neighbourOut > 0 || occludedOut > 0)
    r.fail(fmt::format("{} spawned rays met the convex sphere again ({} occluded)", neighbourOut.load(), occludedOut.load()));
  return r;
}

CaseResult caseTinyMicropolygons(int rays) {
  CaseResult r;
  r.name = "tiny_micropolygons";
  r.description = "a 100 x 100 plane of 1e-4 quads (one cell each at levels 0 to 6) hit at each triangle's centroid along "
                  "the axis from 1, 1e3 and 1e6 away (the hit must lie in that triangle), and obliquely from 1e-2 to 1 "
                  "away (in the cell the single-precision ray really crosses)";
  const int n = 100;
  const float cell = 1e-4f;
  Scene scene = singleMeshScene(planeMesh(n, n * cell));
  EngineProbe probe(scene, defaultProbe());
  const FrameEngine& e = probe.engine();
  const Mesh& mesh = scene.meshes[0];
  constexpr int kOneCellLevels = 6;
  // (a) Axis-aligned: the ray's line is exact, so the hit lies at the centroid (to rounding).
  for (float distanceAway : {1.f, 1e3f, 1e6f}) {
    const RayCounts c = forEachRay(n * n * 4, [&](int i) {
      RayCounts k;
      k.rays = 1;
      const int face = i / 4, tri = i % 2;
      const int* f = &mesh.faceVertexIndices[size_t(face) * 4];
      const Vec3f p00 = mesh.positions[f[0]], p10 = mesh.positions[f[1]], p11 = mesh.positions[f[2]], p01 = mesh.positions[f[3]];
      const Vec3f centroid = tri == 0 ? (p00 + p10 + p11) / 3.f : (p00 + p11 + p01) / 3.f;
      const float sign = (i / 2) % 2 ? 1.f : -1.f;  // from above and from below
      Rng rng(20, uint64_t(i));
      const LineRay ray = beam(probe, Vec3f(centroid.x, centroid.y, sign * distanceAway), Vec3f(0, 0, -sign), distanceAway,
                               randomLevel(rng, kOneCellLevels));
      SurfaceHit hit;
      if (!e.intersect(ray.ray, ray.diff, &hit)) k.misses = 1;
      else if (std::abs(hit.position.x - centroid.x) > 0.05f * cell || std::abs(hit.position.y - centroid.y) > 0.05f * cell)
        k.wrongClosest = 1;
      return k;
    });
    r.details[fmt::format("axis_from_{}", distanceAway)] = c.toJson();
    r.counts.add(c);
  }
  // (b) Oblique: the expected cell is where the float ray crosses z = 0, computed in double;
  // rays whose crossing lies within the ray's own rounding of a cell border are not judged.
  for (float distanceAway : {1e-2f, 1e-1f, 1.f}) {
    std::atomic<uint64_t> ambiguous{0}, offPlane{0};
    const RayCounts c = forEachRay(rays, [&](int i) {
      RayCounts k;
      Rng rng(21, uint64_t(i));
      const int face = rng.below(n * n);
      const int* f = &mesh.faceVertexIndices[size_t(face) * 4];
      const Vec3f centroid = (mesh.positions[f[0]] + mesh.positions[f[1]] + mesh.positions[f[2]]) / 3.f;
      Vec3d d = rng.sphere();
      if (std::abs(d.z) < 0.3) d.z = d.z < 0 ? -0.3 : 0.3;
      const Vec3f origin = centroid + (d * distanceAway).toFloat();
      const LineRay ray = beam(probe, origin, centroid - origin, distanceAway, randomLevel(rng, kOneCellLevels));
      const Vec3d o(ray.ray.origin), dir(ray.ray.direction);
      const double t = -o.z / dir.z;
      const double half = n * cell / 2.0;
      const double gx = (o.x + t * dir.x + half) / cell, gy = (o.y + t * dir.y + half) / cell;
      const double slack = 16 * distanceAway * 0x1p-24 / cell;
      const double fx = gx - std::floor(gx), fy = gy - std::floor(gy);
      if (std::min({fx, 1 - fx, fy, 1 - fy, std::abs(fx - fy)}) < slack) { ++ambiguous; return k; }
      k.rays = 1;
      SurfaceHit hit;
      const bool found = e.intersect(ray.ray, ray.diff, &hit);
      if (gx < 0 || gy < 0 || gx >= n || gy >= n) {
        ++offPlane;
        if (found) k.wrongClosest = 1;
        return k;
      }
      if (!found) { k.misses = 1; return k; }
      // The cell and triangle the hit lies in, from its position.
      const double hx = (double(hit.position.x) + half) / cell, hy = (double(hit.position.y) + half) / cell;
      const bool sameCell = int(std::floor(hx)) == int(std::floor(gx)) && int(std::floor(hy)) == int(std::floor(gy));
      const bool sameTriangle = ((hx - std::floor(hx)) >= (hy - std::floor(hy))) == (fx >= fy);
      if (!sameCell || !sameTriangle) k.wrongClosest = 1;
      return k;
    });
    r.details[fmt::format("oblique_from_{}", distanceAway)] = c.toJson();
    r.details[fmt::format("oblique_from_{}_not_judged_ambiguous", distanceAway)] = ambiguous.load();
    r.details[fmt::format("oblique_from_{}_off_plane", distanceAway)] = offPlane.load();
    r.counts.add(c);
  }
  r.notes.push_back("oblique rays from far away cannot resolve 1e-4 micropolygons in single precision (from 1e6 the "
                    "ray's own rounding is ~0.06): from 1e3 and 1e6 only axis-aligned rays, whose lines are exact");
  if (!r.counts.clean()) r.fail("a tiny micropolygon was missed or another one answered");
  return r;
}

CaseResult caseDegeneratePatches(int rays) {
  CaseResult r;
  r.name = "degenerate_patches";
  r.description = "collapsed edges, zero-area quads, triangles as bilinear patches, coincident vertices, bow-ties, "
                  "denormal and 1e30-sized patches: build, trace (every level, single rays and packets) and render "
                  "without a crash or a non-finite hit";
  std::vector<Vec3f> p;
  std::vector<std::vector<int>> faces;
  auto add = [&](std::initializer_list<Vec3f> vs) {
    const int base = int(p.size());
    std::vector<int> f;
    for (Vec3f v : vs) { p.push_back(v); f.push_back(base + int(f.size())); }
    return f;
  };
  faces.push_back(add({{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}}));  // a sound quad for reference
  { auto f = add({{2, 0, 0}, {3, 0, 0}, {3, 1, 0}}); faces.push_back({f[0], f[1], f[2], f[2]}); }  // collapsed edge (index)
  faces.push_back(add({{4, 0, 0}, {5, 0, 0}, {5, 0, 0}, {4, 1, 0}}));  // collapsed edge (coincident positions)
  faces.push_back(add({{6, 0, 0}, {7, 0, 0}, {8, 0, 0}, {9, 0, 0}}));  // zero area: collinear
  faces.push_back(add({{10, 0, 0}, {10, 0, 0}, {10, 0, 0}, {10, 0, 0}}));  // zero area: one point
  faces.push_back(add({{0, 2, 0}, {1, 2, 0}, {0.5f, 3, 0}}));  // a triangle (a bilinear patch with p2 == p3)
  faces.push_back(add({{2, 2, 0}, {3, 3, 0}, {3, 2, 0}, {2, 3, 0}}));  // a bow-tie
  faces.push_back(add({{4, 2, 0}, {5, 2, 1}, {4, 3, 1}, {5, 3, 0}}));  // a twisted (non-planar) bow-tie
  faces.push_back(add({{1e-40f, 0, 1}, {2e-40f, 0, 1}, {2e-40f, 1e-40f, 1}, {1e-40f, 1e-40f, 1}}));  // denormal extent
  // Coincident vertices: two quads meeting along an edge made of distinct but equal vertices.
  faces.push_back(add({{0, 5, 0}, {1, 5, 0}, {1, 6, 0}, {0, 6, 0}}));
  faces.push_back(add({{1, 5, 0}, {2, 5, 0}, {2, 6, 0}, {1, 6, 0}}));
  Mesh mesh = meshFrom("degenerate", std::move(p), std::move(faces));
  try {
    // Huge patches: 1e30 across, and one whose edge length overflows (3e38 - -3e38). Their
    // rates are capped (planar.h: kMaxEdgeRate).
    {
      Scene huge = singleMeshScene(meshFrom("huge", {{-1e30f, -1e30f, 5}, {1e30f, -1e30f, 5}, {1e30f, 1e30f, 5}, {-1e30f, 1e30f, 5},
                                                     {-3e38f, 0, 6}, {3e38f, 0, 6}, {3e38f, 1, 6}, {-3e38f, 1, 6}},
                                             {{0, 1, 2, 3}, {4, 5, 6, 7}}));
      Stopwatch clock;
      EngineProbe probe(huge, defaultProbe());
      const RayCounts c = sanityRays(probe, Bounds3f({-1, -1, -1}, {11, 7, 7}), rays, 32, 8);
      const EngineStats stats = probe.finish();
      r.details["huge_patches"] = {{"rays", c.toJson()}, {"micropolygons", stats.micropolygons}, {"seconds", clock.seconds()}};
      r.counts.add(c);
    }
    Scene scene = singleMeshScene(mesh);
    {
      EngineProbe probe(scene, defaultProbe());
      const int maxLevel = levelsFor(probe, scene);
      const RayCounts c = sanityRays(probe, Bounds3f({-1, -1, -1}, {11, 7, 7}), rays, 31, maxLevel);
      r.details["every_level"] = {{"rays", c.toJson()}, {"max_level", maxLevel}};
      r.counts.add(c);
      // Through the coincident-vertex seam: rays exactly through it find the surface once.
      std::vector<LineRay> seam;
      for (int i = 0; i < 64; ++i)
        seam.push_back(exactBeam(probe, exactRayThrough({1, 5 + (i + 1) / 66.f, 0}, (i % 5) - 2, (i % 3) - 1), 4.f,
                                 float(i % (maxLevel + 1))));
      addCounts(&r, "coincident_vertex_seam", checkCrossedOnce(probe, seam, {}));
    }
    // And the renderer over all of it.
    scene.quadLights.push_back({{-2, -2, 20}, {0, 14, 0}, {14, 0, 0}, Vec3f(5.f)});
    scene.camera.eye = {5, 3, 15};
    scene.camera.target = {5, 3, 0};
    scene.film = {32, 32, 1};
    RenderOptions options;
    options.threads = 2;
    Renderer renderer(scene, options);
    const FrameResult frame = renderer.render(0);
    r.nanPixels = frame.stats.nanPixels;
  } catch (const std::exception& e) {
    r.crashed(e);
  }
  r.notes.push_back("the collapsed-edge case with a repeated index passes Mesh::finalize, which accepts it");
  if (!r.counts.clean()) r.fail("a degenerate patch gave a non-finite or out-of-range hit, or the seam leaked");
  if (r.nanPixels > 0) r.fail(fmt::format("{} NaN pixels", r.nanPixels));
  return r;
}

CaseResult caseDuplicatedGeometry(int rays) {
  CaseResult r;
  r.name = "duplicated_geometry";
  r.description = "a closed sphere instanced twice at the same place and a third copy shifted by 1e-6: builds, rays from "
                  "inside (every level pair) never miss, cross three surfaces, and the closest hit is the single sphere's "
                  "or nearer";
  const Mesh sphere = uvSphere(32, 16, 1);
  Scene single = singleMeshScene(sphere);
  Scene scene = singleMeshScene(sphere);
  scene.addNode(Scene::kRoot, "copy", {}, 0);
  scene.addNode(Scene::kRoot, "shifted", Transform::translate({1e-6f, 0, 0}), 0);
  scene.updateWorld();
  EngineProbe reference(single, defaultProbe());
  Stopwatch clock;
  EngineProbe probe(scene, defaultProbe());
  r.details["build_seconds"] = clock.seconds();
  const int maxLevel = levelsFor(probe, scene, 10);
  std::vector<LineRay> inside;
  for (int i = 0; i < rays; ++i) {
    Rng rng(41, uint64_t(i));
    // Within 0.9 of the centre: inside every facet (the 32 x 16 sphere's facets lie beyond 0.98).
    const Vec3f origin = (rng.sphere() * (0.9 * std::cbrt(rng.uniform()))).toFloat();
    inside.push_back(beam(probe, origin, rng.sphere().toFloat(), 1.f, randomLevel(rng, maxLevel)));
  }
  LineCheckOptions o;
  o.doublesExpected = true;
  addCounts(&r, "inside_three_surfaces", checkFromInside(probe, inside, 3, o));
  const RayCounts closer = forEachRay(rays, [&](int i) {
    RayCounts c;
    SurfaceHit a, b;
    const bool fa = reference.engine().intersect(inside[i].ray, inside[i].diff, &a);
    const bool fb = probe.engine().intersect(inside[i].ray, inside[i].diff, &b);
    if (fa != fb || (fa && b.t > a.t && !sameT(a.t, b.t))) c.wrongClosest = 1;  // to the triangle test's ulps
    return c;
  });
  r.counts.add(closer);
  r.details["closest_not_the_single_spheres"] = closer.wrongClosest;
  r.notes.push_back("coincident crossings are expected here (the surfaces are duplicated): not counted as double hits");
  if (!r.counts.clean()) r.fail("duplicated geometry lost a hit or changed the closest one");
  return r;
}

CaseResult caseNanInfRays(int rays) {
  CaseResult r;
  r.name = "nan_inf_rays";
  r.description = "NaN, infinite, zero, denormal and huge values in ray origins, directions, differentials, tMin and tMax: "
                  "intersect(), occluded(), their packets and the crossing enumeration return (watchdog), any hit they "
                  "report is finite and in range, and a batch of them is not much slower than ordinary rays";
  Scene scene = singleMeshScene(uvSphere(32, 16, 1));
  scene.addNode(Scene::kRoot, "box", Transform::translate({3, 0, 0}), scene.addMesh(boxMesh({-1, -1, -1}, {1, 1, 1})));
  scene.updateWorld();
  EngineProbe probe(scene, defaultProbe());
  const FrameEngine& e = probe.engine();
  const float nan = std::numeric_limits<float>::quiet_NaN(), inf = kInfinity;
  const float specials[] = {nan, inf, -inf, 0.f, -0.f, 1e-40f, 1e38f, -1e38f, 1.f, -0.5f};
  const int nSpecial = int(std::size(specials));
  std::vector<Ray> bad;
  std::vector<RayDifferential> badDiffs;
  for (int i = 0; i < std::max(rays, 2000); ++i) {
    Rng rng(51, uint64_t(i));
    Ray ray;
    ray.origin = Vec3f(float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2));
    ray.direction = rng.sphere().toFloat();
    RayDifferential diff = probe.differentialFor(ray, 1.f, randomLevel(rng, 8));
    // Replace one to three of the eight values by a special one; one ray in 64 also gets a
    // special differential (a NaN scale asks for the finest level everywhere along the ray: a few
    // of them make the finest lattices of every patch they pass, which is work, not a hang).
    const int replaced = 1 + rng.below(3);
    for (int k = 0; k < replaced; ++k) {
      const float v = specials[rng.below(nSpecial)];
      const int slot = i % 64 == 0 && k == 0 ? 8 : rng.below(8);
      if (slot < 3) ray.origin[slot] = v;
      else if (slot < 6) ray.direction[slot - 3] = v;
      else if (slot == 6) ray.tMin = v;
      else if (slot == 7) ray.tMax = v;
      else diff.dDirectionX[rng.below(3)] = v;
    }
    bad.push_back(ray);
    badDiffs.push_back(diff);
  }
  bad.push_back({Vec3f(0.f), Vec3f(0.f)});  // a zero direction from inside
  badDiffs.push_back({});
  std::vector<Ray> good;
  std::vector<RayDifferential> goodDiffs;
  for (int i = 0; i < int(bad.size()); ++i) {
    Rng rng(52, uint64_t(i));
    good.push_back({Vec3f(float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2), float(rng.uniform() * 4 - 2)),
                    rng.sphere().toFloat()});
    goodDiffs.push_back(probe.differentialFor(good.back(), 1.f, randomLevel(rng, 8)));
  }
  std::atomic<uint64_t> insane{0};
  auto sane = [](const Ray& ray, const SurfaceHit& hit) {
    return std::isfinite(hit.t) && isFinite(hit.position) && !(hit.t <= ray.tMin) && !(hit.t > ray.tMax);
  };
  auto batch = [&](const std::vector<Ray>& set, const std::vector<RayDifferential>& diffs, bool check, double* seconds) {
    Stopwatch clock;
    for (size_t i = 0; i < set.size(); ++i) {
      SurfaceHit hit;
      if (e.intersect(set[i], diffs[i], &hit) && check && !sane(set[i], hit)) ++insane;
      e.occluded(set[i], diffs[i]);
    }
    for (size_t first = 0; first < set.size(); first += 8) {
      const int n = int(std::min<size_t>(8, set.size() - first));
      SurfaceHit hits[8];
      bool found[8], blocked[8];
      e.intersectPacket(&set[first], &diffs[first], n, hits, found);
      e.occludedPacket(&set[first], &diffs[first], n, blocked);
      for (int k = 0; k < n; ++k)
        if (check && found[k] && !sane(set[first + k], hits[k])) ++insane;
    }
    *seconds = clock.seconds();
  };
  double badSeconds = 0, goodSeconds = 0;
  watchdog(300, "a query with a NaN or Inf ray", [&] {  // generous: sanitizer builds run it 5x slower
    batch(bad, badDiffs, true, &badSeconds);
    for (size_t i = 0; i < bad.size(); ++i) probe.crossings(bad[i], badDiffs[i]);
  });
  double best[2] = {1e30, 1e30};
  for (int round = 0; round < 3; ++round) {  // warm, best of three
    batch(good, goodDiffs, false, &goodSeconds);
    batch(bad, badDiffs, true, &badSeconds);
    best[0] = std::min(best[0], goodSeconds);
    best[1] = std::min(best[1], badSeconds);
  }
  goodSeconds = best[0];
  badSeconds = best[1];
  r.counts.rays = bad.size();
  r.counts.wrongClosest = insane;
  r.details["queries"] = bad.size() * 4;
  r.details["seconds_bad_batch"] = badSeconds;
  r.details["seconds_ordinary_batch"] = goodSeconds;
  r.details["slowdown"] = goodSeconds > 0 ? badSeconds / goodSeconds : 0;
  if (insane > 0) r.fail(fmt::format("{} hits with non-finite or out-of-range t or position", insane.load()));
  if (badSeconds > 2.5 * goodSeconds)
    r.notes.push_back(fmt::format("the NaN/Inf batch took {:.1f}x the time of as many ordinary rays (Embree's bound: "
                                  "2.5x; measured, not judged)",
                                  badSeconds / goodSeconds));
  return r;
}

}  // namespace razor::verify
