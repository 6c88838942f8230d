#include "razor/geometry/catmull_clark.h"

#include <algorithm>
#include <array>
#include <bit>
#include <cmath>
#include <cstring>
#include <set>
#include <utility>

#include <opensubdiv/bfr/refinerSurfaceFactory.h>
#include <opensubdiv/bfr/surface.h>
#include <opensubdiv/far/error.h>
#include <opensubdiv/far/patchMap.h>
#include <opensubdiv/far/patchTable.h>
#include <opensubdiv/far/patchTableFactory.h>
#include <opensubdiv/far/primvarRefiner.h>
#include <opensubdiv/far/ptexIndices.h>
#include <opensubdiv/far/topologyDescriptor.h>
#include <opensubdiv/far/topologyRefinerFactory.h>
#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include "razor/core/error.h"

namespace razor {

namespace Far = OpenSubdiv::Far;
namespace Bfr = OpenSubdiv::Bfr;
namespace Sdc = OpenSubdiv::Sdc;

static_assert(sizeof(Vec3f) == 3 * sizeof(float) && sizeof(Vec2f) == 2 * sizeof(float));

struct CatmullClarkMesh::FaceData {
  Bfr::Surface<float> surface;
  Bfr::Surface<float> uvSurface;  // valid when the mesh has uvs
  Bfr::Parameterization param;
  int size = 0;
  int firstPatch = -1;
  int firstSpoke = -1;  // curve index of spoke 0 (n-gons)
  bool far = false;     // evaluated through the Far fallback (see FarFallback)
  int bezier = -1;      // regular faces: the first of their 16 points in bezier_
  std::vector<int> farPoints;  // the fallback's points that this face's patches use
  uint32_t pointOffset = 0;    // into patchPoints_, in points
  uint32_t uvPointOffset = 0;  // into uvPatchPoints_, in points
};

struct CatmullClarkMesh::CurveData {
  int v0 = -1, v1 = -1;       // a cage edge's end vertices (its direction)
  int ownerFace = -1;         // the face that evaluates the curve's interior points
  int ownerEdge = -1;         // the owner's local edge (cage edge) or spoke index
  bool ownerReversed = false; // the owner's face edge runs from v1 to v0
  bool even = false;
  bool spoke = false;
};

// OpenSubdiv 3.5.0's Bfr reads uninitialised memory (and may crash) building the surface of a
// face whose neighbourhood overlaps itself around an interior valence-2 vertex when the mesh has
// sharp features (fixed after 3.5.0: PixarAnimationStudios/OpenSubdiv#1301; catmark_val2_interior
// triggers it). Those faces are evaluated instead through Far's own feature-adaptive patch table,
// built for them alone, with Bfr's defaults (sharp features isolated to level 6, smooth ones to
// 2, Gregory end caps), which agree with Bfr to rounding elsewhere. Their uvs are interpolated
// linearly over the (sub-)face, which is exact for the default face-varying option (linear
// everywhere) and an approximation for the others.
struct CatmullClarkMesh::FarFallback {
  struct Point {
    float p[3];
    void Clear(void* = nullptr) { p[0] = p[1] = p[2] = 0; }
    void AddWithWeight(const Point& s, float w) {
      p[0] += w * s.p[0];
      p[1] += w * s.p[1];
      p[2] += w * s.p[2];
    }
  };
  std::unique_ptr<Far::TopologyRefiner> refiner;
  std::unique_ptr<Far::PatchTable> table;
  std::unique_ptr<Far::PatchMap> map;
  std::unique_ptr<Far::PtexIndices> ptex;
  std::vector<Point> points;  // the cage, its refinement and the table's local points
};

struct CatmullClarkMesh::Factory {
  explicit Factory(const Far::TopologyRefiner& refiner, const Bfr::SurfaceFactory::Options& options)
      : factory(refiner, options) {}
  Bfr::RefinerSurfaceFactory<> factory;
};

namespace {

// Far reports errors and warnings through process-wide callbacks; while a mesh is being built on
// this thread they are collected, to go into the exception.
thread_local std::vector<std::string>* tlsFarMessages = nullptr;

void farError(Far::ErrorType, const char* message) {
  if (tlsFarMessages) tlsFarMessages->emplace_back(message);
  else fmt::print(stderr, "OpenSubdiv: {}\n", message);
}
void farWarning(const char* message) {
  if (tlsFarMessages) tlsFarMessages->emplace_back(message);
}

struct FarMessageScope {
  std::vector<std::string> messages;
  std::vector<std::string>* previous;
  FarMessageScope() : previous(tlsFarMessages) {
    static const bool installed = [] {
      Far::SetErrorCallback(farError);
      Far::SetWarningCallback(farWarning);
      return true;
    }();
    (void)installed;
    tlsFarMessages = &messages;
  }
  ~FarMessageScope() { tlsFarMessages = previous; }
  std::string joined() const {
    std::string s;
    for (const std::string& m : messages) s += (s.empty() ? "" : "; ") + m;
    return s;
  }
};

std::string meshLabel(const Mesh& mesh) {
  return mesh.sourceFile.empty() ? fmt::format("mesh '{}'", mesh.name)
                                 : fmt::format("mesh '{}' ({})", mesh.name, mesh.sourceFile);
}

std::pair<int, int> edgeKey(int a, int b) { return a < b ? std::pair{a, b} : std::pair{b, a}; }

Sdc::Options sdcOptionsFromTags(const Mesh& mesh) {
  // As OpenSubdiv's own OBJ shapes read them (regression/common/far_utils.h): edge-only
  // boundaries unless told otherwise; interpolateboundary 0 none, 1 edge and corner, 2 edge only.
  Sdc::Options o;
  o.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY);
  o.SetCreasingMethod(Sdc::Options::CREASE_UNIFORM);
  o.SetTriangleSubdivision(Sdc::Options::TRI_SUB_CATMARK);
  const std::string label = meshLabel(mesh);
  for (const MeshTag& t : mesh.tags) {
    auto bad = [&](const char* expected) {
      throw Error("{}: tag '{}' (line {}) needs {}", label, t.name, t.line, expected);
    };
    if (t.name == "interpolateboundary") {
      if (t.ints.size() != 1) bad("one int: 0 (none), 1 (edge and corner) or 2 (edge only)");
      switch (t.ints[0]) {
        case 0: o.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_NONE); break;
        case 1: o.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_AND_CORNER); break;
        case 2: o.SetVtxBoundaryInterpolation(Sdc::Options::VTX_BOUNDARY_EDGE_ONLY); break;
        default: bad("one int: 0 (none), 1 (edge and corner) or 2 (edge only)");
      }
    } else if (t.name == "facevaryinginterpolateboundary") {
      if (t.ints.size() != 1 || t.ints[0] < 0 || t.ints[0] > 5) bad("one int from 0 to 5");
      static constexpr Sdc::Options::FVarLinearInterpolation kFVar[6] = {
          Sdc::Options::FVAR_LINEAR_NONE,          Sdc::Options::FVAR_LINEAR_CORNERS_ONLY,
          Sdc::Options::FVAR_LINEAR_CORNERS_PLUS1, Sdc::Options::FVAR_LINEAR_CORNERS_PLUS2,
          Sdc::Options::FVAR_LINEAR_BOUNDARIES,    Sdc::Options::FVAR_LINEAR_ALL};
      o.SetFVarLinearInterpolation(kFVar[t.ints[0]]);
    } else if (t.name == "creasemethod") {
      if (t.strings.size() != 1) bad("one string: normal or chaikin");
      if (t.strings[0] == "normal") o.SetCreasingMethod(Sdc::Options::CREASE_UNIFORM);
      else if (t.strings[0] == "chaikin") o.SetCreasingMethod(Sdc::Options::CREASE_CHAIKIN);
      else bad("one string: normal or chaikin");
    } else if (t.name == "smoothtriangles") {
      if (t.strings.size() != 1) bad("one string: catmark or smooth");
      if (t.strings[0] == "catmark") o.SetTriangleSubdivision(Sdc::Options::TRI_SUB_CATMARK);
      else if (t.strings[0] == "smooth") o.SetTriangleSubdivision(Sdc::Options::TRI_SUB_SMOOTH);
      else bad("one string: catmark or smooth");
    }
  }
  return o;
}

