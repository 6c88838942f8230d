#include "razor/accel/engine_factory.h"
#include "razor/verify/verify.h"

#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <memory>

#include "razor/core/error.h"
#include "razor/scene/obj_reader.h"
#include "razor/scene/scene_file.h"

namespace razor::verify {

namespace {

// Prints what a case measured, so a failing test shows its counts and notes.
std::string explain(const CaseResult& r) { return r.toJson().dump(1); }

#define EXPECT_CASE_PASSES(result)                          \
  do {                                                      \
    const CaseResult& r_ = (result);                        \
    EXPECT_EQ(r_.status, Status::Pass) << explain(r_);      \
    EXPECT_EQ(r_.crashes, 0u) << explain(r_);               \
    EXPECT_GT(r_.counts.rays, 0u) << explain(r_);           \
  } while (0)

const std::string kCorpus = RAZOR_SOURCE_DIR "/../shared/corpus";

}  // namespace

// Topology and generated geometry ----------------------------------------------------------

TEST(Topology, GeneratedClosedMeshesAreClosedAndOrientedOutward) {
  for (const Mesh& m : {uvSphere(16, 8, 1), boxMesh({-1, -1, -1}, {1, 1, 1}), pyramidMesh()}) {
    EXPECT_FALSE(openEdgeProblem(m).has_value()) << m.name;
    const std::vector<int> sense = outwardFaceSense(m);
    // The generators wind every face outward already.
    for (int s : sense) EXPECT_EQ(s, 1) << m.name;
  }
}

TEST(Topology, AnOpenMeshNamesItsFirstBorderEdge) {
  const std::optional<std::string> problem = openEdgeProblem(planeMesh(2, 1));
  ASSERT_TRUE(problem.has_value());
  EXPECT_NE(problem->find("edge v1-v2"), std::string::npos) << *problem;
  EXPECT_NE(problem->find("used by 1 face"), std::string::npos) << *problem;
  EXPECT_THROW(outwardFaceSense(planeMesh(2, 1)), Error);
}

TEST(Topology, FlippedFacesAreReorientedAndInsideOutMeshesTurned) {
  Mesh box = boxMesh({-1, -1, -1}, {1, 1, 1});
  // Flip face 2 and, separately, the whole mesh.
  std::reverse(box.faceVertexIndices.begin() + 8, box.faceVertexIndices.begin() + 12);
  box.finalize();
  std::vector<int> sense = outwardFaceSense(box);
  EXPECT_EQ(sense, (std::vector<int>{1, 1, -1, 1, 1, 1}));
  std::reverse(box.faceVertexIndices.begin(), box.faceVertexIndices.end());
  box.finalize();
  sense = outwardFaceSense(box);
  int flipped = 0;
  for (int s : sense) flipped += s == -1;
  EXPECT_EQ(flipped, 5);
}

TEST(Topology, OrientedOutwardWindsEveryFaceOutward) {
  Mesh box = boxMesh({-1, -1, -1}, {1, 1, 1});
  std::reverse(box.faceVertexIndices.begin() + 8, box.faceVertexIndices.begin() + 12);
  box.finalize();
  for (int s : outwardFaceSense(orientedOutward(box))) EXPECT_EQ(s, 1);
  EXPECT_EQ(orientationOf(Transform::scale({1, 1, -1})), -1);
  EXPECT_EQ(orientationOf(Transform::rotate(40, {1, 2, 3})), 1);
}

// The engine probe -----------------------------------------------------------------------------

// The renderer's own engine: a line through a sphere crosses its traced surface once in and once
// out, the closest hit is the entry, and the engine's triangles wind outward (the senses the
// verifier judges by), for planar and Catmull-Clark surfaces, under a mirror too.
TEST(Probe, ALineThroughASphereEntersOnceAndLeavesOnceAtEveryLevel) {
  for (SubdivisionScheme scheme : {SubdivisionScheme::Bilinear, SubdivisionScheme::CatmullClark}) {
    for (const Transform& toWorld : {Transform(), Transform::scale({1, 1, -1})}) {
      Mesh sphere = uvSphere(16, 8, 1);
      sphere.scheme = scheme;
      sphere.finalize();
      Scene scene = singleMeshScene(sphere, toWorld);
      EngineProbe probe(scene, {});
      ASSERT_TRUE(probe.enumerates()) << probe.engineName();
      const int orientation = orientationOf(toWorld);
      for (float level : {0.f, 3.5f, 7.f, 9.99f}) {
        const Ray ray{{0.1f, 0.2f, -5}, {0, 0, 1}};
        const RayDifferential diff = probe.differentialFor(ray, 4, level);
        const std::vector<SurfaceCrossing> x = probe.crossings(ray, diff);
        ASSERT_GE(x.size(), 2u) << schemeName(scheme) << " level " << level;
        EXPECT_EQ(crossingSense(x.front(), ray.direction, orientation), 1) << schemeName(scheme) << " level " << level;
        EXPECT_EQ(crossingSense(x.back(), ray.direction, orientation), -1) << schemeName(scheme) << " level " << level;
        EXPECT_NEAR(x.front().t, 5 - std::sqrt(1 - 0.05f), 0.1) << schemeName(scheme);
        SurfaceHit hit;
        ASSERT_TRUE(probe.engine().intersect(ray, diff, &hit));
        EXPECT_EQ(hit.t, x.front().t);
        const LineRay line{ray, diff, level, true};
        LineCheckOptions o;
        o.orientation = orientation;
        const LevelCounts c = checkLines(probe, {line}, o);
        EXPECT_TRUE(c.clean()) << c.toJson().dump();
        EXPECT_EQ(c.scalarTotal().rays, 3u);  // the line and two rays from inside along it
        EXPECT_EQ(c.packetTotal().rays, 3u);
      }
    }
  }
}

// The judgement can fail: an engine that drops every crossing of one micro-triangle in ten
// leaks, and the counts say so.
class LeakyEngine final : public FrameEngine {
 public:
  LeakyEngine() : inner_(makeFrameEngine()) {}
  void beginFrame(const Scene& s, const FrameContext& c) override { inner_->beginFrame(s, c); }
  void endFrame(EngineStats* st) override { inner_->endFrame(st); }
  size_t memoryBytes() const override { return inner_->memoryBytes(); }
  const char* name() const override { return "leaky"; }
  bool crossings(const Ray& r, const RayDifferential& d, std::vector<SurfaceCrossing>* out) const override {
    inner_->crossings(r, d, out);
    std::erase_if(*out, [](const SurfaceCrossing& x) { return x.element % 10 == 3; });
    return true;
  }
  bool intersect(const Ray& r, const RayDifferential& d, SurfaceHit* hit) const override {
    std::vector<SurfaceCrossing> x;
    crossings(r, d, &x);
    if (x.empty()) return false;
    hit->t = std::min_element(x.begin(), x.end(), [](auto& a, auto& b) { return a.t < b.t; })->t;
    return true;
  }
  bool occluded(const Ray& r, const RayDifferential& d) const override {
    SurfaceHit h;
    return intersect(r, d, &h);
  }

