#include "razor/geometry/catmull_clark.h"

#include <gtest/gtest.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include <opensubdiv/far/patchMap.h>
#include <opensubdiv/far/patchTable.h>
#include <opensubdiv/far/patchTableFactory.h>
#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/ptexIndices.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>

#include <tbb/parallel_for.h>

#include "razor/intersect/grid_intersect.h"
#include "razor/testing/kdtree.h"
#include "razor/core/error.h"
#include "razor/scene/obj_reader.h"

namespace razor {

namespace {

namespace Far = OpenSubdiv::Far;
namespace Sdc = OpenSubdiv::Sdc;

std::string corpusDir() { return std::string(RAZOR_SOURCE_DIR) + "/../shared/corpus/opensubdiv"; }
bool haveCorpus() { return std::filesystem::is_directory(corpusDir()); }
bool longTests() {
  const char* e = std::getenv("RAZOR_LONG_TESTS");
  return e && std::string(e) == "1";
}

Mesh loadCorpus(const std::string& name) {
  return readObj(corpusDir() + "/" + name + ".obj", SubdivisionScheme::CatmullClark, name);
}

// The corpus's Catmull-Clark cages, without hierarchical edits (which we do not support).
std::vector<std::string> corpusNames() {
  std::vector<std::string> names;
  for (const auto& entry : std::filesystem::directory_iterator(corpusDir())) {
    const std::string stem = entry.path().stem().string();
    if (entry.path().extension() == ".obj" && stem.rfind("catmark_", 0) == 0 &&
        stem.find("hedit") == std::string::npos)
      names.push_back(stem);
  }
  std::sort(names.begin(), names.end());
  return names;
}

Mesh finish(Mesh m, const std::string& name) {
  m.name = name;
  m.scheme = SubdivisionScheme::CatmullClark;
  m.finalize();
  return m;
}

void addFace(Mesh& m, std::initializer_list<int> v) {
  m.faceVertexCounts.push_back(int(v.size()));
  for (int i : v) m.faceVertexIndices.push_back(i);
}

// A cube of half-size h, faces wound counter-clockwise seen from outside.
Mesh cubeMesh(float h, const std::string& name = "cube") {
  Mesh m;
  for (int i = 0; i < 8; ++i) m.restPositions.push_back({i & 1 ? h : -h, i & 2 ? h : -h, i & 4 ? h : -h});
  addFace(m, {0, 2, 3, 1});  // z-
  addFace(m, {4, 5, 7, 6});  // z+
  addFace(m, {0, 1, 5, 4});  // y-
  addFace(m, {2, 6, 7, 3});  // y+
  addFace(m, {0, 4, 6, 2});  // x-
  addFace(m, {1, 3, 7, 5});  // x+
  return finish(std::move(m), name);
}

Mesh creasedCube() {
  Mesh m = cubeMesh(1, "creased_cube");
  m.tags.push_back({"crease", {4, 5, 5, 7}, {2.5f}, {}, 1});   // semi-sharp
  m.tags.push_back({"crease", {0, 1}, {10.f}, {}, 2});         // infinitely sharp in effect
  m.tags.push_back({"corner", {6}, {3.f}, {}, 3});
  return m;
}

// A closed cone: n triangles around an apex of valence n and an n-gon base.
Mesh coneMesh(int n, const std::string& name) {
  Mesh m;
  for (int i = 0; i < n; ++i) {
    const float a = 2 * kPi * i / n;
    m.restPositions.push_back({std::cos(a), std::sin(a) * (1 + 0.2f * (i % 3)), 0});
  }
  m.restPositions.push_back({0.1f, 0, 1.5f});
  for (int i = 0; i < n; ++i) addFace(m, {i, (i + 1) % n, n});
  std::vector<int> base;
  for (int i = n - 1; i >= 0; --i) base.push_back(i);
  m.faceVertexCounts.push_back(n);
  m.faceVertexIndices.insert(m.faceVertexIndices.end(), base.begin(), base.end());
  return finish(std::move(m), name);
}

// A torus of n x m quads: every vertex regular, every face one bicubic patch.
Mesh torusMesh(int n, int m) {
  Mesh t;
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) {
      const float a = 2 * kPi * i / n, b = 2 * kPi * j / m;
      t.restPositions.push_back({(2 + 0.7f * std::cos(b)) * std::cos(a), (2 + 0.7f * std::cos(b)) * std::sin(a), 0.7f * std::sin(b)});
    }
  for (int j = 0; j < m; ++j)
    for (int i = 0; i < n; ++i) {
      const int i1 = (i + 1) % n, j1 = (j + 1) % m;
      addFace(t, {j * n + i, j * n + i1, j1 * n + i1, j1 * n + i});
    }
  return finish(std::move(t), fmt::format("torus{}x{}", n, m));
}

// A closed pentagonal prism with one side split into two triangles: quads next to pentagons (half
// edges against whole edges), triangles, and a crease around the top.
Mesh prismMesh() {
  Mesh m;
  for (int z = 0; z < 2; ++z)
    for (int i = 0; i < 5; ++i) {
      const float a = 2 * kPi * i / 5;
      m.restPositions.push_back({std::cos(a), std::sin(a), z * 1.3f});
    }
  addFace(m, {4, 3, 2, 1, 0});
  addFace(m, {5, 6, 7, 8, 9});
  for (int i = 0; i < 5; ++i) {
    const int j = (i + 1) % 5;
    if (i == 2) {
      addFace(m, {i, j, 5 + j});
      addFace(m, {i, 5 + j, 5 + i});
    } else {
      addFace(m, {i, j, 5 + j, 5 + i});
    }
  }
  m.tags.push_back({"crease", {5, 6, 6, 7, 7, 8}, {1.5f}, {}, 1});
  return finish(std::move(m), "prism");
}

// ---------------------------------------------------------------------------------------------
// Tessellating a whole mesh instance the way the renderer would.

struct Tessellation {
  GridStore store;
  std::vector<PatchRates> rates;
  std::vector<uint32_t> firstGrid;  // per patch, and one past the end
};

Tessellation tessellatePatches(const CatmullClarkMesh& cc, const Transform& xf, std::vector<PatchRates> rates,
                               const Displacement* d) {
  Tessellation t;
  const int n = cc.patchCount();
  t.rates = std::move(rates);
  t.firstGrid.assign(n + 1, 0);
  for (int p = 0; p < n; ++p) t.firstGrid[p + 1] = t.firstGrid[p] + t.rates[p].gridCount();
  t.store.grids.resize(t.firstGrid.back());
  size_t vertices = 0, nodes = 0;
  for (int p = 0; p < n; ++p) {
    const int cu = std::min(t.rates[p].nu, kMaxGridCells), cv = std::min(t.rates[p].nv, kMaxGridCells);
    for (uint32_t g = t.firstGrid[p]; g < t.firstGrid[p + 1]; ++g) {
      Grid& grid = t.store.grids[g];
      grid.firstVertex = uint32_t(vertices);
      grid.firstNode = uint32_t(nodes);
      grid.nu = uint16_t(cu);
      grid.nv = uint16_t(cv);
      grid.basePatch = uint32_t(p);
      vertices += size_t(cu + 1) * (cv + 1);
      nodes += GridStore::bvhNodeCount(cu, cv);
    }
  }
  t.store.positions.resize(vertices);
  t.store.normals.resize(vertices);
  t.store.uvs.resize(vertices);
  t.store.bvh.resize(nodes);
  for (int p = 0; p < n; ++p)
    for (uint32_t g = t.firstGrid[p]; g < t.firstGrid[p + 1]; ++g)
      tessellateCatmullClarkGrid(cc, p, xf, t.rates[p], subPatchOfGrid(t.rates[p], int(g - t.firstGrid[p])),
                                 &t.store, g, d);
  return t;
}

Tessellation tessellate(const CatmullClarkMesh& cc, const Transform& xf, const std::vector<int>& curveRates,
                        const Displacement* d) {
  std::vector<PatchRates> rates(cc.patchCount());
  for (int p = 0; p < cc.patchCount(); ++p) rates[p] = catmullClarkRates(cc, p, curveRates);
  return tessellatePatches(cc, xf, std::move(rates), d);
}

// Patch lattice vertex (i, j) as stored in the grids (every copy must agree).
struct LatticeReader {
  const Tessellation& t;
  Vec3f at(int p, int i, int j) const {
    const PatchRates& r = t.rates[p];
    const int cu = std::min(r.nu, kMaxGridCells), cv = std::min(r.nv, kMaxGridCells);
    const int gu = std::min(i / cu, r.gridsU() - 1), gv = std::min(j / cv, r.gridsV() - 1);
    const Grid& g = t.store.grids[t.firstGrid[p] + gv * r.gridsU() + gu];
    return t.store.positions[g.firstVertex + (j - gv * cv) * (cu + 1) + (i - gu * cu)];
  }
};

using Bits = std::array<uint32_t, 3>;
Bits bitsOf(Vec3f p) {
  Bits b;
  std::memcpy(b.data(), &p, sizeof(b));
  return b;
}

std::vector<int> randomCurveRates(const CatmullClarkMesh& cc, std::mt19937& rng, int maxLog2) {
  std::vector<int> rates(cc.curveCount());
  for (int c = 0; c < cc.curveCount(); ++c) {
    rates[c] = 1 << std::uniform_int_distribution<int>(0, maxLog2)(rng);
    if (cc.curveNeedsEvenRate(c)) rates[c] = std::max(rates[c], 2);
  }
  return rates;
}

// Checks that every curve's vertices agree bit for bit among all the patches that meet it, and
// that every cage vertex is one point for all the patches around it. Returns the shared points.
size_t expectNoCracks(const Mesh& mesh, const CatmullClarkMesh& cc, const Tessellation& t) {
  const LatticeReader lattice{t};
  // Group: (curve, face) for cage edges (an n-gon's two half edges form one group), (curve,
  // patch) for spokes. Each group: the distinct points along the curve.
  std::map<int, std::map<int, std::set<Bits>>> groups;
  std::map<int, std::set<Bits>> corners;
  std::vector<int> faceStart(mesh.faceVertexCounts.size() + 1, 0);
  for (size_t f = 0; f < mesh.faceVertexCounts.size(); ++f) faceStart[f + 1] = faceStart[f] + mesh.faceVertexCounts[f];
  for (int p = 0; p < cc.patchCount(); ++p) {
    const PatchRates& r = t.rates[p];
    // Intra-patch: tile borders shared by two grids must agree too.
    for (uint32_t g = t.firstGrid[p]; g < t.firstGrid[p + 1]; ++g) {
      const SubPatch sub = subPatchOfGrid(r, int(g - t.firstGrid[p]));
      const Grid& grid = t.store.grids[g];
      for (int j = 0; j <= sub.cellsV; ++j)
        for (int i = 0; i <= sub.cellsU; ++i) {
          const Vec3f a = t.store.positions[grid.firstVertex + j * (sub.cellsU + 1) + i];
          const Vec3f b = lattice.at(p, sub.i0 + i, sub.j0 + j);
          EXPECT_EQ(bitsOf(a), bitsOf(b)) << "patch " << p << " lattice " << sub.i0 + i << "," << sub.j0 + j;
        }
    }
    const CatmullClarkPatchInfo& info = cc.patch(p);
    for (int e = 0; e < 4; ++e) {
      const CatmullClarkEdge& pe = cc.patchEdge(p, e);
      const bool spoke = pe.curve >= cc.cageEdgeCount();
      std::set<Bits>& group = groups[pe.curve][spoke ? p : info.face];
      const int n = e == 0 || e == 2 ? r.nu : r.nv;
      for (int k = 0; k <= n; ++k) {
        const int i = e == 0 || e == 2 ? k : (e == 1 ? r.nu : 0);
        const int j = e == 1 || e == 3 ? k : (e == 2 ? r.nv : 0);
        group.insert(bitsOf(lattice.at(p, i, j)));
      }
    }
    const int fv = faceStart[info.face];
    if (info.subFace < 0) {
      const int ci[4][2] = {{0, 0}, {r.nu, 0}, {r.nu, r.nv}, {0, r.nv}};
      for (int c = 0; c < 4; ++c) corners[mesh.faceVertexIndices[fv + c]].insert(bitsOf(lattice.at(p, ci[c][0], ci[c][1])));
    } else {
      corners[mesh.faceVertexIndices[fv + info.subFace]].insert(bitsOf(lattice.at(p, 0, 0)));
    }
  }
  size_t shared = 0;
  for (const auto& [curve, byGroup] : groups) {
    const std::set<Bits>& first = byGroup.begin()->second;
    for (const auto& [key, pts] : byGroup) {
      EXPECT_EQ(pts, first) << cc.name() << ": curve " << curve << " group " << key << " differs from group "
                            << byGroup.begin()->first;
      if (byGroup.size() > 1 && key != byGroup.begin()->first) shared += pts.size();
    }
  }
  for (const auto& [v, pts] : corners) EXPECT_EQ(pts.size(), 1u) << cc.name() << ": cage vertex " << v;
  return shared;
}

// Closed: every edge of the cage is shared by exactly two faces, and no face is a hole.
bool isClosed(const Mesh& mesh) {
  for (const MeshTag& t : mesh.tags)
    if (t.name == "hole") return false;
  std::map<std::pair<int, int>, int> uses;
  size_t offset = 0;
  for (int n : mesh.faceVertexCounts) {
    for (int k = 0; k < n; ++k) {
      int a = mesh.faceVertexIndices[offset + k], b = mesh.faceVertexIndices[offset + (k + 1) % n];
      ++uses[{std::min(a, b), std::max(a, b)}];
    }
    offset += n;
  }
  for (const auto& [e, count] : uses)
    if (count != 2) return false;
  return true;
}

// ---------------------------------------------------------------------------------------------
// An independent reference: OpenSubdiv's Far patch table (adaptive refinement, Gregory end
// caps), evaluated in double precision through PatchMap and EvaluateBasis.

struct DPoint {
  double p[3] = {0, 0, 0};
  void Clear(void* = nullptr) { p[0] = p[1] = p[2] = 0; }
  void AddWithWeight(const DPoint& s, double w) {
    p[0] += w * s.p[0]; p[1] += w * s.p[1]; p[2] += w * s.p[2];
  }
};

class FarReference {
 public:
  explicit FarReference(const Mesh& mesh) {
    Far::TopologyDescriptor desc;
    desc.numVertices = int(mesh.restPositions.size());
    desc.numFaces = int(mesh.faceVertexCounts.size());
    desc.numVertsPerFace = mesh.faceVertexCounts.data();
    desc.vertIndicesPerFace = mesh.faceVertexIndices.data();
    Sdc::Options o;
    o.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
    for (const MeshTag& t : mesh.tags) {
      if (t.name == "crease")
        for (size_t k = 0; k + 1 < t.ints.size(); k += 2) {
          pairs_.push_back(t.ints[k]);
          pairs_.push_back(t.ints[k + 1]);
          weights_.push_back(t.floats.size() == 1 ? t.floats[0] : t.floats[k / 2]);
        }
      if (t.name == "corner")
        for (size_t k = 0; k < t.ints.size(); ++k) {
          corners_.push_back(t.ints[k]);
          cornerWeights_.push_back(t.floats.size() == 1 ? t.floats[0] : t.floats[k]);
        }
      if (t.name == "hole") holes_.insert(holes_.end(), t.ints.begin(), t.ints.end());
      if (t.name == "interpolateboundary")
        o.SetVtxBoundaryInterpolation(t.ints[0] == 0   ? Sdc::Options::VTX_BOUNDARY_NONE
                                      : t.ints[0] == 1 ? Sdc::Options::VTX_BOUNDARY_EDGE_AND_CORNER
                                                       : Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
      if (t.name == "creasemethod" && t.strings[0] == "chaikin") o.SetCreasingMethod(Sdc::Options::CREASE_CHAIKIN);
      if (t.name == "smoothtriangles" && t.strings[0] == "smooth") o.SetTriangleSubdivision(Sdc::Options::TRI_SUB_SMOOTH);
    }
    desc.numCreases = int(weights_.size());
    desc.creaseVertexIndexPairs = pairs_.data();
    desc.creaseWeights = weights_.data();
    desc.numCorners = int(corners_.size());
    desc.cornerVertexIndices = corners_.data();
    desc.cornerWeights = cornerWeights_.data();
    desc.numHoles = int(holes_.size());
    desc.holeIndices = holes_.data();
    using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
    refiner_.reset(Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, o)));
    // Bfr's defaults: isolate sharp features to level 6, smooth irregular ones to level 2.
    Far::PatchTableFactory::Options po(6);
    po.SetEndCapType(Far::PatchTableFactory::Options::ENDCAP_GREGORY_BASIS);
    po.useInfSharpPatch = true;
    po.generateLegacySharpCornerPatches = false;
    po.SetPatchPrecision<double>();
    Far::TopologyRefiner::AdaptiveOptions ao = po.GetRefineAdaptiveOptions();
    ao.SetSecondaryLevel(2);
    refiner_->RefineAdaptive(ao);
    table_.reset(Far::PatchTableFactory::Create(*refiner_, po));
    map_ = std::make_unique<Far::PatchMap>(*table_);
    ptex_ = std::make_unique<Far::PtexIndices>(*refiner_);
    const int refined = refiner_->GetNumVerticesTotal();
    points_.resize(refined + table_->GetNumLocalPoints());
    for (size_t i = 0; i < mesh.positions.size(); ++i)
      for (int a = 0; a < 3; ++a) points_[i].p[a] = mesh.positions[i][a];
    Far::PrimvarRefinerReal<double> primvar(*refiner_);
    DPoint* src = points_.data();
    for (int level = 1; level <= refiner_->GetMaxLevel(); ++level) {
      DPoint* dst = src + refiner_->GetLevel(level - 1).GetNumVertices();
      primvar.Interpolate(level, src, dst);
      src = dst;
    }
    if (table_->GetNumLocalPoints() > 0)
      table_->GetLocalPointStencilTable<double>()->UpdateValues(points_.data(), points_.data() + refined);
  }