// Quad corners in Bfr's parameterisation of a quad (counter-clockwise from (0,0)).
constexpr float kQuadCorner[4][2] = {{0, 0}, {1, 0}, {1, 1}, {0, 1}};


// The faces next to an interior valence-2 vertex (the faces around it and every face that shares
// a vertex with one of those), when the mesh has sharp features: see FarFallback.
std::vector<int> facesBfrCannotBuild(const Far::TopologyRefiner& refiner, bool sharpFeatures) {
  std::vector<int> faces;
  if (!sharpFeatures) return faces;
  const Far::TopologyLevel& level = refiner.GetLevel(0);
  std::vector<char> mark(level.GetNumFaces(), 0);
  for (int v = 0; v < level.GetNumVertices(); ++v) {
    if (level.GetVertexEdges(v).size() != 2 || level.IsVertexBoundary(v) || level.IsVertexNonManifold(v)) continue;
    for (int f : level.GetVertexFaces(v))
      for (int w : level.GetFaceVertices(f))
        for (int g : level.GetVertexFaces(w)) mark[g] = 1;
  }
  for (int f = 0; f < level.GetNumFaces(); ++f)
    if (mark[f]) faces.push_back(f);
  return faces;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Construction

CatmullClarkMesh::~CatmullClarkMesh() = default;

CatmullClarkMesh::CatmullClarkMesh(const Mesh& mesh) : name_(mesh.name) {
  const std::string label = meshLabel(mesh);
  vertexCount_ = int(mesh.restPositions.size());
  const int faceCount = int(mesh.faceVertexCounts.size());
  if (vertexCount_ == 0 || faceCount == 0) throw Error("{}: a Catmull-Clark mesh needs vertices and faces", label);
  // The cage itself (Mesh::finalize checks it; a mesh built by hand may not have been).
  {
    size_t offset = 0;
    for (int f = 0; f < faceCount; ++f) {
      const int n = mesh.faceVertexCounts[f];
      if (n < 3 || offset + n > mesh.faceVertexIndices.size())
        throw Error("{}: face {} has {} vertices or runs past the index list", label, f, n);
      for (int k = 0; k < n; ++k) {
        const int v = mesh.faceVertexIndices[offset + k];
        if (v < 0 || v >= vertexCount_) throw Error("{}: face {} uses vertex {} of {}", label, f, v, vertexCount_);
      }
      offset += n;
    }
    if (offset != mesh.faceVertexIndices.size())
      throw Error("{}: {} face-vertex indices but the faces use {}", label, mesh.faceVertexIndices.size(), offset);
  }
  hasUvs_ = !mesh.faceUvIndices.empty();
  if (hasUvs_) {
    if (mesh.faceUvIndices.size() != mesh.faceVertexIndices.size())
      throw Error("{}: {} texture indices for {} face vertices", label, mesh.faceUvIndices.size(),
                  mesh.faceVertexIndices.size());
    for (int i : mesh.faceUvIndices)
      if (i < 0 || i >= int(mesh.uvs.size()))
        throw Error("{}: texture coordinate {} of {} is out of range", label, i, mesh.uvs.size());
  }

  // Tags: checked here (Far reports a missing crease edge and goes on, and does not check holes).
  std::set<std::pair<int, int>> edges;
  {
    size_t offset = 0;
    for (int f = 0; f < faceCount; ++f) {
      const int n = mesh.faceVertexCounts[f];
      for (int k = 0; k < n; ++k)
        edges.insert(edgeKey(mesh.faceVertexIndices[offset + k], mesh.faceVertexIndices[offset + (k + 1) % n]));
      offset += n;
    }
  }
  std::vector<int> creasePairs, corners, holes;
  std::vector<float> creaseWeights, cornerWeights;
  for (const MeshTag& t : mesh.tags) {
    auto sharpness = [&](size_t i, size_t count) {
      if (t.floats.size() != 1 && t.floats.size() != count)
        throw Error("{}: tag '{}' (line {}) needs one sharpness or one per item, has {}", label, t.name,
                    t.line, t.floats.size());
      const float s = t.floats.size() == 1 ? t.floats[0] : t.floats[i];
      if (!std::isfinite(s)) throw Error("{}: tag '{}' (line {}): sharpness {} is not finite", label, t.name, t.line, s);
      return std::max(0.f, s);
    };
    if (t.name == "crease") {
      if (t.ints.size() < 2 || t.ints.size() % 2)
        throw Error("{}: tag 'crease' (line {}) needs pairs of vertex indices", label, t.line);
      for (size_t k = 0; k + 1 < t.ints.size(); k += 2) {
        const int a = t.ints[k], b = t.ints[k + 1];
        if (a < 0 || a >= vertexCount_ || b < 0 || b >= vertexCount_)
          throw Error("{}: tag 'crease' (line {}): vertex {} or {} does not exist ({} vertices)", label,
                      t.line, a, b, vertexCount_);
        if (!edges.count(edgeKey(a, b)))
          throw Error("{}: tag 'crease' (line {}): vertices {} and {} share no edge", label, t.line, a, b);
        creasePairs.push_back(a);
        creasePairs.push_back(b);
        creaseWeights.push_back(sharpness(k / 2, t.ints.size() / 2));
      }
    } else if (t.name == "corner") {
      if (t.ints.empty()) throw Error("{}: tag 'corner' (line {}) names no vertex", label, t.line);
      for (size_t k = 0; k < t.ints.size(); ++k) {
        if (t.ints[k] < 0 || t.ints[k] >= vertexCount_)
          throw Error("{}: tag 'corner' (line {}): vertex {} does not exist ({} vertices)", label, t.line,
                      t.ints[k], vertexCount_);
        corners.push_back(t.ints[k]);
        cornerWeights.push_back(sharpness(k, t.ints.size()));
      }
    } else if (t.name == "hole") {
      for (int f : t.ints) {
        if (f < 0 || f >= faceCount)
          throw Error("{}: tag 'hole' (line {}): face {} does not exist ({} faces)", label, t.line, f, faceCount);
        holes.push_back(f);
      }
    }
  }
  const Sdc::Options sdc = sdcOptionsFromTags(mesh);

  Far::TopologyDescriptor desc;
  desc.numVertices = vertexCount_;
  desc.numFaces = faceCount;
  desc.numVertsPerFace = mesh.faceVertexCounts.data();
  desc.vertIndicesPerFace = mesh.faceVertexIndices.data();
  desc.numCreases = int(creaseWeights.size());
  desc.creaseVertexIndexPairs = creasePairs.data();
  desc.creaseWeights = creaseWeights.data();
  desc.numCorners = int(corners.size());
  desc.cornerVertexIndices = corners.data();
  desc.cornerWeights = cornerWeights.data();
  desc.numHoles = int(holes.size());
  desc.holeIndices = holes.data();
  Far::TopologyDescriptor::FVarChannel uvChannel;
  if (hasUvs_) {
    uvChannel.numValues = int(mesh.uvs.size());
    uvChannel.valueIndices = mesh.faceUvIndices.data();
    desc.numFVarChannels = 1;
    desc.fvarChannels = &uvChannel;
  }
  {
    FarMessageScope scope;
    using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
    refiner_.reset(Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, sdc)));
    if (!refiner_)
      throw Error("{}: OpenSubdiv rejects the topology: {}", label,
                  scope.messages.empty() ? std::string("no reason given") : scope.joined());
  }

  const std::vector<int> risky = facesBfrCannotBuild(*refiner_, !creaseWeights.empty() || !cornerWeights.empty());
  if (!risky.empty()) {
    FarMessageScope scope;
    using Factory = Far::TopologyRefinerFactory<Far::TopologyDescriptor>;
    fallback_ = std::make_unique<FarFallback>();
    fallback_->refiner.reset(Factory::Create(desc, Factory::Options(Sdc::SCHEME_CATMARK, sdc)));
    if (!fallback_->refiner) throw Error("{}: OpenSubdiv rejects the topology: {}", label, scope.joined());
    Far::PatchTableFactory::Options po(6);
    po.SetEndCapType(Far::PatchTableFactory::Options::ENDCAP_GREGORY_BASIS);
    po.useInfSharpPatch = true;
    po.generateLegacySharpCornerPatches = false;
    Far::TopologyRefiner::AdaptiveOptions ao = po.GetRefineAdaptiveOptions();
    ao.SetSecondaryLevel(2);
    const Far::ConstIndexArray selected(risky.data(), int(risky.size()));
    fallback_->refiner->RefineAdaptive(ao, selected);
    fallback_->table.reset(Far::PatchTableFactory::Create(*fallback_->refiner, po, selected));
    fallback_->map = std::make_unique<Far::PatchMap>(*fallback_->table);
    fallback_->ptex = std::make_unique<Far::PtexIndices>(*fallback_->refiner);
    fallback_->points.resize(fallback_->refiner->GetNumVerticesTotal() + fallback_->table->GetNumLocalPoints());
  }

  Bfr::SurfaceFactory::Options factoryOptions;
  if (hasUvs_) factoryOptions.SetDefaultFVarID(0);
  factory_ = std::make_unique<Factory>(*refiner_, factoryOptions);
  const Bfr::RefinerSurfaceFactory<>& factory = factory_->factory;

  faces_.resize(faceCount);
  for (int f : risky) faces_[f].far = true;
  if (fallback_) {
    // Which of the fallback's points each face's patches use (for its bounds).
    const Far::PatchTable& table = *fallback_->table;
    std::vector<int> ptexToFace(fallback_->ptex->GetNumFaces());
    for (int f = 0; f < faceCount; ++f) {
      const int n = mesh.faceVertexCounts[f] == 4 ? 1 : mesh.faceVertexCounts[f];
      for (int k = 0; k < n; ++k) ptexToFace[fallback_->ptex->GetFaceId(f) + k] = f;
    }
    for (int a = 0; a < table.GetNumPatchArrays(); ++a)
      for (int i = 0; i < table.GetNumPatches(a); ++i) {
        const int f = ptexToFace[table.GetPatchParam(a, i).GetFaceId()];
        const auto cvs = table.GetPatchVertices(a, i);
        faces_[f].farPoints.insert(faces_[f].farPoints.end(), cvs.begin(), cvs.end());
      }
    for (int f : risky) {
      std::vector<int>& pts = faces_[f].farPoints;
      std::sort(pts.begin(), pts.end());
      pts.erase(std::unique(pts.begin(), pts.end()), pts.end());
    }
  }
  uint32_t points = 0, uvPoints = 0;
  for (int f = 0; f < faceCount; ++f) {
    FaceData& fd = faces_[f];
    fd.size = mesh.faceVertexCounts[f];
    if (!factory.FaceHasLimitSurface(f)) continue;
    if (fd.far) {
      if (fd.farPoints.empty()) continue;  // no patch: no limit surface
      fd.param = Bfr::Parameterization(Sdc::SCHEME_CATMARK, fd.size);
      fd.firstPatch = int(patches_.size());
      const int n = fd.param.GetType() == Bfr::Parameterization::QUAD ? 1 : fd.size;
      for (int k = 0; k < n; ++k) patches_.push_back({f, n == 1 ? -1 : k, {}});
      continue;
    }
    bool ok;
    if (hasUvs_) {
      const Bfr::SurfaceFactory::FVarID id = 0;
      ok = factory.InitSurfaces(f, &fd.surface, &fd.uvSurface, &id, 1);
    } else {
      ok = factory.InitVertexSurface(f, &fd.surface);
    }
    if (!ok || !fd.surface.IsValid()) continue;  // no limit surface here: no patches
    fd.param = fd.surface.GetParameterization();
    fd.pointOffset = points;
    points += uint32_t(fd.surface.GetNumPatchPoints());
    if (hasUvs_) {
      fd.uvPointOffset = uvPoints;
      uvPoints += uint32_t(fd.uvSurface.GetNumPatchPoints());
    }
    fd.firstPatch = int(patches_.size());
    const int n = fd.param.GetType() == Bfr::Parameterization::QUAD ? 1 : fd.size;
    for (int k = 0; k < n; ++k) {
      CatmullClarkPatchInfo p;
      p.face = f;
      p.subFace = n == 1 ? -1 : k;
      patches_.push_back(p);
    }
  }
  patchPoints_.resize(size_t(points) * 3);
  {
    int regular = 0;
    for (FaceData& fd : faces_)
      if (fd.firstPatch >= 0 && !fd.far && fd.surface.IsRegular() && fd.size == 4) fd.bezier = 16 * regular++;
    bezier_.resize(size_t(regular) * 16);
  }
  if (hasUvs_) {
    uvPatchPoints_.resize(size_t(uvPoints) * 2);
    const float* uv = reinterpret_cast<const float*>(mesh.uvs.data());
    for (const FaceData& fd : faces_)
      if (fd.firstPatch >= 0 && !fd.far)
        fd.uvSurface.PreparePatchPoints(uv, 2, &uvPatchPoints_[size_t(fd.uvPointOffset) * 2], 2);
  }
  if (hasUvs_ && fallback_) {
    uvs_ = mesh.uvs;
    faceUvIndices_ = mesh.faceUvIndices;
    faceStart_.assign(faceCount + 1, 0);
    for (int f = 0; f < faceCount; ++f) faceStart_[f + 1] = faceStart_[f] + mesh.faceVertexCounts[f];
  }
  buildCurves();
  faceBounds_.resize(faceCount);
  setPositions(mesh.positions.empty() ? mesh.restPositions : mesh.positions);
}

