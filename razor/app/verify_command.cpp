#include "razor/app/verify_command.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include <fmt/format.h>

#include "razor/core/error.h"
#include "razor/render/report.h"
#include "razor/scene/obj_reader.h"
#include "razor/verify/verify.h"

namespace razor {

namespace {

struct WatertightArgs {
  std::string mesh;
  std::string scheme = "bilinear";
  int rays = 10000;
  std::string offset = "0,0,0";
  float scale = 1;
  float edge = 0;
  bool edgeSweep = false;
  uint64_t seed = 1;
  std::string json;
};

struct AllArgs {
  std::string corpus;
  int rays = 4000;
  std::string json = "robustness.json";
  std::vector<std::string> cases;
  bool quiet = false;
};

Vec3f parseOffset(const std::string& text) {
  std::vector<float> values;
  std::stringstream in(text);
  std::string part;
  while (std::getline(in, part, ',')) {
    try {
      size_t used = 0;
      const float v = std::stof(part, &used);
      if (used != part.size() || !std::isfinite(v)) throw std::invalid_argument(part);
      values.push_back(v);
    } catch (const std::exception&) {
      throw Error("--offset '{}': '{}' is not a finite number (expected X,Y,Z)", text, part);
    }
  }
  if (values.size() != 3) throw Error("--offset '{}': expected three numbers X,Y,Z", text);
  return {values[0], values[1], values[2]};
}

void writeJson(const std::string& path, const nlohmann::json& j) {
  if (path.empty()) return;
  const std::filesystem::path p(path);
  std::error_code ec;
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path(), ec);
  std::ofstream out(path);
  if (!out) throw Error("cannot write '{}'", path);
  out << j.dump(2) << "\n";
  if (!out) throw Error("cannot write '{}'", path);
}

void printCounts(const verify::RayCounts& c) {
  std::printf("  rays             %llu\n", (unsigned long long)c.rays);
  std::printf("  misses           %llu\n", (unsigned long long)c.misses);
  std::printf("  double hits      %llu\n", (unsigned long long)c.doubleHits);
  std::printf("  winding errors   %llu\n", (unsigned long long)c.windingErrors);
  std::printf("  occluded misses  %llu\n", (unsigned long long)c.occludedMisses);
  std::printf("  wrong closest    %llu\n", (unsigned long long)c.wrongClosest);
}

int runWatertight(const WatertightArgs& a) {
  const SubdivisionScheme scheme = a.scheme == "catmull-clark" ? SubdivisionScheme::CatmullClark : SubdivisionScheme::Bilinear;
  const Mesh mesh = readObj(a.mesh, scheme, std::filesystem::path(a.mesh).stem().string());
  std::printf("mesh: %s (%zu vertices, %zu faces, %zu base patches, scheme %s)\n", a.mesh.c_str(), mesh.restPositions.size(),
              mesh.faceVertexCounts.size(), mesh.patches.size(), schemeName(scheme));
  if (scheme == SubdivisionScheme::CatmullClark)
    std::printf("note: a catmull-clark mesh is verified as its bilinear cage for now: the inside points and face\n"
                "      orientation are the cage's, and its limit surface (inside the cage) is not what is traced here\n");
  if (auto problem = verify::openEdgeProblem(mesh)) throw Error("{}: {}", a.mesh, *problem);
  const std::vector<int> sense = verify::outwardFaceSense(mesh);
  int flipped = 0;
  for (int s : sense) flipped += s < 0;
  std::printf("closed: every edge is used by exactly two faces; %d of %zu faces wound inward (counted outward)\n", flipped,
              sense.size());
  verify::WatertightOptions o;
  o.rays = a.rays;
  o.offset = parseOffset(a.offset);
  o.scale = a.scale;
  o.seed = a.seed;
  std::vector<float> edges;
  if (a.edgeSweep) {
    const float diagonal = length(mesh.objectBounds.diagonal()) * a.scale;
    for (float f : {2.f, 8.f, 32.f, 128.f, 512.f}) edges.push_back(diagonal / f);
  } else {
    edges.push_back(a.edge);
  }
  nlohmann::json runs = nlohmann::json::array();
  bool pass = true;
  for (float edge : edges) {
    o.edge = edge;
    const verify::WatertightResult w = verify::verifyWatertight(mesh, o);
    std::printf("\nedge %g (scale %g, offset %s): %llu grids, %llu micropolygons\n", w.edge, a.scale, a.offset.c_str(),
                (unsigned long long)w.grids, (unsigned long long)w.micropolygons);
    std::printf("inside points: %s\n", w.insideMethod.c_str());
    printCounts(w.result.counts);
    for (const char* kind : {"random_direction", "aimed_at_micro_vertex", "aimed_at_micro_edge_midpoint"}) {
      const nlohmann::json& k = w.result.details[kind];
      std::printf("  %-29s %6llu rays: %llu misses, %llu double hits, %llu winding errors\n", kind,
                  k.value("rays", 0ull), k.value("misses", 0ull), k.value("double_hits", 0ull), k.value("winding_errors", 0ull));
    }
    std::printf("  inside points confirmed by the micro-triangles' winding number: %llu (rejected %llu)\n",
                w.result.details.value("inside_points_confirmed_by_micro_winding", 0ull),
                w.result.details.value("inside_points_rejected_by_micro_winding", 0ull));
    pass = pass && w.result.status == verify::Status::Pass;
    nlohmann::json j = w.result.toJson();
    j["mesh"] = a.mesh;
    runs.push_back(j);
  }
  std::printf("\nresult: %s\n", pass ? "watertight (no misses, double hits or winding errors)" : "NOT watertight");
  writeJson(a.json, {{"version", versionLine()}, {"mesh", a.mesh}, {"scheme", a.scheme}, {"runs", runs}, {"pass", pass}});
  return pass ? 0 : 3;
}

int runAll(const AllArgs& a) {
  verify::SuiteOptions o;
  o.rays = a.rays;
  o.corpusDir = a.corpus;
  o.only = a.cases;
  const std::vector<verify::CaseResult> results = verify::runAll(o, [&](const std::string& name) {
    if (!a.quiet) std::fprintf(stderr, "verify: %s\n", name.c_str());
  });
  std::printf("%s", verify::suiteTable(results).c_str());
  nlohmann::json j = verify::suiteJson(results);
  j["version"] = versionLine();
  j["rays_per_experiment"] = a.rays;
  j["corpus"] = a.corpus;
  writeJson(a.json, j);
  const bool pass = j["totals"]["cases_failed"] == 0;
  std::printf("%zu cases, %d failed, %d skipped%s\n", results.size(), j["totals"]["cases_failed"].get<int>(),
              j["totals"]["cases_skipped"].get<int>(), a.json.empty() ? "" : fmt::format("; wrote {}", a.json).c_str());
  return pass ? 0 : 3;
}

}  // namespace

