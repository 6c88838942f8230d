#include "razor/app/verify_command.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <sstream>

#include <fmt/format.h>

#include "razor/accel/engine_factory.h"
#include "razor/accel/frame_engine.h"
#include "razor/core/error.h"
#include "razor/render/report.h"
#include "razor/scene/obj_reader.h"
#include "razor/verify/verify.h"

namespace razor {

namespace {

struct WatertightArgs {
  std::string mesh;
  std::string scheme = "auto";
  int rays = 10000;
  std::string offset = "0,0,0";
  float scale = 1;
  std::string rotate = "0,0,0,1";
  int maxLevel = -1;
  int threads = 2;
  uint64_t seed = 1;
  std::string json;
};

struct SweepArgs {
  std::string corpus;
  int rays = 100000;
  int maxLevel = -1;
  int threads = 2;
  std::string json = "results/watertight_sweep.json";
  std::vector<std::string> shapes;
  bool quiet = false;
};

struct AllArgs {
  std::string corpus;
  int rays = 4000;
  std::string json = "robustness.json";
  std::vector<std::string> cases;
  bool quiet = false;
};

// Comma-separated finite numbers, exactly `count` of them.
std::vector<float> parseNumbers(const std::string& option, const std::string& text, size_t count, const char* form) {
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
      throw Error("{} '{}': '{}' is not a finite number (expected {})", option, text, part, form);
    }
  }
  if (values.size() != count) throw Error("{} '{}': expected {} numbers {}", option, text, count, form);
  return values;
}

// Written under a temporary name and renamed: a failed write leaves no partial file.
void writeJson(const std::string& path, const nlohmann::json& j) {
  if (path.empty()) return;
  const std::filesystem::path p(path);
  std::error_code ec;
  if (p.has_parent_path()) std::filesystem::create_directories(p.parent_path(), ec);
  const std::filesystem::path temporary = p.string() + ".partial";
  {
    std::ofstream out(temporary);
    if (!out) throw Error("cannot write '{}'", path);
    out << j.dump(2) << "\n";
    out.close();
    if (!out) {
      std::filesystem::remove(temporary, ec);
      throw Error("cannot write '{}'", path);
    }
  }
  std::filesystem::rename(temporary, p, ec);
  if (ec) {
    std::filesystem::remove(temporary, ec);
    throw Error("cannot write '{}': {}", path, ec.message());
  }
}

void printCounts(const char* label, const verify::RayCounts& c) {
  std::printf("  %-12s %10llu rays: %llu misses, %llu double hits, %llu winding errors, %llu occluded misses, %llu wrong closest\n",
              label, (unsigned long long)c.rays, (unsigned long long)c.misses, (unsigned long long)c.doubleHits,
              (unsigned long long)c.windingErrors, (unsigned long long)c.occludedMisses, (unsigned long long)c.wrongClosest);
}