 private:
  std::unique_ptr<FrameEngine> inner_;
};

TEST(Probe, ALeakyEngineIsCaught) {
  WatertightOptions o;
  o.rays = 2000;
  o.maxLevel = 6;
  o.probe.makeEngine = [] { return std::make_unique<LeakyEngine>(); };
  const WatertightResult w = verifyWatertight(uvSphere(16, 8, 1), o);
  EXPECT_EQ(w.result.status, Status::Fail);
  EXPECT_GT(w.result.counts.windingErrors + w.result.counts.misses, 20u) << explain(w.result);
}

// The user-facing check ----------------------------------------------------------------------

TEST(Watertight, ClosedMeshesAtTheScalesOfEmbreesSuiteLeakNoRay) {
  struct Setup {
    Mesh mesh;
    float scale;
    Vec3f offset;
    float degrees;
  };
  const Setup setups[] = {{uvSphere(50, 25, 2), 1, Vec3f(0.f), 0},
                          {uvSphere(50, 25, 2), 1, Vec3f(0.f), 37},
                          {uvSphere(50, 25, 2), 1, {148376, 1234, -223423}, 37},  // Embree's offset
                          {boxMesh({-1, -1, -1}, {1, 1, 1}), 1e6f, Vec3f(0.f), 0},
                          {boxMesh({-1, -1, -1}, {1, 1, 1}), 1, Vec3f(1.5e5f), 23}};
  for (const Setup& s : setups) {
    WatertightOptions o;
    o.rays = 3000;
    o.scale = s.scale;
    o.offset = s.offset;
    o.rotateDegrees = s.degrees;
    o.rotateAxis = {1, 2, 3};
    const WatertightResult w = verifyWatertight(s.mesh, o);
    EXPECT_CASE_PASSES(w.result);
    EXPECT_LT(w.counts.insideNotPlaced, w.result.counts.rays / 20) << explain(w.result);
    EXPECT_GE(w.result.counts.rays, 2 * 2500u) << explain(w.result);  // single rays and packets
  }
}

// The judgement on crossings made by hand: two level-of-detail segments of a ray, their windows
// overlapping by 0.2 around the boundary at t = 3.
SurfaceCrossing crossingAt(float t, int segment, int sense) {
  SurfaceCrossing c;
  c.t = t;
  c.normal = Vec3f(0, 0, float(-sense));  // the ray runs along +z: entering faces it
  c.segment = segment;
  c.level = 2 - segment;
  c.segmentT0 = segment == 0 ? 0.f : 3.f;
  c.segmentT1 = segment == 0 ? 3.f : kInfinity;
  c.windowLo = segment == 0 ? 0.f : 2.8f;
  c.windowHi = segment == 0 ? 3.2f : kInfinity;
  c.coordinateScale = 4;
  return c;
}

TEST(Probe, OneCrossingMetAtBothLevelsOfAnOverlapCountsOnceAndIsReported) {
  const Vec3f z(0, 0, 1);
  uint64_t twoLevels = 0;
  // The fine pair's blend enters just before the boundary, the coarse pair's just after it.
  EXPECT_TRUE(lineSeesClosedSurfaces({crossingAt(2.95f, 0, 1), crossingAt(3.05f, 1, 1), crossingAt(4.5f, 1, -1)}, z, 1,
                                     &twoLevels));
  EXPECT_EQ(twoLevels, 1u);
  // Nested shells leave twice in a row across the boundary: no handover needed, none counted.
  twoLevels = 0;
  EXPECT_TRUE(lineSeesClosedSurfaces({crossingAt(1, 0, 1), crossingAt(2, 0, 1), crossingAt(2.9f, 0, -1),
                                      crossingAt(2.9f, 1, -1), crossingAt(3.1f, 0, -1), crossingAt(3.1f, 1, -1)},
                                     z, 1, &twoLevels));
  EXPECT_EQ(twoLevels, 0u);
  // A crack: the coarse pair lost its exit. No handover balances it.
  EXPECT_FALSE(lineSeesClosedSurfaces({crossingAt(2.95f, 0, 1), crossingAt(3.05f, 1, 1)}, z, 1));
  // Two entries farther apart than the overlap are two surfaces entered, not one seen twice.
  EXPECT_FALSE(lineSeesClosedSurfaces({crossingAt(2.5f, 0, 1), crossingAt(3.5f, 1, 1), crossingAt(4.5f, 1, -1)}, z, 1));
  // The same crossing an ulp each side of the boundary (the two blends meet there) is one.
  EXPECT_TRUE(lineSeesClosedSurfaces({crossingAt(2.9999998f, 0, 1), crossingAt(3.0000002f, 1, 1), crossingAt(4.5f, 1, -1)}, z, 1));
}

// Thin, nested and Catmull-Clark shapes (creased, coarse level pairs whose blends lie a percent
// of t apart), rotated: no ray leaks, doubles or disagrees.
TEST(Watertight, ThinNestedAndCatmullClarkShapesAreWatertight) {
  for (const ClosedShape& shape : closedShapes()) {
    if (shape.name != "thin_box_1e-2" && shape.name != "nested_spheres" && shape.name != "cc_cube_creased" &&
        shape.name != "cc_twisted_torus_creased")
      continue;
    SCOPED_TRACE(shape.name);
    WatertightOptions o;
    o.rays = 3000;
    o.scale = shape.scale;
    o.rotateDegrees = 23;
    o.rotateAxis = {1, 2, 3};
    const WatertightResult w = verifyWatertight(shape.mesh, o);
    EXPECT_GT(w.result.counts.rays, 1500u) << explain(w.result);
    EXPECT_CASE_PASSES(w.result);
  }
}

TEST(Watertight, RefusesAnOpenMeshNamingTheEdge) {
  try {
    verifyWatertight(planeMesh(1, 1), {});
    FAIL() << "an open mesh was accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("not closed"), std::string::npos) << e.what();
  }
}

TEST(Watertight, EveryLevelPairIsShotSinglyAndInPackets) {
  WatertightOptions o;
  o.rays = 3000;
  o.maxLevel = 9;
  const WatertightResult w = verifyWatertight(uvSphere(24, 12, 1), o);
  EXPECT_CASE_PASSES(w.result);
  for (int level = 0; level <= 9; ++level) {
    ASSERT_TRUE(w.counts.scalar.count(level)) << "no ray at level pair " << level << ": " << explain(w.result);
    EXPECT_GT(w.counts.scalar.at(level).rays, 50u) << level;
    EXPECT_EQ(w.counts.packets.at(level).rays, w.counts.scalar.at(level).rays) << level;
  }
}

TEST(Watertight, RefusesAShapeSinglePrecisionCannotHold) {
  Mesh far = boxMesh({1e6f, 1e6f, 1e6f}, {1e6f + 1, 1e6f + 1, 1e6f + 1});  // its own coordinates far out
  WatertightOptions o;
  o.maxLevel = 12;
  try {
    verifyWatertight(far, o);
    FAIL() << "accepted";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("single precision"), std::string::npos) << e.what();
  }
}

