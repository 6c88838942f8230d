// What a visibility engine measured of its frame (FrameEngine::endFrame): the geometry it made,
// its kD-tree and the laziness of its build, its packets, its memory. Owned by the engines; the
// frame loop's record (render/frame_stats.h) holds one, and the report writes it whole
// (writeEngineStats) beside the frame loop's own numbers.
#pragma once

#include <cstdint>
#include <optional>
#include <vector>

#include <nlohmann/json.hpp>

#include "razor/core/traversal_counts.h"

namespace razor {

struct EngineStats {
  double timeTessellate = 0, timeKdBuild = 0;  // the two parts of the frame's build time
  uint64_t basePatches = 0, grids = 0, micropolygons = 0, gridVertices = 0;
  uint64_t patchesBuilt = 0;  // base patches that got any geometry (all of them, when eager)
  int uniformLevel = -1;      // the one level of a uniform-LOD frame; -1 when adaptive
  std::vector<uint64_t> latticesPerLevel;  // grids made per discrete level (multires engines)
  uint64_t kdNodes = 0, kdLeaves = 0, kdMaxDepth = 0;
  int kdTrees = 1;       // kD-trees walked (per_thread_trees: one per thread that traced)
  double kdSahCost = 0;  // over the nodes built (a lazy node never reached counts as a leaf)
  // Laziness of the frame's kD-tree build (paper 4.2.2): lazy nodes expanded and never reached,
  // proxy openings and the items split searches looked at; scene-graph nodes and per-mesh patch
  // clusters opened (of how many), base patches whose bounds the build computed (of basePatches).
  uint64_t kdExpanded = 0, kdPending = 0, kdProxiesOpened = 0, kdCandidates = 0, kdPrimitiveReferences = 0;
  // The merged multi-scale tree (paper 4.2.1): leaves that serve a range of levels and root the
  // next finer level's subtree, the finer levels' subtrees rays started, and the grids
  // (sub-patches) those subtrees were built over.
  uint64_t kdMultiScaleLeaves = 0, kdLevelSubtrees = 0, kdLevelItems = 0;
  // Ray packets (camera rays of a pixel block, shadow and AO rays of two neighbouring points): lanes per
  // packet, packets walked, and the mean share of a packet's lanes still active at the kD nodes
  // it visited (0 without packets).
  int packetWidth = 1;
  uint64_t packets = 0;
  double packetOccupancy = 0;
  uint64_t sceneNodes = 0, sceneNodesOpened = 0, patchClusters = 0, patchClustersOpened = 0;
  uint64_t patchesBounded = 0;
  uint64_t builtMemoryBytes = 0;  // grids + kD-tree made for this frame
  // The traversal's work per ray type, where the engine counted it (variants/counters); absent
  // otherwise, and then so is the JSON's `traversal` object.
  std::optional<TraversalCountsByRayType> traversal;
};

// Writes the record's fields into the frame's JSON object (snake_case keys, see engine_stats.cpp).
void writeEngineStats(const EngineStats& s, nlohmann::json* frame);

}  // namespace razor
