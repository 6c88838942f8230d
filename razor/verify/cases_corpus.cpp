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
#include "razor/scene/obj_reader.h"
#include "razor/verify/shapes.h"
#include "razor/verify/watertight.h"

namespace razor::verify {

CaseResult caseCorpus(const std::string& corpusDir, int rays, const std::vector<std::string>& subdirectories) {
  CaseResult r;
  r.name = "corpus_cages";
  r.description = "every OBJ of the corpus (OpenSubdiv regression cages, common test meshes) with its own scheme "
                  "(catmark_*: Catmull-Clark limit surfaces with their creases and corners; the rest bilinear), at the "
                  "origin and 1.5e5 from it: closed ones watertight at every level pair, all build and trace";
  namespace fs = std::filesystem;
  std::vector<fs::path> files;
  for (const std::string& sub : subdirectories) {
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(fs::path(corpusDir) / sub, ec))
      if (entry.path().extension() == ".obj") files.push_back(entry.path());
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    r.status = Status::Skip;
    r.notes.push_back(fmt::format("no corpus at '{}'", corpusDir));
    return r;
  }
  nlohmann::json perFile = nlohmann::json::object();
  int closed = 0, open = 0, refused = 0, holes = 0;
  for (const fs::path& file : files) {
    nlohmann::json j;
    Stopwatch clock;
    try {
      const SubdivisionScheme scheme = corpusScheme(file);
      Mesh mesh = readObj(file.string(), scheme, file.stem().string());
      j["scheme"] = schemeName(scheme);
      j["faces"] = mesh.faceVertexCounts.size();
      bool holeTags = false;
      for (const MeshTag& tag : mesh.tags) holeTags = holeTags || tag.name == "hole";
      const bool large = mesh.faceVertexCounts.size() > 20000;
      const int n = large ? std::max(rays / 8, 50) : rays;
      std::optional<std::string> problem = openEdgeProblem(mesh);
      // OpenSubdiv leaves hole faces out of the limit surface: the cage is closed, the surface not.
      if (!problem && holeTags && scheme == SubdivisionScheme::CatmullClark) {
        problem = "its limit surface has holes (`t hole` faces)";
        ++holes;
      }
      if (!problem) {
        try {
          for (const auto& [where, offset] : {std::pair<const char*, Vec3f>{"origin", Vec3f(0.f)},
                                              std::pair<const char*, Vec3f>{"offset_1.5e5", Vec3f(1.5e5f)}}) {
            WatertightOptions o;
            o.rays = n;
            o.seed = 7;
            o.offset = offset;
            const WatertightResult w = verifyWatertight(mesh, o);
            j[where] = w.result.details;
            j[where]["counts"] = w.result.counts.toJson();
            r.counts.add(w.result.counts);
            if (w.result.status == Status::Fail) r.fail(fmt::format("{} at {}: {}", file.filename().string(), where,
                                                                    w.result.notes.empty() ? "" : w.result.notes.back()));
          }
          j["closed"] = true;
          ++closed;
        } catch (const Error& e) {
          j["closed"] = true;
          j["not_verified"] = e.what();  // e.g. not orientable, no volume
          ++open;
        }
      } else {
        j["closed"] = false;
        j["open_because"] = *problem;
        ++open;
        Scene scene = singleMeshScene(mesh);
        EngineProbe probe(scene, defaultProbe());
        const RayCounts c = sanityRays(probe, scene.bounds(), n, 9, levelsFor(probe, scene, 10));
        j["rays"] = c.toJson();
        r.counts.add(c);
      }
    } catch (const Error& e) {
      j["refused_by_reader"] = e.what();
      ++refused;
    } catch (const std::exception& e) {
      j["crash"] = e.what();
      ++r.crashes;
    }
    j["seconds"] = clock.seconds();
    perFile[file.parent_path().filename().string() + "/" + file.filename().string()] = j;
  }
  r.details["files"] = files.size();
  r.details["closed_and_verified"] = closed;
  r.details["open_or_unverifiable"] = open;
  r.details["refused_by_reader"] = refused;
  r.details["per_file"] = perFile;
  if (holes > 0)
    r.notes.push_back(fmt::format("{} closed Catmull-Clark cages have hole faces: their limit surfaces are open, so only "
                                  "traced for sanity",
                                  holes));
  if (r.crashes > 0) r.fail(fmt::format("{} files threw something other than razor::Error", r.crashes));
  if (!r.counts.clean()) r.fail("a closed cage leaked or a trace went wrong");
  return r;
}

}  // namespace razor::verify
