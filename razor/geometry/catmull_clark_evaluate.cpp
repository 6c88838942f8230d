// CatmullClarkMesh's evaluation: limit points, normals and uvs of a face at (s, t), through
// Bfr, the Far fallback or the regular faces' Bezier patches, and the canonical curves.
#include "razor/geometry/catmull_clark.h"

#include "razor/core/error.h"
#include "razor/geometry/catmull_clark_data.h"

namespace razor {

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


}  // namespace razor