  // The limit at (u, v) of patch (face, subFace) of the razor mesh.
  bool at(int face, int subFace, double u, double v, double out[3]) const {
    const int ptexFace = ptex_->GetFaceId(face) + std::max(subFace, 0);
    const Far::PatchMap::Handle* h = map_->FindPatch(ptexFace, u, v);
    if (!h) return false;
    double w[20];
    table_->EvaluateBasis(*h, u, v, w);
    const auto cvs = table_->GetPatchVertices(*h);
    out[0] = out[1] = out[2] = 0;
    for (int i = 0; i < cvs.size(); ++i)
      for (int a = 0; a < 3; ++a) out[a] += w[i] * points_[cvs[i]].p[a];
    return true;
  }

 private:
  std::vector<int> pairs_, corners_, holes_;
  std::vector<float> weights_, cornerWeights_;
  std::unique_ptr<Far::TopologyRefiner> refiner_;
  std::unique_ptr<Far::PatchTable> table_;
  std::unique_ptr<Far::PatchMap> map_;
  std::unique_ptr<Far::PtexIndices> ptex_;
  std::vector<DPoint> points_;
};

double dist(Vec3f a, const double b[3]) {
  const double dx = a.x - b[0], dy = a.y - b[1], dz = a.z - b[2];
  return std::sqrt(dx * dx + dy * dy + dz * dz);
}