// The hard cases ---------------------------------------------------------------------------

TEST(HardCases, RaysThroughSharedVerticesAndEdgesFindExactlyOneCrossing) {
  EXPECT_CASE_PASSES(caseSharedVerticesAndEdges(3000));
}

TEST(HardCases, GrazingRaysNeverMissAClosedBoxNorCrossItTwice) { EXPECT_CASE_PASSES(caseGrazingBox(3000)); }

TEST(HardCases, TinyScaleIsWatertightAndSpawnedRaysDoNotSelfIntersect) {
  EXPECT_CASE_PASSES(caseScale("scale_1e-4", 1e-4f, Vec3f(0.f), 3000));
}

TEST(HardCases, HugeScaleIsWatertightAndSpawnedRaysDoNotSelfIntersect) {
  EXPECT_CASE_PASSES(caseScale("scale_1e6", 1e6f, Vec3f(0.f), 3000));
}

TEST(HardCases, FarFromTheOriginIsWatertightAndSpawnedRaysDoNotSelfIntersect) {
  EXPECT_CASE_PASSES(caseScale("offset_1.5e5", 1, Vec3f(1.5e5f), 3000));
}

TEST(HardCases, TinyMicropolygonsAreHitAtTheirCentroidsFromFarAway) { EXPECT_CASE_PASSES(caseTinyMicropolygons(3000)); }

