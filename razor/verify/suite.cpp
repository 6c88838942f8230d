#include "razor/verify/suite.h"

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
// Results

const char* statusName(Status s) {
  switch (s) {
    case Status::Pass: return "pass";
    case Status::Fail: return "FAIL";
    case Status::Skip: return "skip";
  }
  return "?";
}

nlohmann::json CaseResult::toJson() const {
  nlohmann::json j = {{"name", name}, {"description", description}, {"status", statusName(status)}};
  j.update(counts.toJson());
  j["nan_pixels"] = nanPixels;
  j["crashes"] = crashes;
  j["details"] = details;
  j["notes"] = notes;
  return j;
}

void CaseResult::fail(const std::string& why) {
  status = Status::Fail;
  notes.push_back("FAILED: " + why);
}

void CaseResult::crashed(const std::exception& e, const char* step) {
  ++crashes;
  fail((step ? std::string(step) + " threw: " : std::string("threw: ")) + e.what());
}

// ---------------------------------------------------------------------------------------------
// The suite

namespace {

// The registry: every case by name, in the order runAll runs them (the one list of names).
struct RegisteredCase {
  std::string name;
  std::function<CaseResult(const SuiteOptions&)> run;
};

const std::vector<RegisteredCase>& registry() {
  static const std::vector<RegisteredCase> cases = {
      {"shared_vertices_and_edges", [](const SuiteOptions& o) { return caseSharedVerticesAndEdges(o.rays); }},
      {"grazing_box", [](const SuiteOptions& o) { return caseGrazingBox(o.rays); }},
      {"scale_1e-4", [](const SuiteOptions& o) { return caseScale("scale_1e-4", 1e-4f, Vec3f(0.f), o.rays); }},
      {"scale_1e6", [](const SuiteOptions& o) { return caseScale("scale_1e6", 1e6f, Vec3f(0.f), o.rays); }},
      {"offset_1.5e5", [](const SuiteOptions& o) { return caseScale("offset_1.5e5", 1, Vec3f(1.5e5f), o.rays); }},
      {"tiny_micropolygons", [](const SuiteOptions& o) { return caseTinyMicropolygons(o.rays); }},
      {"degenerate_patches", [](const SuiteOptions& o) { return caseDegeneratePatches(o.rays); }},
      {"duplicated_geometry", [](const SuiteOptions& o) { return caseDuplicatedGeometry(o.rays); }},
      {"nan_inf_rays", [](const SuiteOptions& o) { return caseNanInfRays(o.rays); }},
      {"nan_inf_geometry", [](const SuiteOptions&) { return caseNanInfGeometry(); }},
      {"shadow_acne_scale_1e-4", [](const SuiteOptions&) { return caseShadowAcne(1e-4f); }},
      {"shadow_acne_scale_1", [](const SuiteOptions&) { return caseShadowAcne(1); }},
      {"shadow_acne_scale_1e4", [](const SuiteOptions&) { return caseShadowAcne(1e4f); }},
      {"light_leak_scale_1e-4", [](const SuiteOptions&) { return caseLightLeak(1e-4f); }},
      {"light_leak_scale_1", [](const SuiteOptions&) { return caseLightLeak(1); }},
      {"light_leak_scale_1e4", [](const SuiteOptions&) { return caseLightLeak(1e4f); }},
      {"temporal_stability", [](const SuiteOptions&) { return caseTemporalStability(); }},
      {"corpus_cages", [](const SuiteOptions& o) {
         if (o.corpusDir.empty()) {
           CaseResult r;
           r.name = "corpus_cages";
           r.status = Status::Skip;
           r.notes.push_back("no --corpus given");
           return r;
         }
         return caseCorpus(o.corpusDir, std::max(o.rays / 4, 100));
       }},
  };
  return cases;
}

}  // namespace

std::vector<std::string> caseNames() {
  std::vector<std::string> names;
  for (const RegisteredCase& c : registry()) names.push_back(c.name);
  return names;
}

std::vector<CaseResult> runAll(const SuiteOptions& o, const std::function<void(const std::string&)>& progress) {
  const std::vector<RegisteredCase>& cases = registry();
  for (const std::string& name : o.only)
    if (std::none_of(cases.begin(), cases.end(), [&](const RegisteredCase& c) { return c.name == name; }))
      throw Error("no hard case named '{}' (the cases: {})", name, fmt::join(caseNames(), ", "));
  std::vector<CaseResult> results;
  for (const RegisteredCase& c : cases) {
    if (!o.only.empty() && std::find(o.only.begin(), o.only.end(), c.name) == o.only.end()) continue;
    if (progress) progress(c.name);
    Stopwatch clock;
    CaseResult r;
    try {
      r = c.run(o);
    } catch (const std::exception& e) {
      r.name = c.name;
      r.crashed(e);
    }
    r.details["seconds"] = clock.seconds();
    results.push_back(std::move(r));
  }
  return results;
}

nlohmann::json suiteJson(const std::vector<CaseResult>& results) {
  nlohmann::json cases = nlohmann::json::array();
  RayCounts total;
  uint64_t nan = 0, crashes = 0, failed = 0, skipped = 0;
  for (const CaseResult& r : results) {
    cases.push_back(r.toJson());
    total.add(r.counts);
    nan += r.nanPixels;
    crashes += r.crashes;
    failed += r.status == Status::Fail;
    skipped += r.status == Status::Skip;
  }
  nlohmann::json totals = total.toJson();
  totals["nan_pixels"] = nan;
  totals["crashes"] = crashes;
  totals["cases"] = results.size();
  totals["cases_failed"] = failed;
  totals["cases_skipped"] = skipped;
  return {{"cases", cases}, {"totals", totals}};
}

std::string suiteTable(const std::vector<CaseResult>& results) {
  std::string out = fmt::format("{:<28} {:>6} {:>9} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6}\n", "case", "status", "rays",
                                "misses", "doubles", "winding", "occl", "wrong", "nanpx", "crash");
  for (const CaseResult& r : results) {
    const RayCounts& c = r.counts;
    out += fmt::format("{:<28} {:>6} {:>9} {:>7} {:>7} {:>7} {:>7} {:>7} {:>6} {:>6}\n", r.name, statusName(r.status), c.rays,
                       c.misses, c.doubleHits, c.windingErrors, c.occludedMisses, c.wrongClosest, r.nanPixels, r.crashes);
    for (const std::string& note : r.notes) out += "    " + note + "\n";
  }
  return out;
}


}  // namespace razor::verify