void CatmullClarkMesh::buildCurves() {
  const Far::TopologyLevel& level = refiner_->GetLevel(0);
  cageEdgeCount_ = level.GetNumEdges();
  curves_.assign(cageEdgeCount_, CurveData{});
  for (int e = 0; e < cageEdgeCount_; ++e) {
    CurveData& c = curves_[e];
    const auto ev = level.GetEdgeVertices(e);
    c.v0 = ev[0];
    c.v1 = ev[1];
    const auto ef = level.GetEdgeFaces(e);
    const auto el = level.GetEdgeFaceLocalIndices(e);
    for (int i = 0; i < ef.size(); ++i) {
      const FaceData& fd = faces_[ef[i]];
      if (fd.size != 4) c.even = true;
      if (c.ownerFace < 0 && fd.firstPatch >= 0) {
        c.ownerFace = ef[i];
        c.ownerEdge = el[i];
        c.ownerReversed = level.GetFaceVertices(ef[i])[el[i]] != c.v0;
      }
    }
  }
  for (int f = 0; f < int(faces_.size()); ++f) {
    FaceData& fd = faces_[f];
    if (fd.firstPatch < 0 || fd.param.GetType() == Bfr::Parameterization::QUAD) continue;
    fd.firstSpoke = int(curves_.size());
    for (int j = 0; j < fd.size; ++j) {
      CurveData c;
      c.spoke = true;
      c.ownerFace = f;
      c.ownerEdge = j;
      curves_.push_back(c);
    }
  }
  vertexOwners_.assign(vertexCount_, VertexOwner{});
  for (int v = 0; v < vertexCount_; ++v) {
    const auto vf = level.GetVertexFaces(v);
    const auto vl = level.GetVertexFaceLocalIndices(v);
    for (int i = 0; i < vf.size(); ++i)
      if (faces_[vf[i]].firstPatch >= 0) {
        vertexOwners_[v] = {vf[i], vl[i]};
        break;
      }
  }

  // Each patch edge on its curve.
  for (CatmullClarkPatchInfo& p : patches_) {
    const FaceData& fd = faces_[p.face];
    const auto fe = level.GetFaceEdges(p.face);
    const auto fv = level.GetFaceVertices(p.face);
    // Whether face edge le runs against its cage edge's direction.
    auto faceEdgeReversed = [&](int le) { return fv[le] != curves_[fe[le]].v0; };
    if (p.subFace < 0) {
      for (int e = 0; e < 4; ++e) {
        // Patch edges 0, 1 run like face edges 0, 1; edges 2, 3 (top, left) against 2, 3.
        const bool against = e >= 2;
        CatmullClarkEdge& pe = p.edge[e];
        pe.curve = fe[e];
        pe.half = false;
        pe.reversed = faceEdgeReversed(e) != against;
        pe.start = pe.reversed ? 2 : 0;
      }
    } else {
      const int k = p.subFace, n = fd.size, prev = (k + n - 1) % n;
      // Bottom: face vertex k to the midpoint of face edge k (its first half, forwards).
      CatmullClarkEdge& b = p.edge[0];
      b.curve = fe[k];
      b.half = true;
      b.reversed = faceEdgeReversed(k);
      b.start = b.reversed ? 2 : 0;
      // Left: face vertex k to the midpoint of face edge k-1 (its second half, backwards).
      CatmullClarkEdge& l = p.edge[3];
      l.curve = fe[prev];
      l.half = true;
      l.reversed = !faceEdgeReversed(prev);
      l.start = l.reversed ? 2 : 0;
      // Right: spoke k; top: spoke k-1; both from the edge midpoint to the centre.
      p.edge[1] = {fd.firstSpoke + k, false, false, 0};
      p.edge[2] = {fd.firstSpoke + prev, false, false, 0};
    }
  }
}

