#include "razor/verify/watertight.h"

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

namespace razor::verify {

// ---------------------------------------------------------------------------------------------
// The user-facing watertightness check

WatertightResult verifyWatertight(const Mesh& input, const WatertightOptions& options) {
  if (!(options.scale > 0) || !std::isfinite(options.scale)) throw Error("--scale {} must be a positive finite number", options.scale);
  if (!isFinite(options.offset)) throw Error("--offset must be finite");
  if (!std::isfinite(options.rotateDegrees) || !isFinite(options.rotateAxis) || !(length(options.rotateAxis) > 0))
    throw Error("--rotate must be a finite angle about a non-zero finite axis");
  if (options.rays < 1) throw Error("--rays {} must be at least 1", options.rays);
  if (options.maxLevel >= kMaxLevels) throw Error("--max-level {} must be below {}", options.maxLevel, kMaxLevels);
  const Mesh mesh = orientedOutward(input);
  const Transform toWorld = Transform::translate(options.offset) * Transform::rotate(options.rotateDegrees, options.rotateAxis) *
                            Transform::scale(Vec3f(options.scale));
  Scene scene = singleMeshScene(mesh, toWorld);
  const Bounds3f world = scene.bounds();
  const float diagonal = length(world.diagonal());
  if (!(diagonal > 0) || !std::isfinite(diagonal))
    throw Error("mesh '{}': no finite extent to verify (bounding box diagonal {})", input.name, diagonal);
  WatertightExperiment ex;
  ex.rays = options.rays;
  ex.seed = options.seed;
  ex.orientation = orientationOf(toWorld);
  ex.probe = options.probe;
  ex.probe.threads = options.threads;
  const float m = ex.probe.micropolygonPixels;
  ex.maxLevel = options.maxLevel >= 0 ? options.maxLevel : finestAffordableLevel(scene, diagonal, m);
  // Single precision must hold the shape in its own frame: the engine keeps a mesh far from the
  // origin relative to a local origin (ScenePatchSource: the world image of its object-bounds
  // centre, positions A p + (t - origin) in float), so its lattices carry the rounding of the
  // object-space coordinates (times the scale), never that of the offset. Those need a spacing
  // well below the finest micropolygon edge asked for; the offset itself costs nothing.
  float objectMagnitude = 0;
  for (const Vec3f& p : mesh.positions) objectMagnitude = std::max(objectMagnitude, maxComponent(abs(p)) * options.scale);
  const float spacing = objectMagnitude * 0x1p-23f, finestEdge = diagonal / (m * std::exp2(float(ex.maxLevel)));
  if (spacing > finestEdge / 8)
    throw Error("mesh '{}': single precision cannot hold it at level {}: its coordinates reach {} (float spacing {}), "
                "more than 1/8 of the finest micropolygon edge {}; use a lower --max-level or centre the mesh",
                input.name, ex.maxLevel, objectMagnitude, spacing, finestEdge);
  // The rays are world floats: their origins and aims must resolve the shape where it is.
  const float worldSpacing = maxComponent(max(abs(world.lower), abs(world.upper))) * 0x1p-23f;
  if (worldSpacing > diagonal / 64)
    throw Error("mesh '{}': at offset ({}, {}, {}) world floats are {} apart, more than 1/64 of the shape's {} extent: rays "
                "cannot be aimed at it there",
                input.name, options.offset.x, options.offset.y, options.offset.z, worldSpacing, diagonal);
  const WatertightReport report = runWatertightExperiment(scene, ex);
  WatertightResult out;
  out.engine = report.engine;
  out.maxLevel = ex.maxLevel;
  out.counts = report.counts;
  CaseResult& r = out.result;
  r.name = "watertight";
  r.description = fmt::format("lines through '{}' and rays from inside along them (scale {}, rotation {} deg, offset {},{},{}), "
                              "engine {}, level pairs up to fine level {}",
                              input.name, options.scale, options.rotateDegrees, options.offset.x, options.offset.y,
                              options.offset.z, report.engine, ex.maxLevel);
  r.counts = report.counts.total();
  r.details = report.counts.toJson();
  r.details["engine"] = report.engine;
  r.details["scheme"] = schemeName(mesh.scheme);
  r.details["max_level"] = ex.maxLevel;
  r.details["per_level_frame"] = report.perLevel;
  if (!r.counts.clean())
    r.fail(fmt::format("{} misses, {} double hits, {} winding errors, {} occluded misses, {} wrong closest", r.counts.misses,
                       r.counts.doubleHits, r.counts.windingErrors, r.counts.occludedMisses, r.counts.wrongClosest));
  return out;
}



std::vector<SweepRow> watertightSweep(const std::vector<ClosedShape>& shapes, const SweepOptions& o,
                                      const std::function<void(const std::string&)>& progress) {
  std::vector<SweepRow> rows;
  for (const ClosedShape& shape : shapes) {
    for (const auto& [placement, offset] : {std::pair<std::string, Vec3f>{"origin", Vec3f(0.f)},
                                            std::pair<std::string, Vec3f>{"far_1.5e5", Vec3f(o.farOffset)}}) {
      if (progress) progress(shape.name + " " + placement);
      SweepRow row;
      row.shape = shape.name;
      row.scheme = schemeName(shape.mesh.scheme);
      row.placement = placement;
      Stopwatch clock;
      try {
        WatertightOptions w;
        w.rays = o.rays;
        w.scale = shape.scale;
        w.offset = offset;
        w.rotateDegrees = 23;  // a rotation, so that no face is axis-aligned by accident
        w.rotateAxis = {1, 2, 3};
        w.maxLevel = o.maxLevel;
        w.seed = o.seed;
        w.threads = o.threads;
        const WatertightResult result = verifyWatertight(shape.mesh, w);
        row.engine = result.engine;
        row.maxLevel = result.maxLevel;
        row.counts = result.counts;
        row.status = result.result.status;
      } catch (const Error& e) {
        row.status = Status::Skip;
        row.refused = e.what();
      } catch (const std::exception& e) {
        row.status = Status::Fail;
        row.refused = std::string("threw: ") + e.what();
      }
      row.seconds = clock.seconds();
      rows.push_back(std::move(row));
    }
  }
  return rows;
}

nlohmann::json sweepJson(const std::vector<SweepRow>& rows) {
  nlohmann::json out = nlohmann::json::array();
  for (const SweepRow& r : rows) {
    nlohmann::json j = {{"shape", r.shape},       {"scheme", r.scheme},   {"placement", r.placement},
                        {"engine", r.engine},     {"status", statusName(r.status)},
                        {"max_level", r.maxLevel}, {"seconds", r.seconds}};
    if (!r.refused.empty()) j["refused"] = r.refused;
    j.update(r.counts.toJson());
    out.push_back(j);
  }
  return out;
}

}  // namespace razor::verify