struct AccuracyRow {
  double vertexError = 0;  // lattice vertices against the reference at the same parameter
  double chordError = 0;   // edge and diagonal midpoints of the cells against the limit there
};

// Tessellates every patch uniformly at `rate` (no snapping) and measures, relative to the
// mesh's size.
AccuracyRow measureAccuracy(const Mesh& mesh, const CatmullClarkMesh& cc, const FarReference& ref, int rate) {
  // Uniform rates on every patch edge: no snapping, so every vertex sits at its lattice
  // parameter. (Next to an n-gon the two sides then use different lattices on a cage edge: fine
  // for measuring accuracy, not crack-free.)
  PatchRates uniform;
  uniform.edge = {rate, rate, rate, rate};
  uniform.nu = uniform.nv = rate;
  const Tessellation t = tessellatePatches(cc, Transform(), std::vector<PatchRates>(cc.patchCount(), uniform), nullptr);
  const LatticeReader lattice{t};
  const float size = length(mesh.objectBounds.diagonal());
  AccuracyRow row;
  double ref3[3];
  // Big cages: every step-th patch, the same ones at every rate (about 400k cells at rate 64).
  const int step = std::max(1, int(size_t(cc.patchCount()) * 64 * 64 / 400000));
  for (int p = 0; p < cc.patchCount(); p += step) {
    const CatmullClarkPatchInfo& info = cc.patch(p);
    const PatchRates& r = t.rates[p];
    EXPECT_EQ(r.nu, rate);
    EXPECT_EQ(r.nv, rate);
    for (int j = 0; j <= r.nv; ++j)
      for (int i = 0; i <= r.nu; ++i) {
        const double u = double(i) / r.nu, v = double(j) / r.nv;
        if (ref.at(info.face, info.subFace, u, v, ref3)) row.vertexError = std::max(row.vertexError, dist(lattice.at(p, i, j), ref3));
        // Midpoints of the cell's bottom and left edges and of its diagonal (00, 11).
        const int mids[3][2] = {{1, 0}, {0, 1}, {1, 1}};
        for (const auto& m : mids) {
          const int i1 = i + m[0], j1 = j + m[1];
          if (i1 > r.nu || j1 > r.nv) continue;
          const Vec3f chord = (lattice.at(p, i, j) + lattice.at(p, i1, j1)) * 0.5f;
          if (ref.at(info.face, info.subFace, (i + 0.5 * m[0]) / r.nu, (j + 0.5 * m[1]) / r.nv, ref3))
            row.chordError = std::max(row.chordError, dist(chord, ref3));
        }
      }
  }
  row.vertexError /= size;
  row.chordError /= size;
  return row;
}