void CatmullClarkMesh::setPositions(const std::vector<Vec3f>& positions) {
  if (int(positions.size()) != vertexCount_)
    throw Error("mesh '{}': {} positions for a cage of {} vertices", name_, positions.size(), vertexCount_);
  const float* mesh = reinterpret_cast<const float*>(positions.data());
  if (fallback_) {
    FarFallback& fb = *fallback_;
    std::memcpy(fb.points.data(), positions.data(), positions.size() * sizeof(Vec3f));
    Far::PrimvarRefiner primvar(*fb.refiner);
    FarFallback::Point* src = fb.points.data();
    for (int level = 1; level <= fb.refiner->GetMaxLevel(); ++level) {
      FarFallback::Point* dst = src + fb.refiner->GetLevel(level - 1).GetNumVertices();
      primvar.Interpolate(level, src, dst);
      src = dst;
    }
    const int refined = fb.refiner->GetNumVerticesTotal();
    if (fb.table->GetNumLocalPoints() > 0)
      fb.table->GetLocalPointStencilTable<float>()->UpdateValues(fb.points.data(), fb.points.data() + refined);
  }
  tbb::parallel_for(tbb::blocked_range<size_t>(0, faces_.size(), 64), [&](const tbb::blocked_range<size_t>& r) {
    for (size_t f = r.begin(); f != r.end(); ++f) {
      const FaceData& fd = faces_[f];
      if (fd.firstPatch < 0) continue;
      if (fd.far) {
        faceBounds_[f] = hullBounds(int(f), Transform());
        continue;
      }
      float* pts = &patchPoints_[size_t(fd.pointOffset) * 3];
      fd.surface.PreparePatchPoints(mesh, 3, pts, 3);
      if (fd.bezier >= 0) {
        // A regular face is one bicubic: sample it at the 4 x 4 points (a/3, b/3) and convert
        // the samples to Bezier points (exact for a cubic), for a cheap, separable evaluation.
        double f[4][4][3];
        for (int b = 0; b < 4; ++b)
          for (int a = 0; a < 4; ++a) {
            const float st[2] = {a / 3.f, b / 3.f};
            float q[3];
            fd.surface.Evaluate(st, pts, 3, q);
            for (int c = 0; c < 3; ++c) f[b][a][c] = q[c];
          }
        auto toBezier = [](const double x[4], double out[4]) {
          out[0] = x[0];
          out[1] = (-5 * x[0] + 18 * x[1] - 9 * x[2] + 2 * x[3]) / 6;
          out[2] = (2 * x[0] - 9 * x[1] + 18 * x[2] - 5 * x[3]) / 6;
          out[3] = x[3];
        };
        double rows[4][4][3];
        for (int b = 0; b < 4; ++b)
          for (int c = 0; c < 3; ++c) {
            const double x[4] = {f[b][0][c], f[b][1][c], f[b][2][c], f[b][3][c]};
            double y[4];
            toBezier(x, y);
            for (int a = 0; a < 4; ++a) rows[b][a][c] = y[a];
          }
        Vec3f* out = &bezier_[size_t(fd.bezier)];
        for (int a = 0; a < 4; ++a)
          for (int c = 0; c < 3; ++c) {
            const double x[4] = {rows[0][a][c], rows[1][a][c], rows[2][a][c], rows[3][a][c]};
            double y[4];
            toBezier(x, y);
            for (int b = 0; b < 4; ++b) out[b * 4 + a][c] = float(y[b]);
          }
      }
      faceBounds_[f] = hullBounds(int(f), Transform());
    }
  });
}