TEST(HardCases, DegeneratePatchesBuildTraceAndRender) { EXPECT_CASE_PASSES(caseDegeneratePatches(3000)); }

TEST(HardCases, DuplicatedGeometryBuildsAndKeepsTheClosestHit) { EXPECT_CASE_PASSES(caseDuplicatedGeometry(2000)); }

TEST(HardCases, NanAndInfRaysReturnWithoutHangingOrLying) { EXPECT_CASE_PASSES(caseNanInfRays(4000)); }

TEST(HardCases, NanAndInfGeometryIsRefusedOrHarmlessAndReported) {
  const CaseResult r = caseNanInfGeometry();
  EXPECT_EQ(r.status, Status::Pass) << explain(r);
  EXPECT_EQ(r.crashes, 0u) << explain(r);
  EXPECT_EQ(r.nanPixels, 0u) << explain(r);
}

TEST(HardCases, NoShadowAcneOnAConvexSphereAtAnyScale) {
  for (float scale : {1e-4f, 1.f, 1e4f}) {
    const CaseResult r = caseShadowAcne(scale);
    EXPECT_CASE_PASSES(r);
    EXPECT_EQ(r.details.value("occlusion_rays_blocked", uint64_t(1)), 0u) << explain(r);
    EXPECT_GT(r.details.value("lit_pixels", uint64_t(0)), 100u) << explain(r);
  }
}

TEST(HardCases, NoLightLeaksPastABlockerAtAnyScale) {
  for (float scale : {1e-4f, 1.f, 1e4f}) EXPECT_CASE_PASSES(caseLightLeak(scale));
}

TEST(HardCases, LodPoppingBetweenConsecutiveFramesIsBounded) {
  const CaseResult r = caseTemporalStability();
  EXPECT_EQ(r.status, Status::Pass) << explain(r);
  std::printf("temporal stability: %s\n", r.details.dump().c_str());
}

