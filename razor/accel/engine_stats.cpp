#include "razor/accel/engine_stats.h"

namespace razor {

namespace {

// One ray type's counts: each step's {steps, lanes} (TraversalCounts says what they mean).
nlohmann::json traversalJson(const TraversalCounts& c) {
  nlohmann::json j = {{"rays", c.rays}, {"packets", c.packets}};
  for (const TraversalStep& s : kTraversalSteps) j[s.name] = {{"steps", (c.*s.count).steps}, {"lanes", (c.*s.count).lanes}};
  return j;
}

// Every ray type, and the unlabelled queries only where there were any (tests, tools).
nlohmann::json traversalJson(const TraversalCountsByRayType& byType) {
  nlohmann::json j = nlohmann::json::object();
  for (size_t type = 0; type < byType.size(); ++type)
    if (type != kUnlabelledRays || byType[type].rays > 0) j[tracedRayTypeName(type)] = traversalJson(byType[type]);
  return j;
}

}  // namespace

void writeEngineStats(const EngineStats& s, nlohmann::json* frame) {
  const nlohmann::json j = {
      {"time_tessellate_s", s.timeTessellate},
      {"time_kd_build_s", s.timeKdBuild},
      {"base_patches", s.basePatches},
      {"patches_built", s.patchesBuilt},
      {"uniform_level", s.uniformLevel},
      {"lattices_per_level", s.latticesPerLevel},
      {"grids", s.grids},
      {"micropolygons", s.micropolygons},
      {"grid_vertices", s.gridVertices},
      {"kd_nodes", s.kdNodes},
      {"kd_leaves", s.kdLeaves},
      {"kd_max_depth", s.kdMaxDepth},
      {"kd_sah_cost", s.kdSahCost},
      {"kd_trees", s.kdTrees},
      {"kd_expanded", s.kdExpanded},
      {"kd_pending", s.kdPending},
      {"kd_proxies_opened", s.kdProxiesOpened},
      {"kd_candidates", s.kdCandidates},
      {"kd_primitive_references", s.kdPrimitiveReferences},
      {"kd_multiscale_leaves", s.kdMultiScaleLeaves},
      {"kd_level_subtrees", s.kdLevelSubtrees},
      {"kd_level_items", s.kdLevelItems},
      {"packet_width", s.packetWidth},
      {"packets", s.packets},
      {"packet_occupancy", s.packetOccupancy},
      {"scene_nodes", s.sceneNodes},
      {"scene_nodes_opened", s.sceneNodesOpened},
      {"patch_clusters", s.patchClusters},
      {"patch_clusters_opened", s.patchClustersOpened},
      {"patches_bounded", s.patchesBounded},
      {"built_memory_bytes", s.builtMemoryBytes}
  };
  frame->update(j);
  if (s.traversal) (*frame)["traversal"] = traversalJson(*s.traversal);
}

}  // namespace razor
