// The watertightness check of one closed mesh through the binary's engine (`razor verify
// watertight`), and the sweep of every closed shape at the origin and far from it (`razor verify
// sweep`, `make robustness`).
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "razor/scene/scene.h"
#include "razor/verify/cases.h"
#include "razor/verify/engine_probe.h"
#include "razor/verify/shapes.h"

namespace razor::verify {

// ---------------------------------------------------------------------------------------------
// The user-facing watertightness check (`razor verify watertight`)

struct WatertightOptions {
  int rays = 10000;
  Vec3f offset{0.f};
  float scale = 1;
  Vec3f rotateAxis{0, 0, 1};
  float rotateDegrees = 0;
  int maxLevel = -1;  // the finest level pair's fine level; -1: the finest affordable (at most 256 cells per patch side)
  uint64_t seed = 1;
  int threads = 2;
  ProbeOptions probe;  // which engine and its tessellation settings
};

struct WatertightResult {
  CaseResult result;  // counts over all rays; details per level pair, single rays and packets
  std::string engine;
  int maxLevel = 0;
  LevelCounts counts;
};

// Lines through the closed mesh (placed under scale, rotation and offset, its faces wound
// outward) and rays from inside along them, through the binary's engine at every level pair
// from 0 to maxLevel (engine_probe.h: runWatertightExperiment), traced with the mesh's own
// scheme (Catmull-Clark meshes as their limit surfaces). Throws razor::Error when the mesh is not
// closed or cannot be oriented, and when single precision cannot hold the shape at that scale
// and offset (naming the coordinate, its spacing and the finest edge).
WatertightResult verifyWatertight(const Mesh& mesh, const WatertightOptions& options);

// ---------------------------------------------------------------------------------------------
// The watertightness sweep

struct SweepOptions {
  int rays = 100000;      // per shape and placement, single rays (as many again in packets)
  int maxLevel = -1;      // -1: each shape's finest affordable level
  float farOffset = 1.5e5f;
  uint64_t seed = 1;
  int threads = 2;
};
struct SweepRow {
  std::string shape, scheme, placement, engine;
  int maxLevel = 0;
  LevelCounts counts;
  Status status = Status::Pass;
  std::string refused;  // why the shape was not verified (Skip), e.g. float cannot hold it
  double seconds = 0;
};
// verifyWatertight of every shape at the origin and `farOffset` from it along (1, 1, 1), rotated
// 23 degrees about (1, 2, 3).
std::vector<SweepRow> watertightSweep(const std::vector<ClosedShape>& shapes, const SweepOptions& options,
                                      const std::function<void(const std::string&)>& progress = {});
nlohmann::json sweepJson(const std::vector<SweepRow>& rows);


}  // namespace razor::verify