// ---------------------------------------------------------------------------------------------
// Queries

int CatmullClarkMesh::faceCount() const { return int(faces_.size()); }
int CatmullClarkMesh::curveCount() const { return int(curves_.size()); }
int CatmullClarkMesh::firstPatchOfFace(int face) const { return faces_[face].firstPatch; }
bool CatmullClarkMesh::curveNeedsEvenRate(int curve) const { return curves_[curve].even; }
bool CatmullClarkMesh::isRegularFace(int face) const {
  return faces_[face].firstPatch >= 0 && !faces_[face].far && faces_[face].surface.IsRegular();
}
bool CatmullClarkMesh::usesFarFallback(int face) const { return faces_[face].far; }

CatmullClarkOwner CatmullClarkMesh::curveOwner(int curve) const {
  return {curves_[curve].ownerFace, curves_[curve].ownerEdge};
}

Bounds3f CatmullClarkMesh::patchBounds(int patch) const { return faceBounds_[patches_[patch].face]; }

Bounds3f CatmullClarkMesh::patchBounds(int patch, const Transform& toWorld) const {
  return hullBounds(patches_[patch].face, toWorld);
}

template <typename Visit>
void CatmullClarkMesh::forEachHullPoint(int face, Visit&& visit) const {
  const FaceData& fd = faces_[face];
  if (fd.far) {
    for (int i : fd.farPoints) visit(Vec3f(fallback_->points[i].p[0], fallback_->points[i].p[1], fallback_->points[i].p[2]));
  } else if (fd.bezier >= 0) {
    // A regular face's bicubic lies in the hull of its 16 Bezier points, which hug the face
    // far closer than the 16 B-spline points spread over its neighbours.
    for (int i = 0; i < 16; ++i) visit(bezier_[size_t(fd.bezier) + i]);
  } else {
    const float* pts = &patchPoints_[size_t(fd.pointOffset) * 3];
    for (int i = 0, n = fd.surface.GetNumPatchPoints(); i < n; ++i) visit(Vec3f(pts[3 * i], pts[3 * i + 1], pts[3 * i + 2]));
  }
}

Bounds3f CatmullClarkMesh::hullBounds(int face, const Transform& toSpace) const {
  Bounds3f b;
  forEachHullPoint(face, [&](Vec3f p) { b.extend(toSpace.point(p)); });
  if (b.empty()) return b;
  // Rounding: relative to the coordinates (conservative()) and to the box's size, because a
  // boundary vertex is evaluated from its curve's owner face, in another basis, and may differ
  // from this face's own evaluation by a few ulps of the surface's size.
  const Bounds3f c = b.conservative();
  const Vec3f pad(1e-5f * maxComponent(b.upper - b.lower));
  return {c.lower - pad, c.upper + pad};
}

// ---------------------------------------------------------------------------------------------
// Evaluation

void CatmullClarkMesh::farPoint(int face, const float st[2], Vec3f* P, Vec3f* N, Vec2f* uv) const {
  const FaceData& fd = faces_[face];
  const FarFallback& fb = *fallback_;
  float q[2] = {st[0], st[1]};
  int sub = 0;
  if (fd.param.HasSubFaces()) sub = fd.param.ConvertCoordToNormalizedSubFace(st, q);
  q[0] = std::clamp(q[0], 0.f, 1.f);
  q[1] = std::clamp(q[1], 0.f, 1.f);
  const Far::PatchMap::Handle* h = fb.map->FindPatch(fb.ptex->GetFaceId(face) + sub, q[0], q[1]);
  Vec3f p(0.f), du(0.f), dv(0.f);
  if (h) {
    float w[20], wu[20], wv[20];
    fb.table->EvaluateBasis(*h, q[0], q[1], w, wu, wv);
    const auto cvs = fb.table->GetPatchVertices(*h);
    for (int i = 0; i < cvs.size(); ++i) {
      const Vec3f c(fb.points[cvs[i]].p[0], fb.points[cvs[i]].p[1], fb.points[cvs[i]].p[2]);
      p += c * w[i];
      du += c * wu[i];
      dv += c * wv[i];
    }
  }
  if (P) *P = p;
  if (N) {
    Vec3f n = cross(du, dv);
    float len = length(n);
    if (!(len > 1e-6f * std::max(dot(du, du), dot(dv, dv))) && h) {
      // Degenerate here: the normal from just inside, towards the sub-face's centre.
      const float q2[2] = {q[0] + (0.5f - q[0]) * 1e-3f, q[1] + (0.5f - q[1]) * 1e-3f};
      float w[20], wu[20], wv[20];
      const Far::PatchMap::Handle* h2 = fb.map->FindPatch(fb.ptex->GetFaceId(face) + sub, q2[0], q2[1]);
      if (h2) {
        fb.table->EvaluateBasis(*h2, q2[0], q2[1], w, wu, wv);
        const auto cvs = fb.table->GetPatchVertices(*h2);
        du = dv = Vec3f(0.f);
        for (int i = 0; i < cvs.size(); ++i) {
          const Vec3f c(fb.points[cvs[i]].p[0], fb.points[cvs[i]].p[1], fb.points[cvs[i]].p[2]);
          du += c * wu[i];
          dv += c * wv[i];
        }
        n = cross(du, dv);
        len = length(n);
      }
    }
    *N = len > 0 && std::isfinite(len) ? n / len : Vec3f(0, 0, 1);
  }
  if (uv) {
    if (!hasUvs_) {
      *uv = Vec2f(st[0], st[1]);
      return;
    }
    // Linear over the (sub-)face: corners, edge midpoints and the centroid of the uv polygon.
    const int first = faceStart_[face], n = fd.size;
    auto tex = [&](int k) { return uvs_[faceUvIndices_[first + ((k % n) + n) % n]]; };
    Vec2f c[4];
    if (n == 4) {
      for (int k = 0; k < 4; ++k) c[k] = tex(k);
    } else {
      Vec2f centre(0, 0);
      for (int k = 0; k < n; ++k) centre = centre + tex(k);
      centre = centre * (1.f / float(n));
      c[0] = tex(sub);
      c[1] = (tex(sub) + tex(sub + 1)) * 0.5f;
      c[2] = centre;
      c[3] = (tex(sub) + tex(sub - 1)) * 0.5f;
    }
    *uv = (c[0] * (1 - q[0]) + c[1] * q[0]) * (1 - q[1]) + (c[3] * (1 - q[0]) + c[2] * q[0]) * q[1];
  }
}