void addVerifyCommands(CLI::App& app, std::function<int()>* run) {
  CLI::App* verify = app.add_subcommand("verify", "numerical robustness checks: watertightness of a mesh, the hard-case suite");
  verify->require_subcommand(1);

  auto w = std::make_shared<WatertightArgs>();
  CLI::App* watertight = verify->add_subcommand(
      "watertight", "shoot rays from inside a closed mesh through the engine; exit 0 when none misses or crosses twice");
  watertight->add_option("mesh", w->mesh, "closed OBJ mesh")->required();
  watertight->add_option("--scheme", w->scheme, "bilinear or catmull-clark (verified as its bilinear cage for now)")
      ->check(CLI::IsMember({"bilinear", "catmull-clark"}));
  watertight->add_option("--rays", w->rays, "rays to shoot (a third each: random, at micro-vertices, at micro-edges)")
      ->check(CLI::Range(1, 100000000));
  watertight->add_option("--offset", w->offset, "translate the mesh by X,Y,Z");
  watertight->add_option("--scale", w->scale, "scale the mesh by S")->check(CLI::PositiveNumber);
  auto* edge = watertight->add_option("--edge", w->edge, "world-space micropolygon edge (default: 1/16 of the bounding box diagonal)")
                   ->check(CLI::PositiveNumber);
  watertight->add_flag("--edge-sweep", w->edgeSweep, "run at edges of 1/2, 1/8, 1/32, 1/128 and 1/512 of the diagonal")->excludes(edge);
  watertight->add_option("--seed", w->seed, "random seed of the rays");
  watertight->add_option("--json", w->json, "also write the counts as JSON");
  watertight->callback([w, run] { *run = [w] { return runWatertight(*w); }; });

  auto a = std::make_shared<AllArgs>();
  CLI::App* all = verify->add_subcommand("all", "run every hard case; print a table and write JSON; exit 0 when all pass");
  all->add_option("--corpus", a->corpus, "corpus directory with opensubdiv/ and meshes/ (e.g. ../shared/corpus)");
  all->add_option("--rays", a->rays, "rays per experiment")->check(CLI::Range(10, 10000000));
  all->add_option("--json", a->json, "JSON file to write ('' for none)");
  all->add_option("--case", a->cases, "run only this case (repeatable)");
  all->add_flag("--quiet", a->quiet, "no progress lines on stderr");
  all->callback([a, run] { *run = [a] { return runAll(*a); }; });
}

}  // namespace razor