std::string accuracyTable(const Mesh& mesh, const CatmullClarkMesh& cc, const FarReference& ref,
                          std::vector<AccuracyRow>* rows) {
  std::string text = fmt::format("  {:<28} {:>5} {:>12} {:>12} {:>6}\n", mesh.name, "rate", "vertex err", "chord err", "order");
  for (int rate = 1; rate <= 64; rate *= 2) {
    rows->push_back(measureAccuracy(mesh, cc, ref, rate));
    const AccuracyRow& a = rows->back();
    const double order = rows->size() > 1 ? std::log2((*rows)[rows->size() - 2].chordError / a.chordError) : 0;
    text += fmt::format("  {:<28} {:>5} {:>12.3e} {:>12.3e} {:>6}\n", "", rate, a.vertexError, a.chordError,
                        rows->size() > 1 ? fmt::format("{:.2f}", order) : std::string("-"));
  }
  return text;
}


// ---------------------------------------------------------------------------------------------
// Rays from inside closed cages.

Vec3f randomDirection(std::mt19937& rng) {
  std::normal_distribution<float> g;
  for (;;) {
    Vec3f d(g(rng), g(rng), g(rng));
    const float l = length(d);
    if (l > 1e-3f) return d / l;
  }
}

struct Traced {
  GridStore store;
  KdTree tree;
};

// The t of every triangle the ray hits within [tLo, tHi], through the kD-tree.
std::vector<float> hitsWithin(const Traced& tr, const Ray& ray, const Vec3f& invDir, float tLo, float tHi) {
  Ray r = ray;
  r.tMin = tLo;
  r.tMax = tHi;
  const WatertightRay wray(r);
  std::vector<uint32_t> seen;
  std::vector<float> ts;
  tr.tree.intersect(r, invDir, [&](uint32_t g, float) {
    if (std::find(seen.begin(), seen.end(), g) != seen.end()) return kInfinity;
    seen.push_back(g);
    const Grid& grid = tr.store.grids[g];
    const Vec3f* p = &tr.store.positions[grid.firstVertex];
    const int row = grid.nu + 1;
    for (int v = 0; v < grid.nv; ++v)
      for (int u = 0; u < grid.nu; ++u) {
        const int i = v * row + u;
        TriangleHit h;
        if (intersectTriangle(wray, p[i], p[i + 1], p[i + row + 1], tLo, tHi, &h)) ts.push_back(h.t);
        if (intersectTriangle(wray, p[i], p[i + row + 1], p[i + row], tLo, tHi, &h)) ts.push_back(h.t);
      }
    return kInfinity;
  });
  return ts;
}

// Distinct crossings of the whole ray with the tessellation (hits within 1e-6 relative merged).
int crossings(const Traced& tr, const Ray& ray) {
  const Vec3f invDir(1.f / ray.direction.x, 1.f / ray.direction.y, 1.f / ray.direction.z);
  std::vector<float> ts = hitsWithin(tr, ray, invDir, 0, kInfinity);
  std::sort(ts.begin(), ts.end());
  int n = 0;
  for (size_t i = 0; i < ts.size(); ++i)
    if (i == 0 || ts[i] > ts[i - 1] * (1 + 1e-6f)) ++n;
  return n;
}

struct WatertightResult {
  size_t rays = 0, misses = 0, doubles = 0, origins = 0, grids = 0, micropolygons = 0;
  int minRate = 1 << 30, maxRate = 0;
};