namespace {

// Cubic Bernstein weights and their derivatives at t.
inline void bernstein(float t, float w[4], float d[4]) {
  const float s = 1 - t;
  w[0] = s * s * s;
  w[1] = 3 * t * s * s;
  w[2] = 3 * t * t * s;
  w[3] = t * t * t;
  d[0] = -3 * s * s;
  d[1] = 3 * s * s - 6 * t * s;
  d[2] = 6 * t * s - 3 * t * t;
  d[3] = 3 * t * t;
}

// A regular face's bicubic at row v: the four column points and their v-derivatives.
struct BezierRow {
  Vec3f q[4], dq[4];
};
inline BezierRow bezierRow(const Vec3f* b, float v) {
  float w[4], d[4];
  bernstein(v, w, d);
  BezierRow r;
  for (int a = 0; a < 4; ++a) {
    r.q[a] = b[a] * w[0] + b[4 + a] * w[1] + b[8 + a] * w[2] + b[12 + a] * w[3];
    r.dq[a] = b[a] * d[0] + b[4 + a] * d[1] + b[8 + a] * d[2] + b[12 + a] * d[3];
  }
  return r;
}
inline void bezierPoint(const BezierRow& r, float u, Vec3f* P, Vec3f* du, Vec3f* dv) {
  float w[4], d[4];
  bernstein(u, w, d);
  *P = r.q[0] * w[0] + r.q[1] * w[1] + r.q[2] * w[2] + r.q[3] * w[3];
  *du = r.q[0] * d[0] + r.q[1] * d[1] + r.q[2] * d[2] + r.q[3] * d[3];
  *dv = r.dq[0] * w[0] + r.dq[1] * w[1] + r.dq[2] * w[2] + r.dq[3] * w[3];
}

}  // namespace

void CatmullClarkMesh::faceDerivatives(int face, const float st[2], Vec3f* P, Vec3f* du, Vec3f* dv) const {
  const FaceData& fd = faces_[face];
  if (fd.bezier >= 0) {
    bezierPoint(bezierRow(&bezier_[size_t(fd.bezier)], st[1]), st[0], P, du, dv);
    return;
  }
  float p[3], u[3], v[3];
  fd.surface.Evaluate(st, &patchPoints_[size_t(fd.pointOffset) * 3], 3, p, u, v);
  *P = Vec3f(p[0], p[1], p[2]);
  *du = Vec3f(u[0], u[1], u[2]);
  *dv = Vec3f(v[0], v[1], v[2]);
}

Vec3f CatmullClarkMesh::faceNormal(int face, const float st[2], Vec3f du, Vec3f dv) const {
  Vec3f n = cross(du, dv);
  float len = length(n);
  if (!(len > 1e-6f * std::max(dot(du, du), dot(dv, dv))) || !std::isfinite(len)) {
    // A degenerate point (a collapsed edge, a valence-2 vertex): take the normal from just
    // inside the (sub-)face, towards its centre.
    const FaceData& fd = faces_[face];
    float centre[2] = {0.5f, 0.5f};
    if (fd.param.HasSubFaces()) {
      const float q[2] = {0.5f, 0.5f};
      fd.param.ConvertNormalizedSubFaceToCoord(fd.param.GetSubFace(st), q, centre);
    }
    for (float step : {1e-3f, 1e-2f, 1e-1f}) {
      const float s2[2] = {st[0] + (centre[0] - st[0]) * step, st[1] + (centre[1] - st[1]) * step};
      Vec3f p;
      faceDerivatives(face, s2, &p, &du, &dv);
      n = cross(du, dv);
      len = length(n);
      if (len > 0 && std::isfinite(len)) break;
    }
  }
  return len > 0 && std::isfinite(len) ? n / len : Vec3f(0, 0, 1);
}

void CatmullClarkMesh::faceUv(int face, const float st[2], Vec2f* uv) const {
  if (!hasUvs_) {
    *uv = Vec2f(st[0], st[1]);
    return;
  }
  const FaceData& fd = faces_[face];
  float t[2];
  fd.uvSurface.Evaluate(st, &uvPatchPoints_[size_t(fd.uvPointOffset) * 2], 2, t);
  *uv = Vec2f(t[0], t[1]);
}

void CatmullClarkMesh::facePoint(int face, const float st[2], Vec3f* P, Vec3f* N, Vec2f* uv) const {
  const FaceData& fd = faces_[face];
  if (fd.far) return farPoint(face, st, P, N, uv);
  if (N || fd.bezier >= 0) {
    Vec3f p, du, dv;
    faceDerivatives(face, st, &p, &du, &dv);
    if (N) *N = faceNormal(face, st, du, dv);
    if (P) *P = p;
  } else if (P) {
    float p[3];
    fd.surface.Evaluate(st, &patchPoints_[size_t(fd.pointOffset) * 3], 3, p);
    *P = Vec3f(p[0], p[1], p[2]);
  }
  if (uv) faceUv(face, st, uv);
}

void CatmullClarkMesh::evaluateRow(int patch, float v, int count, const float* u, Vec3f* P, Vec3f* N,
                                   Vec2f* uv) const {
  const CatmullClarkPatchInfo& p = patches_[patch];
  const FaceData& fd = faces_[p.face];
  if (fd.bezier < 0) {
    for (int k = 0; k < count; ++k) evaluate(patch, u[k], v, P ? P + k : nullptr, N ? N + k : nullptr, uv ? uv + k : nullptr);
    return;
  }
  // A regular quad: its parameter is the patch's; the row is shared.
  const BezierRow row = bezierRow(&bezier_[size_t(fd.bezier)], v);
  for (int k = 0; k < count; ++k) {
    const float st[2] = {u[k], v};
    Vec3f q, du, dv;
    bezierPoint(row, u[k], &q, &du, &dv);
    if (P) P[k] = q;
    if (N) N[k] = faceNormal(p.face, st, du, dv);
    if (uv) faceUv(p.face, st, uv + k);
  }
}

