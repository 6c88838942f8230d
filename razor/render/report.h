// The stats JSON of a run: the binary (version, variant, compile-time switches), the machine,
// the settings, and one record per frame. scripts/ reads it into tidy CSV rows.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "razor/core/stats.h"
#include "razor/render/frame_stats.h"
#include "razor/render/renderer.h"

namespace razor {

nlohmann::json switchesJson();
// The instruction set rays are traced with (embreeIsa() for the Embree twins, else the build's).
const char* traceIsa();
std::string versionLine();  // "razor 0.1.0 variant=full lazy_build=0 ... simd=avx2 trace_isa=avx2"
nlohmann::json frameJson(const FrameStats& stats);
nlohmann::json runJson(const std::string& sceneName, int sceneSize, uint64_t seed,
                       const ResolvedSettings& settings, const std::vector<FrameStats>& frames);

}  // namespace razor
