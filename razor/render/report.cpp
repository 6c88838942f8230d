#include "razor/render/report.h"

#include <fmt/format.h>

#include <algorithm>

#include "razor/core/config.h"
#include "razor/embree/embree_engine.h"

namespace razor {

nlohmann::json switchesJson() {
  nlohmann::json j = nlohmann::json::object();
  for (const config::Switch& s : config::kSwitches) j[s.name] = s.value;
  return j;
}

// The instruction set the variant's rays are traced with: Embree's own dispatch for the Embree
// twins, the build's for Razor's engine (so that every CSV row says it, issue 16).
const char* traceIsa() { return config::kEmbreeEngine ? embreeIsa() : config::simdLevel(); }

std::string versionLine() {
  std::string line = fmt::format("razor {} variant={}", config::kVersion, config::kVariant);
  for (const config::Switch& s : config::kSwitches) line += fmt::format(" {}={}", s.name, s.value ? 1 : 0);
  return line + fmt::format(" simd={} trace_isa={}", config::simdLevel(), traceIsa());
}

namespace {

// Which shading mode actually shaded the points: a split variant shades at the hit point where
// its engine names no grid (the Embree twin), so the variant's switch alone does not say.
const char* shadingRan(uint64_t split, uint64_t atHit) {
  if (split > 0 && atHit > 0) return "split+hit_point";
  if (split > 0) return "split";
  if (atHit > 0) return "hit_point";
  return "none";
}

// The frame's sampling error estimated from its two halves (render/error_estimate.h): how the
// samples were split, then the three measures the harness also computes against a reference.
nlohmann::json samplingErrorJson(const FrameStats& s) {
  const SamplingErrorEstimate& e = s.samplingError;
  nlohmann::json j = {{"available", e.available()},
                      {"estimator", "half_buffers"},
                      {"halves", s.halvesWholeSets ? "independent_sequences" : "strata_checkerboard"},
                      {"samples_a", e.samples[0]},
                      {"samples_b", e.samples[1]}};
  if (!e.available()) return j;
  j["mse"] = e.error.mse;
  j["relmse"] = e.error.relmse;
  j["relmse_epsilon"] = kRelMseEpsilon;
  j["relative_rmse"] = e.error.relativeRmse;
  return j;
}

}  // namespace

nlohmann::json frameJson(const FrameStats& s) {
  nlohmann::json rays = nlohmann::json::object();
  for (size_t t = 0; t < size_t(RayType::Count); ++t) rays[rayTypeName(RayType(t))] = s.counters.rays[t];
  const uint64_t total = s.counters.totalRays();
  nlohmann::json j = {
      {"frame", s.frame},
      {"spp", s.samplesPerPixel},  // what the frame rendered (--target-error chooses it per frame)
      {"time_total_s", s.timeTotal},
      {"time_build_s", s.timeBuild},
      {"time_trace_s", s.timeTrace},
      {"time_lazy_build_s", s.timeLazyBuild},
      {"time_shade_s", s.timeShade},
      {"rays", rays},
      {"rays_total", total},
      {"rays_per_second", s.timeTotal > 0 ? double(total) / s.timeTotal : 0.0},
      {"trace_rays_per_second", s.timeTrace > 0 ? double(total) / s.timeTrace : 0.0},
      {"shaded_hits", s.counters.shadedHits},
      {"texture_lookups", s.counters.textureLookups},
      {"phase_one_grids", s.counters.phaseOneGrids},
      {"phase_one_vertices", s.counters.phaseOneVertices},
      {"shader_evaluations", s.counters.shaderEvaluations},
      {"points_shaded_split", s.counters.pointsShadedSplit},
      {"points_shaded_at_hit", s.counters.pointsShadedAtHit},
      {"shading_ran", shadingRan(s.counters.pointsShadedSplit, s.counters.pointsShadedAtHit)},
      {"time_retrace_s", s.timeRetrace},
      {"peak_memory_bytes", s.peakMemoryBytes},
      {"nan_pixels", s.nanPixels},
  };
  // Seconds per effect: the render time split by each effect's share of the busy cycles.
  nlohmann::json effectTime = nlohmann::json::object();
  const double renderSeconds = s.timeTrace + s.timeShade;
  for (size_t e = 0; e < size_t(EffectTimer::Count); ++e)
    effectTime[effectTimerName(EffectTimer(e))] =
        s.counters.busyCycles > 0 ? renderSeconds * double(s.counters.effectCycles[e]) / double(s.counters.busyCycles) : 0.0;
  j["effect_time_s"] = effectTime;
  writeEngineStats(s.engine, &j);
  if (s.geometricErrorProbes > 0 || s.geometricErrorSilhouettes > 0)
    j["geometric_error"] = {{"probes", s.geometricErrorProbes},
                            {"silhouette_changes", s.geometricErrorSilhouettes},
                            {"mean_pixels", s.geometricErrorMeanPixels},
                            {"p99_pixels", s.geometricErrorP99Pixels},
                            {"max_pixels", s.geometricErrorMaxPixels},
                            {"reference_level", s.geometricErrorReferenceLevel},
                            {"radiance_probes", s.geometricErrorRadianceProbes},
                            {"samples_per_probe", s.geometricErrorRadianceSamples},
                            {"mse", s.geometricErrorMse},
                            {"relmse", s.geometricErrorRelMse},
                            {"relmse_epsilon", kRelMseEpsilon}};
  j["sampling_error"] = samplingErrorJson(s);
  // The two estimates side by side, and their sum: an image's expected squared error is its
  // variance plus its squared bias, the level of detail's (both relmse against the same reference).
  if (s.geometricErrorRadianceProbes > 0 && s.samplingError.available())
    j["estimated_error"] = {{"sampling_relmse", s.samplingError.error.relmse},
                            {"geometric_relmse", s.geometricErrorRelMse},
                            {"total_relmse", s.samplingError.error.relmse + std::max(0.0, s.geometricErrorRelMse)}};
  if (s.targetRelMse > 0) {
    nlohmann::json passes = nlohmann::json::array();
    for (const FrameStats::Pass& p : s.passes)
      passes.push_back({{"spp", p.samplesPerPixel}, {"pass_spp", p.samples}, {"shadow_rays", p.rays.shadow},
                        {"ao_rays", p.rays.ao}, {"seconds", p.seconds}, {"estimated_relmse", p.estimatedRelMse},
                        {"pass_relmse", p.passRelMse}});
    // The counts it settled on: the last pass's (each pass's are in passes).
    const RayCounts last = s.passes.empty() ? RayCounts{} : s.passes.back().rays;
    j["target_error"] = {{"metric", "relmse"}, {"target", s.targetRelMse}, {"reached", s.targetReached},
                         {"spp", s.samplesPerPixel}, {"shadow_rays", last.shadow}, {"ao_rays", last.ao},
                         {"passes", passes}};
  }
  return j;
}

nlohmann::json runJson(const std::string& sceneName, int sceneSize, uint64_t seed,
                       const ResolvedSettings& settings, const std::vector<FrameStats>& frames) {
  const bool targetError = std::any_of(frames.begin(), frames.end(), [](const FrameStats& f) { return f.targetRelMse > 0; });
  nlohmann::json j = {
      {"razor_version", config::kVersion},
      {"variant", config::kVariant},
      {"switches", switchesJson()},
      {"simd", config::simdLevel()},
      {"trace_isa", traceIsa()},
      {"scene", sceneName},
      {"scene_size", sceneSize},
      {"seed", seed},
      {"threads", settings.threads},
      {"quality", settings.quality->name},
      {"width", settings.width},
      {"height", settings.height},
      // Under --target-error each frame chooses its own samples (frames[i].spp): no one value.
      {"spp", targetError ? nlohmann::json(nullptr) : nlohmann::json(settings.samplesPerPixel)},
      {"shadow_rays", settings.shadowRays},
      {"ao_rays", settings.aoRays},
      {"micropolygon_pixels", settings.micropolygonPixels},
      {"effects", settings.effects.describe()},
      {"engine", settings.engine},
      {"shading_mode", config::kSplitShading ? "split" : "hit_point"},  // asked; each frame's shading_ran says what ran
      {"machine", {{"cpu", cpuModelName()}, {"logical_cores", logicalCores()}}},
  };
  j["frames"] = nlohmann::json::array();
  uint64_t split = 0, atHit = 0;
  for (const FrameStats& f : frames) {
    j["frames"].push_back(frameJson(f));
    split += f.counters.pointsShadedSplit;
    atHit += f.counters.pointsShadedAtHit;
  }
  j["shading_ran"] = shadingRan(split, atHit);
  return j;
}

}  // namespace razor