// Tessellates the cage at rates that vary across it (so neighbours differ), then shoots rays in
// random directions from points inside it; every one must hit.
WatertightResult shootFromInside(const Mesh& mesh, const Transform& placement, size_t rays, uint32_t seed,
                                 const Displacement* displacement = nullptr) {
  const CatmullClarkMesh cc(mesh);
  // Every shape at the size of Embree's test sphere (radius 2: a diagonal of 4), then placed.
  const Transform xf = placement * Transform::scale(Vec3f(4 / length(mesh.objectBounds.diagonal()))) *
                       Transform::translate(-mesh.objectBounds.center());
  const float diag = 4;
  const Vec3f centre = xf.point(mesh.objectBounds.center());
  const EdgeTarget target = [&](const Bounds3f& r) {
    const Vec3f c = (r.center() - centre) / diag;
    return diag * (0.003f + 0.06f * (0.5f + 0.5f * std::sin(17 * c.x + 11 * c.y - 13 * c.z)));
  };
  Traced tr;
  {
    Tessellation t = tessellate(cc, xf, catmullClarkCurveRates(cc, xf, target), displacement);
    tr.store = std::move(t.store);
  }
  WatertightResult res;
  for (int c : catmullClarkCurveRates(cc, xf, target)) {
    res.minRate = std::min(res.minRate, c);
    res.maxRate = std::max(res.maxRate, c);
  }
  res.grids = tr.store.grids.size();
  res.micropolygons = tr.store.micropolygonCount();
  std::vector<Bounds3f> boxes;
  for (const Grid& g : tr.store.grids) boxes.push_back(g.bounds);
  tr.tree.build(boxes);

  // Origins: just inside the limit surface at patch centres, kept when 8 rays in random
  // directions all cross the tessellation an odd number of times.
  std::mt19937 rng(seed);
  std::vector<Vec3f> origins;
  for (int attempt = 0; attempt < 600 && origins.size() < 24; ++attempt) {
    const int p = std::uniform_int_distribution<int>(0, cc.patchCount() - 1)(rng);
    Vec3f P, N;
    cc.evaluate(p, 0.5f, 0.5f, &P, &N, nullptr);
    const float depth = diag * (attempt % 3 == 0 ? 0.05f : attempt % 3 == 1 ? 0.02f : 0.005f);
    for (float side : {-1.f, 1.f}) {
      const Vec3f nw = normalize(xf.normal(N));
      const Vec3f o = xf.point(P) + nw * (side * depth);
      bool inside = true;
      for (int k = 0; k < 8 && inside; ++k) inside = crossings(tr, Ray{o, randomDirection(rng)}) % 2 == 1;
      if (inside) {
        origins.push_back(o);
        break;
      }
    }
  }
  res.origins = origins.size();
  if (origins.empty()) return res;
  for (size_t i = 0; i < rays; ++i) {
    Ray ray{origins[i % origins.size()], randomDirection(rng)};
    const Vec3f invDir(1.f / ray.direction.x, 1.f / ray.direction.y, 1.f / ray.direction.z);
    const WatertightRay wray(ray);
    const float t = tr.tree.intersect(ray, invDir, [&](uint32_t g, float tMax) {
      GridHit h;
      h.t = tMax;
      return intersectGrid(tr.store, g, ray, wray, invDir, &h) ? h.t : kInfinity;
    });
    ++res.rays;
    if (!(t < kInfinity)) {
      ++res.misses;
      continue;
    }
    if (hitsWithin(tr, ray, invDir, t * (1 - 1e-6f), t * (1 + 1e-6f)).size() > 1) ++res.doubles;
  }
  return res;
}
}  // namespace

// ---------------------------------------------------------------------------------------------

TEST(CatmullClark, UnitCubeFaceCentreLimit) {
  // anchors.md: "on a unit cube cage the limit point at a face centre is 0.83951 from the
  // centre". That holds for the cube with corners at +-1 (edge 2, like catmark_cube.obj); by
  // Catmull-Clark's limit masks it is (16 + 4 * 4 * 0.75 + 4 * 5/9) / 36 = 0.839506 times the
  // half edge, so a cube of edge 1 gives 0.419753.
  for (float h : {1.f, 0.5f}) {
    const Mesh mesh = cubeMesh(h);
    const CatmullClarkMesh cc(mesh);
    ASSERT_EQ(cc.patchCount(), 6);
    for (int p = 0; p < 6; ++p) {
      Vec3f P, N;
      Vec2f uv;
      cc.evaluate(p, 0.5f, 0.5f, &P, &N, &uv);
      EXPECT_NEAR(length(P), 0.8395062 * h, 2e-6) << "half size " << h << ", patch " << p;
      EXPECT_NEAR(dot(N, P / length(P)), 1.f, 1e-5f) << "outward unit normal";
    }
  }
  if (!haveCorpus()) GTEST_SKIP() << "corpus not found at " << corpusDir();
  const Mesh mesh = loadCorpus("catmark_cube");
  const CatmullClarkMesh cc(mesh);
  for (int p = 0; p < cc.patchCount(); ++p) {
    Vec3f P;
    cc.evaluate(p, 0.5f, 0.5f, &P, nullptr, nullptr);
    EXPECT_NEAR(length(P), 0.8395062, 2e-6) << "catmark_cube patch " << p;
  }
}

TEST(CatmullClark, PatchesEdgesAndOwners) {
  const Mesh prism = prismMesh();
  const CatmullClarkMesh cc(prism);
  // 2 pentagons (5 sub-faces each), 4 quads, 2 triangles (3 sub-faces each).
  EXPECT_EQ(cc.patchCount(), 10 + 4 + 6);
  EXPECT_EQ(cc.cageEdgeCount(), 16);
  EXPECT_EQ(cc.curveCount(), 16 + 10 + 6);
  // Every patch corner at the same parameter on both sides of a curve is the same point, and
  // every patch edge, evaluated by its own surface, lies on its curve.
  for (int p = 0; p < cc.patchCount(); ++p)
    for (int e = 0; e < 4; ++e) {
      const CatmullClarkEdge& pe = cc.patchEdge(p, e);
      const int R = pe.half ? 8 : 4, r = 4;
      for (int k = 0; k <= r; ++k) {
        const float s = float(k) / r;
        const float u = e == 0 || e == 2 ? s : (e == 1 ? 1.f : 0.f), v = e == 1 || e == 3 ? s : (e == 2 ? 1.f : 0.f);
        Vec3f own, canonical;
        cc.evaluate(p, u, v, &own, nullptr, nullptr);
        cc.curvePoint(pe.curve, pe.start * R / 2 + (pe.reversed ? -k : k), R, &canonical, nullptr, nullptr);
        EXPECT_LT(distance(own, canonical), 1e-5f) << "patch " << p << " edge " << e << " k " << k;
      }
      EXPECT_GE(cc.curveOwner(pe.curve).face, 0);
    }
  // Bounds hold the limit surface.
  for (int p = 0; p < cc.patchCount(); ++p)
    for (int j = 0; j <= 8; ++j)
      for (int i = 0; i <= 8; ++i) {
        Vec3f P;
        cc.evaluate(p, i / 8.f, j / 8.f, &P, nullptr, nullptr);
        EXPECT_TRUE(cc.patchBounds(p).contains(P)) << p;
      }
}

TEST(CatmullClark, RatesArePowersOfTwoFromTheCurveAlone) {
  const Mesh prism = prismMesh();
  const CatmullClarkMesh cc(prism);
  const Transform xf = Transform::translate({3, -1, 2}) * Transform::scale({2, 1, 0.5f});
  const EdgeTarget target = [](const Bounds3f& b) { return 0.05f + 0.1f * std::abs(b.center().x - 3); };
  const std::vector<int> curveRates = catmullClarkCurveRates(cc, xf, target);
  for (int c = 0; c < cc.curveCount(); ++c) {
    EXPECT_EQ(curveRates[c] & (curveRates[c] - 1), 0);
    EXPECT_GE(curveRates[c], cc.curveNeedsEvenRate(c) ? 2 : 1);
  }
  for (int p = 0; p < cc.patchCount(); ++p) {
    const PatchRates a = catmullClarkRates(cc, p, xf, target), b = catmullClarkRates(cc, p, curveRates);
    EXPECT_EQ(a.edge, b.edge);
    EXPECT_EQ(a.nu, std::max(a.edge[0], a.edge[2]));
    EXPECT_EQ(a.nv, std::max(a.edge[1], a.edge[3]));
  }
}