int runWatertight(const WatertightArgs& a) {
  const std::string stem = std::filesystem::path(a.mesh).stem().string();
  const SubdivisionScheme scheme = a.scheme == "catmull-clark" ? SubdivisionScheme::CatmullClark
                                   : a.scheme == "bilinear"    ? SubdivisionScheme::Bilinear
                                   : stem.rfind("catmark_", 0) == 0 ? SubdivisionScheme::CatmullClark
                                                                    : SubdivisionScheme::Bilinear;
  const Mesh mesh = readObj(a.mesh, scheme, stem);
  std::printf("mesh: %s (%zu vertices, %zu faces, %zu base patches, scheme %s)\n", a.mesh.c_str(), mesh.restPositions.size(),
              mesh.faceVertexCounts.size(), mesh.patches.size(), schemeName(scheme));
  if (auto problem = verify::openEdgeProblem(mesh)) throw Error("{}: {}", a.mesh, *problem);
  if (scheme == SubdivisionScheme::CatmullClark)
    for (const MeshTag& tag : mesh.tags)
      if (tag.name == "hole")
        throw Error("{} (line {}): a `t hole` face makes the Catmull-Clark limit surface open; watertightness needs a "
                    "closed surface",
                    a.mesh, tag.line);
  const std::vector<int> sense = verify::outwardFaceSense(mesh);
  int flipped = 0;
  for (int s : sense) flipped += s < 0;
  std::printf("closed: every edge is used by exactly two faces; %d of %zu faces wound inward (turned outward)\n", flipped,
              sense.size());
  verify::WatertightOptions o;
  o.rays = a.rays;
  const std::vector<float> offset = parseNumbers("--offset", a.offset, 3, "X,Y,Z");
  o.offset = {offset[0], offset[1], offset[2]};
  const std::vector<float> rotate = parseNumbers("--rotate", a.rotate, 4, "DEGREES,AX,AY,AZ");
  o.rotateDegrees = rotate[0];
  o.rotateAxis = {rotate[1], rotate[2], rotate[3]};
  o.scale = a.scale;
  o.seed = a.seed;
  o.maxLevel = a.maxLevel;
  o.threads = a.threads;
  const verify::WatertightResult w = verify::verifyWatertight(mesh, o);
  std::printf("engine: %s (%s), level pairs up to fine level %d; scale %g, rotation %s, offset %s\n", w.engine.c_str(),
              versionLine().c_str(), w.maxLevel, a.scale, a.rotate.c_str(), a.offset.c_str());
  std::printf("per level pair (fine level f: levels f-1 and f blended):\n");
  for (const auto& [level, c] : w.counts.scalar) {
    printCounts(fmt::format("f={} single", level).c_str(), c);
    if (auto p = w.counts.packets.find(level); p != w.counts.packets.end())
      printCounts(fmt::format("f={} packets", level).c_str(), p->second);
  }
  printCounts("all single", w.counts.scalarTotal());
  printCounts("all packets", w.counts.packetTotal());
  std::printf("  every ray drawn was shot; rays from inside not derived (no float origin fits the chord): %llu\n",
              (unsigned long long)w.counts.insideNotPlaced);
  for (const auto& [why, n] : w.counts.insideNotPlacedBecause) std::printf("    %llu: %s\n", (unsigned long long)n, why.c_str());
  std::printf("  rays that met one crossing at both levels of a window overlap (counted once): %llu\n",
              (unsigned long long)w.counts.seenAtTwoLevels);
  const bool pass = w.result.status == verify::Status::Pass;
  std::printf("\nresult: %s\n", pass ? "watertight (every ray shot; no misses, double hits, winding errors or wrong hits)"
                                      : "NOT watertight");
  nlohmann::json j = w.result.toJson();
  j["mesh"] = a.mesh;
  writeJson(a.json, {{"version", versionLine()}, {"engine", w.engine}, {"mesh", a.mesh}, {"scheme", schemeName(scheme)},
                     {"result", j}, {"pass", pass}});
  return pass ? 0 : 3;
}