void CatmullClarkMesh::evaluateFace(int face, const float st[2], Vec3f* P, Vec3f* N, Vec2f* uv) const {
  facePoint(face, st, P, N, uv);
}

void CatmullClarkMesh::evaluate(int patch, float u, float v, Vec3f* P, Vec3f* N, Vec2f* uv) const {
  const CatmullClarkPatchInfo& p = patches_[patch];
  const FaceData& fd = faces_[p.face];
  float st[2] = {u, v};
  if (p.subFace >= 0) {
    const float q[2] = {u, v};
    fd.param.ConvertNormalizedSubFaceToCoord(p.subFace, q, st);
  }
  facePoint(p.face, st, P, N, hasUvs_ ? uv : nullptr);
  if (uv && !hasUvs_) *uv = Vec2f(u, v);
}

int CatmullClarkMesh::vertexPoint(int vertex, Vec3f* P, Vec3f* N, Vec2f* uv) const {
  const VertexOwner o = vertexOwners_[vertex];
  const FaceData& fd = faces_[o.face];
  float st[2];
  if (fd.param.HasSubFaces()) fd.param.GetVertexCoord(o.corner, st);
  else { st[0] = kQuadCorner[o.corner][0]; st[1] = kQuadCorner[o.corner][1]; }
  facePoint(o.face, st, P, N, uv);
  return o.face;
}

int CatmullClarkMesh::cageEdgePoint(int edge, float t, Vec3f* P, Vec3f* N, Vec2f* uv) const {
  const CurveData& c = curves_[edge];
  const FaceData& fd = faces_[c.ownerFace];
  const float s = c.ownerReversed ? 1 - t : t;  // along the owner's face edge; exact for dyadic t
  float st[2];
  if (!fd.param.HasSubFaces()) {
    switch (c.ownerEdge) {
      case 0: st[0] = s; st[1] = 0; break;
      case 1: st[0] = 1; st[1] = s; break;
      case 2: st[0] = 1 - s; st[1] = 1; break;
      default: st[0] = 0; st[1] = 1 - s; break;
    }
  } else if (s <= 0.5f) {
    const float q[2] = {2 * s, 0};  // sub-face ownerEdge, along its u axis
    fd.param.ConvertNormalizedSubFaceToCoord(c.ownerEdge, q, st);
  } else {
    const float q[2] = {0, 2 * (1 - s)};  // the next sub-face, along its v axis
    fd.param.ConvertNormalizedSubFaceToCoord((c.ownerEdge + 1) % fd.size, q, st);
  }
  facePoint(c.ownerFace, st, P, N, uv);
  return c.ownerFace;
}

void CatmullClarkMesh::curvePoint(int curve, int K, int R, Vec3f* P, Vec3f* N, Vec2f* uv, int* face) const {
  const CurveData& c = curves_[curve];
  int by;
  if (!c.spoke) {
    if (K <= 0) by = vertexPoint(c.v0, P, N, uv);
    else if (K >= R) by = vertexPoint(c.v1, P, N, uv);
    else by = cageEdgePoint(curve, float(K) / float(R), P, N, uv);
  } else if (K <= 0) {
    by = cageEdgePoint(refiner_->GetLevel(0).GetFaceEdges(c.ownerFace)[c.ownerEdge], 0.5f, P, N, uv);
  } else {
    const FaceData& fd = faces_[c.ownerFace];
    float st[2];
    if (K >= R) {
      fd.param.GetCenterCoord(st);
    } else {
      const float q[2] = {1, float(K) / float(R)};  // the right edge of sub-face ownerEdge
      fd.param.ConvertNormalizedSubFaceToCoord(c.ownerEdge, q, st);
    }
    facePoint(c.ownerFace, st, P, N, uv);
    by = c.ownerFace;
  }
  if (face) *face = by;
}

// ---------------------------------------------------------------------------------------------
// Rates and tessellation

namespace {

int rateForLength(float len, float targetEdge) {
  if (!(targetEdge > 0) || !std::isfinite(len)) return 1;
  const float cells = std::ceil(len / targetEdge);
  if (!(cells > 1)) return 1;
  if (cells >= kMaxEdgeRate) return kMaxEdgeRate;
  return int(std::bit_ceil(unsigned(cells)));
}

}  // namespace

int catmullClarkCurveRate(const CatmullClarkMesh& mesh, int curve, const Transform& toWorld,
                          const EdgeTarget& target) {
  constexpr int kSamples = 4;
  Vec3f w[kSamples + 1];
  Bounds3f region;
  float len = 0;
  for (int K = 0; K <= kSamples; ++K) {
    Vec3f P;
    mesh.curvePoint(curve, K, kSamples, &P, nullptr, nullptr);
    w[K] = toWorld.point(P);
    region.extend(w[K]);
    if (K > 0) len += distance(w[K - 1], w[K]);
  }
  int r = rateForLength(len, target(region));
  if (mesh.curveNeedsEvenRate(curve)) r = std::max(r, 2);
  return r;
}

std::vector<int> catmullClarkCurveRates(const CatmullClarkMesh& mesh, const Transform& toWorld,
                                        const EdgeTarget& target) {
  std::vector<int> rates(mesh.curveCount(), 1);
  tbb::parallel_for(tbb::blocked_range<int>(0, mesh.curveCount(), 256), [&](const tbb::blocked_range<int>& r) {
    for (int c = r.begin(); c != r.end(); ++c)
      if (mesh.curveOwner(c).face >= 0) rates[c] = catmullClarkCurveRate(mesh, c, toWorld, target);
  });
  return rates;
}

static PatchRates ratesFromCurves(const CatmullClarkMesh& mesh, int patch, const int curveRate[4]) {
  PatchRates r;
  for (int e = 0; e < 4; ++e) {
    const CatmullClarkEdge& pe = mesh.patchEdge(patch, e);
    r.edge[e] = pe.half ? std::max(1, curveRate[e] / 2) : curveRate[e];
  }
  r.nu = std::max(r.edge[0], r.edge[2]);
  r.nv = std::max(r.edge[1], r.edge[3]);
  return r;
}

PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const std::vector<int>& curveRates) {
  int c[4];
  for (int e = 0; e < 4; ++e) c[e] = curveRates[mesh.patchEdge(patch, e).curve];
  return ratesFromCurves(mesh, patch, c);
}

PatchRates catmullClarkRates(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                             const EdgeTarget& target) {
  int c[4];
  for (int e = 0; e < 4; ++e) c[e] = catmullClarkCurveRate(mesh, mesh.patchEdge(patch, e).curve, toWorld, target);
  return ratesFromCurves(mesh, patch, c);
}