TEST(CatmullClark, ConvergesToOpenSubdivPatchTableLimit) {
  // The grid vertices lie on the limit (to float rounding) and the chord error (midpoints of grid
  // edges and diagonals against the limit at the same parameter) falls with order ~2 as the rate
  // doubles: reached by rate 64 on smooth cages and moderate creases; semi-sharp creases of
  // sharpness s bend the surface within about 2^-s of the edge, so there the order climbs
  // towards 2 only at rates beyond 2^s.
  struct Case {
    Mesh mesh;
    double minOrder;   // of the last doubling (32 -> 64)
    bool farAgrees;    // Far's patch table and Bfr 3.5.0 describe the same surface here
  };
  std::vector<Case> cases;
  cases.push_back({cubeMesh(1), 1.8, true});
  cases.push_back({creasedCube(), 1.7, true});
  cases.push_back({prismMesh(), 1.7, true});
  cases.push_back({coneMesh(7, "cone7"), 1.7, true});
  cases.push_back({torusMesh(12, 8), 1.9, true});
  if (haveCorpus()) {
    for (const char* name : {"catmark_cube", "catmark_pyramid", "catmark_nonquads", "catmark_edgecorner",
                             "catmark_smoothtris1", "catmark_gregory_test4", "catmark_val2_interior"})
      cases.push_back({loadCorpus(name), 1.6, true});
    // Semi-sharp creases of sharpness 4.7 and 6: pre-asymptotic at these rates.
    for (const char* name : {"catmark_cube_creases1", "catmark_torus_creases0", "catmark_car"})
      cases.push_back({loadCorpus(name), 0.3, true});
    // Far and Bfr 3.5.0 disagree near catmark_fan's non-manifold crease vertices (OpenSubdiv
    // fixed their detection in Far and Bfr after 3.5.0: PixarAnimationStudios/OpenSubdiv#1338),
    // and Bfr 3.5.0's surfaces of two faces of catmark_chaikin1 disagree at a shared Chaikin
    // crease vertex (our canonical evaluation still closes it): reported, not asserted.
    cases.push_back({loadCorpus("catmark_fan"), -10, false});
    cases.push_back({loadCorpus("catmark_chaikin1"), -10, false});
  }
  std::string table = "Errors relative to the bounding box diagonal, per uniform rate (order: log2 of the chord error ratio):\n";
  for (const Case& c : cases) {
    const CatmullClarkMesh cc(c.mesh);
    const FarReference ref(c.mesh);
    std::vector<AccuracyRow> rows;
    table += accuracyTable(c.mesh, cc, ref, &rows);
    if (c.farAgrees) {
      for (const AccuracyRow& a : rows) EXPECT_LT(a.vertexError, 2e-6) << c.mesh.name;
    }
    const double last = std::log2(rows[5].chordError / rows[6].chordError);
    EXPECT_GT(last, c.minOrder) << c.mesh.name;
    if (c.minOrder > 1) {
      EXPECT_LT(last, 2.3) << c.mesh.name;
    }
  }
  std::cout << table;
  if (!haveCorpus()) GTEST_SKIP() << "corpus not found at " << corpusDir() << " (procedural cages passed)";
}

TEST(CatmullClark, NeighboursShareEveryBoundaryVertexBitForBit) {
  std::vector<Mesh> meshes = {cubeMesh(1), creasedCube(), prismMesh(), coneMesh(5, "cone5"), coneMesh(40, "fan40")};
  if (haveCorpus())
    for (const std::string& name : corpusNames()) meshes.push_back(loadCorpus(name));
  Displacement waves;
  waves.kind = Displacement::Kind::Waves;
  waves.amplitude = 0.05f;
  waves.frequency = 2;
  Displacement checker;  // discontinuous in uv: a uv seam would open if it read each side's uv
  checker.kind = Displacement::Kind::Texture;
  checker.amplitude = 0.03f;
  checker.frequency = 4;
  std::mt19937 rng(7);
  const Transform far = Transform::translate({148376, 1234, -223423});
  size_t shared = 0, patches = 0;
  for (const Mesh& mesh : meshes) {
    const CatmullClarkMesh cc(mesh);
    patches += cc.patchCount();
    const int maxLog2 = cc.patchCount() > 2000 ? 2 : 4;
    for (const Displacement* d : std::vector<const Displacement*>{nullptr, &waves, &checker}) {
      const std::vector<int> rates = randomCurveRates(cc, rng, maxLog2);
      shared += expectNoCracks(mesh, cc, tessellate(cc, d == &waves ? far : Transform(), rates, d));
    }
  }
  std::cout << "  " << meshes.size() << " meshes, " << patches << " patches; " << shared
            << " boundary vertices checked against their neighbours\n";
  if (!haveCorpus()) GTEST_SKIP() << "corpus not found at " << corpusDir() << " (procedural cages passed)";
}


TEST(CatmullClark, WatertightFromInsideClosedCages) {
  // Closed cages (every edge shared by exactly two faces, no holes), scaled to a diagonal of 4,
  // at the origin and about 1.5e5 away from it (where a float's step is 1/64), at rates that
  // differ between neighbours. Zero misses required.
  // 100k rays per placement on the core shapes, 2k on the others (RAZOR_LONG_TESTS=1: 1M on all).
  std::vector<Mesh> core = {cubeMesh(1), prismMesh()};
  std::vector<Mesh> more = {creasedCube(), coneMesh(5, "cone5"), coneMesh(40, "fan40")};
  if (haveCorpus())
    for (const std::string& name : corpusNames()) {
      Mesh m = loadCorpus(name);
      if (!isClosed(m)) continue;
      (name == "catmark_cube" ? core : more).push_back(std::move(m));
    }
  const size_t coreRays = longTests() ? 1000000 : 100000, moreRays = longTests() ? 1000000 : 2000;
  const Transform farAway = Transform::translate({148376, 1234, -223423}) * Transform::rotate(25, {1, 1, 0});
  // Displaced along the limit normal (object units; the prism is about 2.6 across).
  Displacement waves;
  waves.kind = Displacement::Kind::Waves;
  waves.amplitude = 0.08f;
  waves.frequency = 1.5f;
  struct Job {
    const Mesh* mesh;
    std::string label;
    bool far;
    size_t rays;
    const Displacement* displacement;
    WatertightResult result;
  };
  std::vector<Job> jobs;
  for (const std::vector<Mesh>* list : {&core, &more})
    for (const Mesh& mesh : *list)
      for (bool far : {false, true}) jobs.push_back({&mesh, mesh.name, far, list == &core ? coreRays : moreRays, nullptr, {}});
  for (bool far : {false, true}) jobs.push_back({&core[1], "prism, displaced", far, size_t(longTests() ? 1000000 : 20000), &waves, {}});
  // Shapes in parallel (each on its own; seeds fixed per job, so the counts do not depend on it).
  std::mutex progress;
  tbb::parallel_for(size_t(0), jobs.size(), [&](size_t i) {
    Job& j = jobs[i];
    j.result = shootFromInside(*j.mesh, j.far ? farAway : Transform(), j.rays, uint32_t(1000 + i), j.displacement);
    if (longTests()) {  // the long sweep reports as it goes
      std::lock_guard<std::mutex> lock(progress);
      std::cout << fmt::format("  done: {} {}: {} rays, {} misses, {} doubles\n", j.label, j.far ? "1.5e5" : "origin",
                               j.result.rays, j.result.misses, j.result.doubles) << std::flush;
    }
  });
  size_t totalRays = 0, totalMisses = 0;
  std::string report = fmt::format("  {:<26} {:>9} {:>7} {:>6} {:>7} {:>8} {:>7} {:>8}\n", "shape", "placement", "rates",
                                   "grids", "origins", "rays", "misses", "doubles");
  for (const Job& j : jobs) {
    const WatertightResult& r = j.result;
    report += fmt::format("  {:<26} {:>9} {:>3}-{:<3} {:>6} {:>7} {:>8} {:>7} {:>8}\n", j.label, j.far ? "1.5e5" : "origin",
                          r.minRate, r.maxRate, r.grids, r.origins, r.rays, r.misses, r.doubles);
    if (j.label == "catmark_val2_back2back") continue;  // two sheets back to back: no inside
    EXPECT_GT(r.origins, 0u) << j.label;
    EXPECT_EQ(r.misses, 0u) << j.label << (j.far ? " far from the origin" : "");
    totalRays += r.rays;
    totalMisses += r.misses;
  }
  std::cout << report << "  total: " << totalRays << " rays, " << totalMisses << " misses\n";
  if (!haveCorpus()) GTEST_SKIP() << "corpus not found at " << corpusDir() << " (procedural cages passed)";
}