int runSweep(const SweepArgs& a) {
  std::vector<verify::ClosedShape> shapes = verify::closedShapes();
  std::vector<std::string> skipped;
  if (!a.corpus.empty()) {
    if (!std::filesystem::is_directory(a.corpus)) throw Error("--corpus '{}' is not a directory", a.corpus);
    for (verify::ClosedShape& s : verify::corpusClosedShapes(a.corpus, &skipped)) shapes.push_back(std::move(s));
  }
  if (!a.shapes.empty()) {
    std::vector<verify::ClosedShape> chosen;
    for (const std::string& name : a.shapes) {
      auto it = std::find_if(shapes.begin(), shapes.end(), [&](const verify::ClosedShape& s) { return s.name == name; });
      if (it == shapes.end()) {
        std::string names;
        for (const verify::ClosedShape& s : shapes) names += (names.empty() ? "" : ", ") + s.name;
        throw Error("--shape '{}': no such closed shape (the shapes: {})", name, names);
      }
      chosen.push_back(std::move(*it));
    }
    shapes = std::move(chosen);
  }
  verify::SweepOptions o;
  o.rays = a.rays;
  o.maxLevel = a.maxLevel;
  o.threads = a.threads;
  const std::vector<verify::SweepRow> rows = verify::watertightSweep(shapes, o, [&](const std::string& what) {
    if (!a.quiet) std::fprintf(stderr, "sweep: %s\n", what.c_str());
  });
  std::printf("%-40s %-13s %-10s %6s %10s %7s %7s %7s %7s %7s %10s %7s %7s %7s %7s %7s %8s %8s\n", "shape", "scheme",
              "placement", "levels", "rays", "miss", "double", "winding", "occl", "wrong", "pk rays", "pk miss",
              "pk dbl", "pk wind", "pk occl", "pk wrong", "no room", "2 levels");
  bool pass = true;
  for (const verify::SweepRow& r : rows) {
    const verify::RayCounts s = r.counts.scalarTotal(), p = r.counts.packetTotal();
    if (r.status == verify::Status::Fail) pass = false;
    if (!r.refused.empty()) {
      std::printf("%-40s %-13s %-10s not verified: %s\n", r.shape.c_str(), r.scheme.c_str(), r.placement.c_str(), r.refused.c_str());
      continue;
    }
    std::printf("%-40s %-13s %-10s %6s %10llu %7llu %7llu %7llu %7llu %7llu %10llu %7llu %7llu %7llu %7llu %7llu %8llu %8llu\n",
                r.shape.c_str(), r.scheme.c_str(), r.placement.c_str(), fmt::format("0..{}", r.maxLevel).c_str(),
                (unsigned long long)s.rays, (unsigned long long)s.misses, (unsigned long long)s.doubleHits,
                (unsigned long long)s.windingErrors, (unsigned long long)s.occludedMisses, (unsigned long long)s.wrongClosest,
                (unsigned long long)p.rays, (unsigned long long)p.misses, (unsigned long long)p.doubleHits,
                (unsigned long long)p.windingErrors, (unsigned long long)p.occludedMisses, (unsigned long long)p.wrongClosest,
                (unsigned long long)r.counts.insideNotPlaced, (unsigned long long)r.counts.seenAtTwoLevels);
  }
  std::printf("(no room: rays from inside a line that had no float origin strictly inside; 2 levels: rays that met one\n"
              " crossing at both levels of a window overlap, counted once: see verify/engine_probe.h)\n");
  for (const std::string& s : skipped) std::printf("not closed, not swept: %s\n", s.c_str());
  std::unique_ptr<FrameEngine> engine = makeFrameEngine();
  writeJson(a.json, {{"version", versionLine()}, {"engine", engine->name()}, {"rays_per_shape_and_placement", a.rays},
                     {"corpus", a.corpus}, {"rows", verify::sweepJson(rows)}, {"not_swept", skipped}, {"pass", pass}});
  std::printf("%zu rows, %s%s\n", rows.size(), pass ? "all watertight" : "NOT all watertight",
              a.json.empty() ? "" : fmt::format("; wrote {}", a.json).c_str());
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
  j["engine"] = makeFrameEngine()->name();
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
      "watertight",
      "shoot lines through a closed mesh, and rays from inside along them, through this binary's engine at every level "
      "pair, single rays and packets; exit 0 when every ray was shot and none missed or crossed twice");
  watertight->add_option("mesh", w->mesh, "closed OBJ mesh")->required();
  watertight->add_option("--scheme", w->scheme, "auto (catmark_* files Catmull-Clark, others bilinear), bilinear or catmull-clark")
      ->check(CLI::IsMember({"auto", "bilinear", "catmull-clark"}));
  watertight->add_option("--rays", w->rays, "rays to shoot, spread over the level pairs")->check(CLI::Range(1, 100000000));
  watertight->add_option("--offset", w->offset, "translate the mesh by X,Y,Z");
  watertight->add_option("--scale", w->scale, "scale the mesh by S")->check(CLI::PositiveNumber);
  watertight->add_option("--rotate", w->rotate, "rotate the mesh by DEGREES about the axis AX,AY,AZ (before the offset)");
  watertight->add_option("--max-level", w->maxLevel,
                         "the finest level pair's fine level (default: the finest at which no patch exceeds 256 cells per side)")
      ->check(CLI::Range(0, 13));
  watertight->add_option("--threads", w->threads, "threads")->check(CLI::Range(1, 1024));
  watertight->add_option("--seed", w->seed, "random seed of the rays");
  watertight->add_option("--json", w->json, "also write the counts as JSON");
  watertight->callback([w, run] { *run = [w] { return runWatertight(*w); }; });

  auto sw = std::make_shared<SweepArgs>();
  CLI::App* sweep = verify->add_subcommand(
      "sweep", "`verify watertight` over every procedural closed shape (and the corpus's closed cages) at the origin and "
               "1.5e5 from it; a table and JSON; exit 0 when all are watertight");
  sweep->add_option("--corpus", sw->corpus, "corpus directory with opensubdiv/ and meshes/ (e.g. ../shared/corpus)");
  sweep->add_option("--rays", sw->rays, "single rays per shape and placement (as many again in packets)")
      ->check(CLI::Range(10, 100000000));
  sweep->add_option("--max-level", sw->maxLevel, "the finest level pair's fine level (default: per shape, the finest affordable)")
      ->check(CLI::Range(0, 13));
  sweep->add_option("--threads", sw->threads, "threads")->check(CLI::Range(1, 1024));
  sweep->add_option("--shape", sw->shapes, "sweep only this shape (repeatable; corpus shapes are DIR/NAME)");
  sweep->add_option("--json", sw->json, "JSON file to write ('' for none)");
  sweep->add_flag("--quiet", sw->quiet, "no progress lines on stderr");
  sweep->callback([sw, run] { *run = [sw] { return runSweep(*sw); }; });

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