Bounds3f catmullClarkWorldBounds(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                                 const Displacement* displacement) {
  Bounds3f b = mesh.patchBounds(patch, toWorld);
  if (displacement && displacement->kind != Displacement::Kind::None) {
    // Per axis, as PlanarPatch::worldBounds: a shear reaches further than any axis stretches.
    const Vec3f pad = toWorld.axisReach() * std::abs(displacement->amplitude);
    b = Bounds3f(b.lower - pad, b.upper + pad);
  }
  return b.conservative();
}

namespace {

struct LatticeVertex {
  Vec3f P;      // object space, displaced
  Vec3f N;      // object space shading normal (unit)
  Vec2f uv;
};

// Lattice vertex (i, j) of the patch, in object space.
LatticeVertex latticeVertex(const CatmullClarkMesh& mesh, int patch, const PatchRates& rates, int i,
                            int j, const Displacement* d) {
  int edge = -1, along = 0, interiorRate = 1;
  if (j == 0) { edge = 0; along = i; interiorRate = rates.nu; }
  else if (j == rates.nv) { edge = 2; along = i; interiorRate = rates.nu; }
  else if (i == 0) { edge = 3; along = j; interiorRate = rates.nv; }
  else if (i == rates.nu) { edge = 1; along = j; interiorRate = rates.nv; }

  LatticeVertex out;
  if (edge < 0) {
    mesh.evaluate(patch, float(i) / float(rates.nu), float(j) / float(rates.nv), &out.P, &out.N, &out.uv);
    if (d) out.P += out.N * displacementHeight(*d, out.P, out.uv);
    return out;
  }
  // On the border: snap onto the edge's lattice, take the point (and the displacement) from the
  // curve's canonical owner, and the shading attributes from this patch's own surface.
  const int r = rates.edge[edge];
  const int k = along * r / interiorRate;
  const CatmullClarkEdge& pe = mesh.patchEdge(patch, edge);
  const int R = pe.half ? 2 * r : r;
  const int K = pe.start * R / 2 + (pe.reversed ? -k : k);
  Vec3f Nc;
  Vec2f uvc;
  int by;
  mesh.curvePoint(pe.curve, K, R, &out.P, &Nc, &uvc, &by);
  const float s = float(k) / float(r);
  const float u = edge == 0 || edge == 2 ? s : (edge == 1 ? 1.f : 0.f);
  const float v = edge == 1 || edge == 3 ? s : (edge == 2 ? 1.f : 0.f);
  if (by == mesh.patch(patch).face) {
    // Evaluated by this patch's own surface: its normal and uv are ours too.
    out.N = Nc;
    out.uv = mesh.hasUvs() ? uvc : Vec2f(u, v);
  } else {
    mesh.evaluate(patch, u, v, nullptr, &out.N, &out.uv);
  }
  if (d) out.P += Nc * displacementHeight(*d, out.P, uvc);
  return out;
}

void storeVertex(const LatticeVertex& lv, const Transform& toWorld, Vec3f* position, Vec3f* normal, Vec2f* uv) {
  *position = toWorld.point(lv.P);
  const Vec3f nw = toWorld.normal(lv.N);
  const float lw = length(nw);
  *normal = lw > 0 ? nw / lw : lv.N;
  *uv = lv.uv;
}

}  // namespace

void catmullClarkVertex(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                        const PatchRates& rates, int i, int j, const Displacement* displacement,
                        Vec3f* position, Vec3f* normal, Vec2f* uv) {
  if (displacement && displacement->kind == Displacement::Kind::None) displacement = nullptr;
  storeVertex(latticeVertex(mesh, patch, rates, i, j, displacement), toWorld, position, normal, uv);
}

void tessellateCatmullClarkGrid(const CatmullClarkMesh& mesh, int patch, const Transform& toWorld,
                                const PatchRates& rates, const SubPatch& sub, GridStore* store,
                                uint32_t g, const Displacement* displacement) {
  if (displacement && displacement->kind == Displacement::Kind::None) displacement = nullptr;
  if (sub.cellsU > kMaxGridCells || sub.cellsV > kMaxGridCells)
    throw Error("mesh '{}': a grid of {} x {} cells exceeds {} per side", mesh.name(), sub.cellsU, sub.cellsV, kMaxGridCells);
  Grid& grid = store->grids[g];
  const uint32_t first = grid.firstVertex;
  const int row = sub.cellsU + 1;
  // Interior vertices go row by row through the batch evaluation (the same bits as one by one);
  // border vertices one by one through their curves' owners.
  float us[kMaxGridCells + 1];
  Vec3f P[kMaxGridCells + 1], N[kMaxGridCells + 1];
  Vec2f T[kMaxGridCells + 1];
  const int ia = std::max(0, 1 - sub.i0), ib = std::min(sub.cellsU, rates.nu - 1 - sub.i0);
  for (int i = ia; i <= ib; ++i) us[i] = float(sub.i0 + i) / float(rates.nu);
  for (int j = 0; j <= sub.cellsV; ++j) {
    const int pj = sub.j0 + j;
    const bool interiorRow = pj > 0 && pj < rates.nv && ia <= ib;
    if (interiorRow) mesh.evaluateRow(patch, float(pj) / float(rates.nv), ib - ia + 1, us + ia, P + ia, N + ia, T + ia);
    for (int i = 0; i <= sub.cellsU; ++i) {
      const uint32_t out = first + uint32_t(j * row + i);
      LatticeVertex lv;
      if (interiorRow && i >= ia && i <= ib) {
        lv.P = P[i];
        lv.N = N[i];
        lv.uv = T[i];
        if (displacement) lv.P += lv.N * displacementHeight(*displacement, lv.P, lv.uv);
      } else {
        lv = latticeVertex(mesh, patch, rates, sub.i0 + i, pj, displacement);
      }
      storeVertex(lv, toWorld, &store->positions[out], &store->normals[out], &store->uvs[out]);
    }
  }
  if (displacement) {
    // Displaced grids shade with their own micro-geometry's normals: central differences on the
    // lattice (one-sided at the border), oriented like the limit normal. Normals do not move
    // vertices, so this cannot open cracks.
    const int row = sub.cellsU + 1;
    std::array<Vec3f, (kMaxGridCells + 1) * (kMaxGridCells + 1)> fresh;
    auto at = [&](int i, int j) { return store->positions[first + j * row + i]; };
    for (int j = 0; j <= sub.cellsV; ++j)
      for (int i = 0; i <= sub.cellsU; ++i) {
        const Vec3f du = at(std::min(i + 1, sub.cellsU), j) - at(std::max(i - 1, 0), j);
        const Vec3f dv = at(i, std::min(j + 1, sub.cellsV)) - at(i, std::max(j - 1, 0));
        const Vec3f n = cross(du, dv);
        const Vec3f base = store->normals[first + j * row + i];
        const float len = length(n);
        fresh[j * row + i] = len > 0 ? (dot(n, base) < 0 ? -n : n) / len : base;
      }
    std::copy(fresh.begin(), fresh.begin() + row * (sub.cellsV + 1), store->normals.begin() + first);
  }
  store->buildBvh(g);
}

}  // namespace razor