TEST(CatmullClark, BadInputIsAnErrorNamingTheMesh) {
  auto expectError = [](Mesh m, const std::string& needle) {
    try {
      const CatmullClarkMesh cc(m);
      ADD_FAILURE() << "no error for " << needle;
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(m.name), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(needle), std::string::npos) << e.what();
    }
  };
  Mesh m = cubeMesh(1, "badcrease");
  m.tags.push_back({"crease", {0, 7}, {2.f}, {}, 12});  // a diagonal, not an edge
  expectError(m, "share no edge");
  m = cubeMesh(1, "badvertex");
  m.tags.push_back({"crease", {0, 70}, {2.f}, {}, 3});
  expectError(m, "does not exist");
  m = cubeMesh(1, "badcorner");
  m.tags.push_back({"corner", {8}, {2.f}, {}, 4});
  expectError(m, "does not exist");
  m = cubeMesh(1, "badhole");
  m.tags.push_back({"hole", {6}, {}, {}, 5});
  expectError(m, "does not exist");
  m = cubeMesh(1, "badboundary");
  m.tags.push_back({"interpolateboundary", {7}, {}, {}, 6});
  expectError(m, "interpolateboundary");
  m = cubeMesh(1, "badsharpness");
  m.tags.push_back({"crease", {0, 1, 1, 3}, {1.f, 2.f, 3.f}, {}, 7});
  expectError(m, "sharpness");
  m = cubeMesh(1, "badmethod");
  m.tags.push_back({"creasemethod", {}, {}, {"sideways"}, 8});
  expectError(m, "creasemethod");

  // Topology OpenSubdiv accepts or rejects by itself: never a crash, finite limits where it
  // accepts. An edge of three faces, a face with a repeated vertex, opposite windings, a
  // dangling vertex.
  std::vector<Mesh> odd;
  {
    Mesh t;
    t.restPositions = {{0, 0, 0}, {1, 0, 0}, {0, 1, 0}, {1, 1, 0}, {0, 0, 1}, {1, 0, 1}, {0, 0, -1}, {1, 0, -1}, {5, 5, 5}};
    addFace(t, {0, 1, 3, 2});
    addFace(t, {1, 0, 4, 5});
    addFace(t, {0, 1, 7, 6});  // 0-1 shared by three faces, the last against the second's winding
    odd.push_back(finish(std::move(t), "nonmanifold"));
  }
  {
    Mesh t;
    t.restPositions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    addFace(t, {0, 1, 1, 2});
    addFace(t, {0, 2, 3});
    odd.push_back(finish(std::move(t), "repeated"));
  }
  {
    Mesh t;
    t.restPositions = {{0, 0, 0}, {1, 0, 0}, {1, 1, 0}, {0, 1, 0}};
    addFace(t, {0, 1, 2, 3});
    addFace(t, {3, 2, 1, 0});  // the same quad, the other way round
    odd.push_back(finish(std::move(t), "backtoback"));
  }
  for (const Mesh& mesh : odd) {
    try {
      const CatmullClarkMesh cc(mesh);
      for (int p = 0; p < cc.patchCount(); ++p)
        for (float u : {0.f, 0.3f, 1.f})
          for (float v : {0.f, 0.6f, 1.f}) {
            Vec3f P, N;
            cc.evaluate(p, u, v, &P, &N, nullptr);
            EXPECT_TRUE(isFinite(P)) << mesh.name;
            EXPECT_NEAR(length(N), 1.f, 1e-4f) << mesh.name;
          }
      std::vector<int> rates(cc.curveCount(), 4);
      expectNoCracks(mesh, cc, tessellate(cc, Transform(), rates, nullptr));
    } catch (const Error& e) {
      EXPECT_NE(std::string(e.what()).find(mesh.name), std::string::npos) << e.what();
    }
  }
  const CatmullClarkMesh cube(cubeMesh(1));
  EXPECT_THROW(const_cast<CatmullClarkMesh&>(cube).setPositions({{0, 0, 0}}), Error);
}

TEST(CatmullClark, HolesAndBoundaryOptionsRemovePatches) {
  Mesh m = cubeMesh(1, "holed");
  m.tags.push_back({"hole", {2, 3}, {}, {}, 1});
  const CatmullClarkMesh cc(m);
  EXPECT_EQ(cc.patchCount(), 4);
  EXPECT_EQ(cc.firstPatchOfFace(2), -1);
  // A 3 x 3 quad sheet with boundary "none": only the middle face has a limit surface.
  Mesh sheet;
  for (int j = 0; j < 4; ++j)
    for (int i = 0; i < 4; ++i) sheet.restPositions.push_back({float(i), float(j), 0.1f * (i * j % 3)});
  for (int j = 0; j < 3; ++j)
    for (int i = 0; i < 3; ++i) addFace(sheet, {j * 4 + i, j * 4 + i + 1, j * 4 + i + 5, j * 4 + i + 4});
  sheet.tags.push_back({"interpolateboundary", {0}, {}, {}, 1});
  const CatmullClarkMesh none(finish(sheet, "none"));
  EXPECT_EQ(none.patchCount(), 1);
  sheet.tags.back().ints = {1};
  const CatmullClarkMesh corners(finish(sheet, "edgeandcorner"));
  EXPECT_EQ(corners.patchCount(), 9);
  Vec3f P;
  corners.evaluate(0, 0, 0, &P, nullptr, nullptr);
  EXPECT_LT(distance(P, sheet.restPositions[0]), 1e-5f) << "edge-and-corner interpolates the corner";
  sheet.tags.back().ints = {2};
  const CatmullClarkMesh edges(finish(sheet, "edgeonly"));
  edges.evaluate(0, 0, 0, &P, nullptr, nullptr);
  EXPECT_GT(distance(P, sheet.restPositions[0]), 0.05f) << "edge-only rounds the corner";
}