TEST(HardCases, ExtremeOpenSubdivCagesBuildAndClosedOnesAreWatertight) {
  if (!std::filesystem::exists(kCorpus + "/opensubdiv")) GTEST_SKIP() << "no corpus at " << kCorpus;
  // The named extremes first, with their expected topology.
  struct Expect {
    const char* file;
    bool closed;
  };
  for (const Expect& e : {Expect{"catmark_pole360.obj", false}, Expect{"catmark_nonman_quadpole360.obj", false},
                          Expect{"catmark_cube.obj", true}, Expect{"catmark_torus.obj", true},
                          Expect{"catmark_hole_test1.obj", true}}) {
    const Mesh m = readObj(kCorpus + "/opensubdiv/" + e.file, SubdivisionScheme::Bilinear, e.file);
    EXPECT_EQ(!openEdgeProblem(m).has_value(), e.closed) << e.file << ": " << openEdgeProblem(m).value_or("closed");
  }
  const CaseResult r = caseCorpus(kCorpus, 400, {"opensubdiv"});
  EXPECT_EQ(r.crashes, 0u) << explain(r);
  EXPECT_GT(r.counts.rays, 10000u) << explain(r);
  EXPECT_GT(r.details.value("closed_and_verified", 0), 10) << explain(r);
  // The Catmull-Clark cages' measured residual (issue 14, still open): bounded, not zero.
  const RayCounts& c = r.counts;
  EXPECT_LE(c.misses + c.doubleHits + c.windingErrors + c.wrongClosest + c.occludedMisses, c.rays / 100) << explain(r);
}

TEST(Suite, RunsEveryCaseAndSummarisesThem) {
  SuiteOptions o;
  o.rays = 200;
  o.only = {"grazing_box", "corpus_cages"};
  std::vector<std::string> seen;
  const std::vector<CaseResult> results = runAll(o, [&](const std::string& name) { seen.push_back(name); });
  EXPECT_EQ(seen.size(), results.size());
  const nlohmann::json j = suiteJson(results);
  EXPECT_EQ(j["cases"].size(), results.size());
  EXPECT_EQ(j["totals"]["cases_skipped"], 1);  // the corpus, without --corpus
  EXPECT_EQ(results.size(), 2u);
  EXPECT_EQ(caseNames().size(), 18u);
  o.only = {"no_such_case"};
  EXPECT_THROW(runAll(o), Error);
  const std::string table = suiteTable(results);
  EXPECT_NE(table.find("grazing_box"), std::string::npos);
}

// Every fuzz seed and every saved fuzz finding (fuzz/crashes/) through the parsers as the app
// calls them: a mesh or scene, or a razor::Error; nothing else escapes. Under
// `make test-sanitize` this replays the findings with ASan + UBSan as well.
TEST(FuzzRegressions, SeedsAndSavedFindingsGiveAMeshOrAClearError) {
  namespace fs = std::filesystem;
  // As the scene target runs them: each input as scene.json beside the OBJ files of scenes/.
  const fs::path scratch = fs::temp_directory_path() / ("razor-fuzz-replay-" + std::to_string(::getpid()));
  fs::create_directories(scratch);
  std::error_code ec;
  for (const char* scene : {"anim", "cornell", "plane_under_light"})
    for (const auto& entry : fs::directory_iterator(fs::path(RAZOR_SOURCE_DIR) / "scenes" / scene, ec))
      if (entry.path().extension() == ".obj")
        fs::copy_file(entry.path(), scratch / entry.path().filename(), fs::copy_options::overwrite_existing, ec);
  int inputs = 0;
  for (const char* dir : {"fuzz/corpus/obj", "fuzz/corpus/scene", "fuzz/crashes"}) {
    for (const auto& entry : fs::directory_iterator(fs::path(RAZOR_SOURCE_DIR) / dir, ec)) {
      const std::string name = entry.path().filename().string();
      if (!entry.is_regular_file() || name == "README.md") continue;
      const bool scene = entry.path().extension() == ".json" || name.rfind("scene_file-", 0) == 0;
      ++inputs;
      try {
        if (scene) {
          fs::copy_file(entry.path(), scratch / "scene.json", fs::copy_options::overwrite_existing);
          loadSceneFile((scratch / "scene.json").string());
        } else {
          readObj(entry.path().string(), SubdivisionScheme::Bilinear, "replay");
        }
      } catch (const Error&) {
      } catch (const std::exception& e) {
        ADD_FAILURE() << entry.path() << " threw " << e.what() << " (not a razor::Error)";
      }
    }
  }
  fs::remove_all(scratch, ec);
  EXPECT_GT(inputs, 10);
}

TEST(Warnings, OverflowingTransformsAreReportedCleanScenesAreNot) {
  Scene scene = singleMeshScene(boxMesh({-1, -1, -1}, {1, 1, 1}), Transform::scale(Vec3f(1e30f)) * Transform::scale(Vec3f(1e30f)));
  EXPECT_EQ(geometryWarnings(scene).size(), 1u);
  EXPECT_TRUE(geometryWarnings(singleMeshScene(boxMesh({-1, -1, -1}, {1, 1, 1}))).empty());
}

}  // namespace razor::verify
