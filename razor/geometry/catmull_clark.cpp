#include "razor/geometry/catmull_clark.h"

#include "razor/core/error.h"
#include "razor/geometry/catmull_clark_data.h"

namespace razor {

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


}  // namespace razor