TEST(CatmullClark, ParallelTessellationAndDeformationKeepNeighboursShared) {
  // Threads share one CatmullClarkMesh; results equal the serial ones bit for bit. Then a frame
  // with a deformed cage: new positions, still crack-free.
  Mesh mesh = prismMesh();
  CatmullClarkMesh cc(mesh);
  std::mt19937 rng(3);
  const std::vector<int> rates = randomCurveRates(cc, rng, 4);
  Displacement waves;
  waves.kind = Displacement::Kind::Waves;
  waves.amplitude = 0.04f;
  waves.frequency = 3;
  const Tessellation serial = tessellate(cc, Transform(), rates, &waves);
  Tessellation parallel = serial;
  std::fill(parallel.store.positions.begin(), parallel.store.positions.end(), Vec3f(0.f));
  std::vector<std::thread> threads;
  for (int k = 0; k < 4; ++k)
    threads.emplace_back([&, k] {
      for (int p = k; p < cc.patchCount(); p += 4)
        for (uint32_t g = parallel.firstGrid[p]; g < parallel.firstGrid[p + 1]; ++g)
          tessellateCatmullClarkGrid(cc, p, Transform(), parallel.rates[p],
                                     subPatchOfGrid(parallel.rates[p], int(g - parallel.firstGrid[p])), &parallel.store,
                                     g, &waves);
    });
  for (std::thread& t : threads) t.join();
  for (size_t i = 0; i < serial.store.positions.size(); ++i)
    ASSERT_EQ(bitsOf(serial.store.positions[i]), bitsOf(parallel.store.positions[i])) << i;

  for (Vec3f& v : mesh.positions) v += Vec3f(0.3f * v.z * v.z, 0, 0.1f * v.x);
  cc.setPositions(mesh.positions);
  const Tessellation moved = tessellate(cc, Transform(), rates, &waves);
  EXPECT_NE(bitsOf(moved.store.positions[0]), bitsOf(serial.store.positions[0]));
  expectNoCracks(mesh, cc, moved);
}

TEST(CatmullClark, UvsAreFaceVaryingAndNormalsFaceOutwards) {
  if (!haveCorpus()) GTEST_SKIP() << "corpus not found at " << corpusDir();
  const Mesh mesh = loadCorpus("catmark_cube");
  const CatmullClarkMesh cc(mesh);
  ASSERT_TRUE(cc.hasUvs());
  for (int p = 0; p < cc.patchCount(); ++p) {
    Vec3f P, N;
    Vec2f uv;
    cc.evaluate(p, 0.5f, 0.5f, &P, &N, &uv);
    EXPECT_GT(dot(N, P), 0.f) << "outward normal, patch " << p;
    EXPECT_GE(uv.x, 0.f);
    EXPECT_LE(uv.x, 1.f);
    // The cube's uv layout is a cross of squares 0.25 wide (x from 0.125, y from 0): a face centre
    // maps to a square centre.
    EXPECT_NEAR(std::fmod(uv.x + 0.125f, 0.25f), 0.125f, 0.02f) << p;
    EXPECT_NEAR(std::fmod(uv.y, 0.25f), 0.125f, 0.02f) << p;
  }
}

TEST(CatmullClark, EvaluationThroughput) {
  // One core: tessellate every patch of a cage into 8 x 8 grids (81 vertices each, BVH included),
  // evaluate() interior points one by one, and a frame's setPositions.
  std::vector<Mesh> meshes = {torusMesh(48, 32)};
  if (haveCorpus()) meshes.push_back(loadCorpus("catmark_car"));
  for (Mesh& mesh : meshes) {
    CatmullClarkMesh cc(mesh);
    std::vector<int> rates(cc.curveCount(), 8);
    for (int c = 0; c < cc.curveCount(); ++c)
      if (cc.curveNeedsEvenRate(c)) rates[c] = 16;
    using Clock = std::chrono::steady_clock;
    double tessSeconds = 1e30, evalSeconds = 1e30, frameSeconds = 1e30;
    size_t vertices = 0, evals = 0;
    Vec3f acc(0.f);
    for (int repeat = 0; repeat < 3; ++repeat) {  // best of three: the machine may be shared
      auto t0 = Clock::now();
      const Tessellation t = tessellate(cc, Transform::rotate(30, {1, 2, 3}), rates, nullptr);
      tessSeconds = std::min(tessSeconds, std::chrono::duration<double>(Clock::now() - t0).count());
      vertices = t.store.positions.size();
      t0 = Clock::now();
      evals = 0;
      for (int p = 0; p < cc.patchCount(); ++p)
        for (int j = 1; j < 8; ++j)
          for (int i = 1; i < 8; ++i, ++evals) {
            Vec3f P, N;
            Vec2f uv;
            cc.evaluate(p, i / 8.f, j / 8.f, &P, &N, &uv);
            acc += P;
          }
      evalSeconds = std::min(evalSeconds, std::chrono::duration<double>(Clock::now() - t0).count());
      std::vector<Vec3f> moved = mesh.positions;
      for (Vec3f& v : moved) v.y += 0.01f * (repeat + 1) * v.x;
      t0 = Clock::now();
      cc.setPositions(moved);
      frameSeconds = std::min(frameSeconds, std::chrono::duration<double>(Clock::now() - t0).count());
    }
    int regular = 0;
    for (int f = 0; f < cc.faceCount(); ++f) regular += cc.isRegularFace(f);
    std::cout << fmt::format("  {}: {} faces ({} regular), {} patches; tessellation {:.2f} M vertices/s ({} "
                             "vertices in {:.1f} ms); evaluate() {:.2f} M points/s; setPositions {:.2f} ms{}\n",
                             mesh.name, cc.faceCount(), regular, cc.patchCount(), vertices / tessSeconds * 1e-6,
                             vertices, tessSeconds * 1e3, evals / evalSeconds * 1e-6, frameSeconds * 1e3,
                             std::isfinite(acc.x) ? "" : " (!)");
  }
}

}  // namespace razor
