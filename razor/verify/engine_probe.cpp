#include "razor/verify/engine_probe.h"

#include <tbb/combinable.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include <fmt/format.h>

#include "razor/accel/engine_factory.h"
#include "razor/core/error.h"
#include "razor/core/rng.h"
#include "razor/geometry/levels.h"
#include "razor/verify/sampling.h"

namespace razor::verify {

// ---------------------------------------------------------------------------------------------
// Counts

void RayCounts::add(const RayCounts& o) {
  rays += o.rays;
  misses += o.misses;
  doubleHits += o.doubleHits;
  windingErrors += o.windingErrors;
  occludedMisses += o.occludedMisses;
  wrongClosest += o.wrongClosest;
}

nlohmann::json RayCounts::toJson() const {
  return {{"rays", rays},
          {"misses", misses},
          {"double_hits", doubleHits},
          {"winding_errors", windingErrors},
          {"occluded_misses", occludedMisses},
          {"wrong_closest", wrongClosest}};
}

void LevelCounts::add(const LevelCounts& o) {
  for (const auto& [level, c] : o.scalar) scalar[level].add(c);
  for (const auto& [level, c] : o.packets) packets[level].add(c);
  insideNotPlaced += o.insideNotPlaced;
  seenAtTwoLevels += o.seenAtTwoLevels;
  for (const auto& [why, n] : o.insideNotPlacedBecause) insideNotPlacedBecause[why] += n;
}

RayCounts LevelCounts::scalarTotal() const {
  RayCounts t;
  for (const auto& [level, c] : scalar) t.add(c);
  return t;
}

RayCounts LevelCounts::packetTotal() const {
  RayCounts t;
  for (const auto& [level, c] : packets) t.add(c);
  return t;
}

RayCounts LevelCounts::total() const {
  RayCounts t = scalarTotal();
  t.add(packetTotal());
  return t;
}

nlohmann::json LevelCounts::toJson() const {
  nlohmann::json levels = nlohmann::json::array();
  for (const auto& [level, c] : scalar) {
    nlohmann::json j = {{"fine_level", level}, {"single_rays", c.toJson()}};
    if (auto p = packets.find(level); p != packets.end()) j["packets"] = p->second.toJson();
    levels.push_back(j);
  }
  return {{"single_rays", scalarTotal().toJson()},
          {"packets", packetTotal().toJson()},
          {"inside_not_placed", insideNotPlaced},
          {"inside_not_placed_because", insideNotPlacedBecause},
          {"seen_at_two_levels", seenAtTwoLevels},
          {"per_level_pair", levels}};
}

// ---------------------------------------------------------------------------------------------
// The engine under test

EngineProbe::EngineProbe(const Scene& scene, const ProbeOptions& options) : scene_(scene), options_(options) {
  engine_ = options_.makeEngine ? options_.makeEngine() : makeFrameEngine();
  const Bounds3f world = scene.bounds();
  const float diagonal = world.empty() ? 0.f : length(world.diagonal());
  e0_ = diagonal > 0 && std::isfinite(diagonal) ? diagonal : 1.f;
  const float m = options_.micropolygonPixels;
  const float eagerEdge = e0_ / (m * std::exp2(float(options_.eagerLevel)));
  FrameContext context;
  context.width = context.height = 64;
  context.micropolygonPixels = m;
  context.displacement = false;
  context.threads = std::max(options_.threads, 1);
  context.packetWidth = options_.packetWidth;
  context.enumerateCrossings = true;
  context.edgeTarget = [eagerEdge](const Bounds3f&) { return eagerEdge; };
  // Uniform-LOD engines probe the frame's camera: a pinhole looking at the scene from outside.
  const Vec3f centre = world.empty() ? Vec3f(0.f) : (world.lower + world.upper) * 0.5f;
  const Vec3f eye = centre + Vec3f(0.3f, 0.4f, 1.f) * (2 * e0_);
  context.cameraRay = [this, centre, eye](float px, float py, Ray* ray, RayDifferential* diff) {
    Vec3f forward = normalize(centre - eye), right, up;
    coordinateSystem(forward, &right, &up);
    const float x = (px / 64.f - 0.5f), y = (py / 64.f - 0.5f);
    ray->origin = eye;
    ray->direction = normalize(forward + right * x + up * y);
    ray->tMin = 0;
    ray->tMax = kInfinity;
    *diff = differentialFor(*ray, length(centre - eye), float(kMaxLevels - 1));
  };
  engine_->beginFrame(scene_, context);
  std::vector<SurfaceCrossing> none;
  const Ray test{centre + Vec3f(0, 0, 2 * e0_), {0, 0, -1}};
  enumerates_ = engine_->crossings(test, differentialFor(test, 2 * e0_, 0), &none);  // level 0: cheap
}

EngineProbe::~EngineProbe() {
  if (!finished_) finish();
}

EngineStats EngineProbe::finish() {
  EngineStats stats;
  if (!finished_) engine_->endFrame(&stats);
  finished_ = true;
  return stats;
}

RayDifferential EngineProbe::differentialFor(const Ray& ray, float t, float level, int finestLevel) const {
  // s(t) = k t with s = E_0 / (m 2^level) at t: lambda(t) = log2(E_0 / (m s(t))) = level there.
  const double k = double(e0_) / (double(options_.micropolygonPixels) * std::exp2(double(level)) * std::max(double(t), 1e-30));
  Vec3f u, v;
  coordinateSystem(normalize(ray.direction), &u, &v);
  RayDifferential diff;
  diff.dDirectionX = u * float(k);
  diff.dDirectionY = v * float(k);
  if (finestLevel >= 0)
    diff.originScale = float(double(e0_) / (double(options_.micropolygonPixels) * std::exp2(double(finestLevel))));
  return diff;
}

std::vector<SurfaceCrossing> EngineProbe::crossings(const Ray& ray, const RayDifferential& diff) const {
  std::vector<SurfaceCrossing> x;
  if (!engine_->crossings(ray, diff, &x)) throw Error("engine '{}' cannot enumerate its crossings", engine_->name());
  std::sort(x.begin(), x.end(), [](const SurfaceCrossing& a, const SurfaceCrossing& b) {
    return std::tie(a.t, a.segment, a.surface, a.element) < std::tie(b.t, b.segment, b.surface, b.element);
  });
  // A patch met in two kD leaves is tested once per ray, but a mailbox collision repeats the
  // test: the same triangle in the same window is one crossing.
  x.erase(std::unique(x.begin(), x.end(),
                      [](const SurfaceCrossing& a, const SurfaceCrossing& b) {
                        return a.t == b.t && a.segment == b.segment && a.surface == b.surface && a.element == b.element;
                      }),
          x.end());
  return x;
}

int crossingSense(const SurfaceCrossing& x, Vec3f direction, int orientation) {
  const float d = dot(x.normal, direction) * float(orientation);
  return d < 0 ? 1 : d > 0 ? -1 : 0;
}

namespace {

std::vector<int> sensesOf(const std::vector<SurfaceCrossing>& x, Vec3f direction, int orientation) {
  std::vector<int> sense(x.size());
  for (size_t i = 0; i < x.size(); ++i) sense[i] = crossingSense(x[i], direction, orientation);
  return sense;
}

}  // namespace

// ---------------------------------------------------------------------------------------------
// Judging rays

namespace {

bool sameT(float a, float b) { return std::abs(a - b) <= 1e-6f * std::max(std::abs(a), std::abs(b)); }

// A ray to shoot and what the enumeration says its answers must be.
struct Shot {
  Ray ray;
  RayDifferential diff;
  int level = 0;
  bool expected = false;  // the closest hit must exist and lie at expectedT (bit for bit)
  float expectedT = 0;
  bool mustHit = false;   // aimed at the surface: a hit must exist even where nothing was enumerated
  RayCounts base;         // what the enumeration alone showed (double hits, winding errors)
};

struct Answer {
  bool found = false;
  float t = 0;
  bool blocked = false;
};

// RAZOR_VERIFY_DEBUG=1 prints every ray a check counts against the engine, and the crossings
// that decided it.
bool debugging() {
  static const bool on = std::getenv("RAZOR_VERIFY_DEBUG") != nullptr;
  return on;
}

void debugCrossings(const char* what, const std::vector<SurfaceCrossing>& x, const std::vector<int>& sense) {
  if (!debugging()) return;
  for (size_t i = 0; i < x.size(); ++i)
  {
    std::fprintf(stderr, "    %s: t=%.9g sense=%d segment %d [%.9g, %.9g) window [%.9g, %.9g] level %d surface %llx element %u\n",
                 what, x[i].t, sense[i], x[i].segment, x[i].segmentT0, x[i].segmentT1, x[i].windowLo, x[i].windowHi,
                 x[i].level, (unsigned long long)x[i].surface, x[i].element);
    if (x[i].hasVertices)
      std::fprintf(stderr, "      (%a %a %a) (%a %a %a) (%a %a %a)\n", x[i].vertex[0].x, x[i].vertex[0].y, x[i].vertex[0].z,
                   x[i].vertex[1].x, x[i].vertex[1].y, x[i].vertex[1].z, x[i].vertex[2].x, x[i].vertex[2].y, x[i].vertex[2].z);
  }
}

void debugShot(const Shot& s, const Answer& a, const RayCounts& c, const char* kind) {
  if (!debugging() || c.clean()) return;
  std::fprintf(stderr, "[%s] o=(%.9g %.9g %.9g) d=(%.9g %.9g %.9g) tMin=%.9g k=%.9g ko=%.9g level=%d expected=%d t*=%.9g mustHit=%d | found=%d t=%.9g blocked=%d | m%llu d%llu w%llu o%llu c%llu\n",
               kind, s.ray.origin.x, s.ray.origin.y, s.ray.origin.z, s.ray.direction.x, s.ray.direction.y, s.ray.direction.z,
               s.ray.tMin, length(s.diff.dDirectionX), length(s.diff.dOriginX), s.level, int(s.expected), s.expectedT, int(s.mustHit), int(a.found), a.t, int(a.blocked),
               (unsigned long long)c.misses, (unsigned long long)c.doubleHits, (unsigned long long)c.windingErrors,
               (unsigned long long)c.occludedMisses, (unsigned long long)c.wrongClosest);
}

RayCounts judge(const Shot& s, const Answer& a) {
  RayCounts c = s.base;
  c.rays = 1;
  const bool crosses = s.expected || s.mustHit;
  if (s.expected) {
    // The nearest enumerated crossing, to the triangle test's rounding: two crossings within an
    // ulp or two of each other may swap (a narrower limit may reject the nearer by an ulp).
    if (!a.found) c.misses = 1;
    else if (!sameT(a.t, s.expectedT) || !std::isfinite(a.t)) c.wrongClosest = 1;
  } else if (!s.mustHit && a.found) {
    c.wrongClosest = 1;  // a hit where the enumeration has none
  }
  if (crosses && !a.blocked && !c.misses) c.occludedMisses = 1;
  if (!crosses && a.blocked) c.wrongClosest = 1;
  return c;
}

int levelOf(const SurfaceCrossing& x) { return x.level; }

// o + t d computed in double and rounded to float, each coordinate a float the optimizer must
// keep: under -fexcess-precision=fast (the GNU dialects' default) GCC 12 at -O3 reused the
// unrounded doubles where the floats were widened again (q - p in placeOnItsLine came out as if
// q were exact: the line from q missed p by 6e-3 at 1.5e5).
Vec3f pointAlong(Vec3f o, Vec3f d, double t) {
  volatile float x = float(double(o.x) + t * d.x), y = float(double(o.y) + t * d.y), z = float(double(o.z) + t * d.z);
  return Vec3f(x, y, z);
}

// Double hits within each window: a cluster of crossings at the same t (each window's own)
// whose senses add up to 2 or more in magnitude. The whole cluster counts, in any order: a ray
// through a vertex where the surface folds (a strongly non-planar cell) crosses three sheets
// there, e.g. in, out, out, which is one way out, not two.
bool hasDoubleHit(const std::vector<SurfaceCrossing>& x, const std::vector<int>& sense) {
  for (size_t first = 0; first < x.size();) {
    size_t end = first + 1;
    while (end < x.size() && sameT(x[end - 1].t, x[end].t)) ++end;
    std::map<int, std::pair<int, int>> perSegment;  // net sense, members
    for (size_t i = first; i < end; ++i) {
      auto& [net, members] = perSegment[x[i].segment];
      net += sense[i];
      ++members;
    }
    for (const auto& [segment, c] : perSegment)
      if (c.second > 1 && std::abs(c.first) >= 2) return true;
    first = end;
  }
  return false;
}

// The surface the ray sees along its length: in each of its level-of-detail segments the blend
// of that segment's level pair, with the weights its own level gives each vertex; the segments
// tile the ray, so the seen crossings are each window's crossings inside its own segment. (The
// closest-hit query also accepts a window's crossings in the overlap beyond its segment, where
// the neighbouring pair's blend takes over: near a boundary two blends of the same surface, one
// of which the nearer wins. Those count for the closest hit, not for the surface's topology: on a
// coarse curved level the two can lie a percent of t apart, one entering where the other has
// not yet.)
struct Seen {
  size_t index;  // into the crossings
  int sense;
};

// The rounding of a crossing's t: the triangle test rounds by a few ulps of the largest
// coordinate it saw (origin and triangle in the engine's frame), and its relative error grows as
// the ray grazes the triangle (1 / |cos| of its angle to the normal), so two crossings of a line
// grazing an edge may come out an ulp-scaled distance apart in either order.
float tRounding(const SurfaceCrossing& c, Vec3f direction) {
  const float n = length(c.normal), cosine = n > 0 ? std::abs(dot(c.normal, direction)) / (n * length(direction)) : 0.f;
  return 1e-6f * (std::abs(c.t) + c.coordinateScale) / std::max(cosine, 1e-3f);
}

// Where the ray hands over from segment `segment` to the next: at their boundary unless a check
// moves it (within the two windows' overlap).
struct Handover {
  int segment = -1;
  float at = 0;
};

// The seen crossings of one ray: each window's crossings inside its own segment. A crossing
// within the triangle test's rounding of a boundary belongs to both segments there: where the
// two blends meet each window may put it an ulp on the other side, and it counts once.
std::vector<Seen> seenSurface(const std::vector<SurfaceCrossing>& x, const std::vector<int>& sense, Vec3f direction,
                              Handover moved = {}) {
  auto near = [&](const SurfaceCrossing& c, float b) { return std::isfinite(b) && std::abs(c.t - b) <= tRounding(c, direction); };
  std::vector<Seen> seen;
  for (size_t i = 0; i < x.size(); ++i) {
    const SurfaceCrossing& c = x[i];
    if (sense[i] == 0) continue;  // edge-on: no side
    bool inSegment;
    if (c.segment == moved.segment + 1) {
      inSegment = c.t >= moved.at && (c.t < c.segmentT1 || !std::isfinite(c.segmentT1) || c.windowHi <= c.segmentT1 || near(c, c.segmentT1));
    } else if (c.segment == moved.segment) {
      inSegment = (c.t >= c.segmentT0 || near(c, c.segmentT0)) && c.t < moved.at;
    } else {
      const bool lastSegment = !std::isfinite(c.segmentT1) || c.windowHi <= c.segmentT1;
      inSegment = (c.t >= c.segmentT0 || near(c, c.segmentT0)) && (c.t < c.segmentT1 || lastSegment || near(c, c.segmentT1));
    }
    if (!inSegment) continue;
    if (!seen.empty() && seen.back().sense == sense[i] && std::abs(c.segment - x[seen.back().index].segment) == 1) {
      const SurfaceCrossing& last = x[seen.back().index];
      const float boundary = std::max(c.segmentT0, last.segmentT0);
      if (near(c, boundary) && near(last, boundary)) continue;  // the same crossing, seen from both sides
    }
    seen.push_back({i, sense[i]});
  }
  return seen;
}

// The seen crossings, if `consistent` holds for them. Where it fails with every handover at its
// boundary, each boundary's handover is tried at the crossings inside the overlap of its two
// windows (the closest-hit query takes either pair's crossings there): a line meeting one
// crossing at both levels of an overlap (LevelCounts::seenAtTwoLevels) holds with the handover
// on the other side of one of them. A crack or a doubled crossing breaks it for every handover.
template <class Consistent>
bool seenConsistently(const std::vector<SurfaceCrossing>& x, const std::vector<int>& sense, Vec3f direction,
                      const Consistent& consistent, std::vector<Seen>* seen, uint64_t* twoLevels) {
  *seen = seenSurface(x, sense, direction);
  if (consistent(*seen)) return true;
  // Each boundary k (segment k to k + 1) some crossing's windows tell: the overlap from the later
  // window's start to the earlier window's end.
  std::map<int, std::pair<float, float>> overlap;
  for (const SurfaceCrossing& c : x) {
    if (std::isfinite(c.segmentT1) && c.windowHi > c.segmentT1) {
      auto& o = overlap.try_emplace(c.segment, c.segmentT1, c.segmentT1).first->second;
      o.second = std::max(o.second, c.windowHi);
    }
    if (c.segment > 0 && c.windowLo < c.segmentT0) {
      auto& o = overlap.try_emplace(c.segment - 1, c.segmentT0, c.segmentT0).first->second;
      o.first = std::min(o.first, c.windowLo);
    }
  }
  for (const auto& [k, range] : overlap)
    for (const SurfaceCrossing& c : x) {
      if (c.t < range.first || c.t > range.second) continue;
      for (float at : {c.t, std::nextafter(c.t, kInfinity)}) {
        std::vector<Seen> moved = seenSurface(x, sense, direction, Handover{k, at});
        if (consistent(moved)) {
          *seen = std::move(moved);
          if (twoLevels) ++*twoLevels;
          return true;
        }
      }
    }
  return false;
}

// The depth change along a ray's seen crossings: -1 for one way out of a closed surface, 0 where
// it enters as often as it leaves (or meets nothing).
int depthAhead(const std::vector<SurfaceCrossing>& c, Vec3f dir, int orientation) {
  int ahead = 0;
  for (const Seen& e : seenSurface(c, sensesOf(c, dir, orientation), dir)) ahead += e.sense;
  return ahead;
}

// Whether an origin meant to lie at depth 1 lies elsewhere for this ray: rounded to float (far
// from the origin by up to half the float spacing there, e.g. 2^-7 at 1.5e5, off the line as
// well as along it), or outside the blend this ray sees (each ray its own: one whose beam asks a
// coarser level sees a smaller convex surface). Closed surfaces seen from one point give the same
// depth ahead in both directions. Returns the reason to leave the origin out where both
// directions agree on another depth (outside, or inside a nested shape), nullptr where it is to
// be judged: at depth 1 ahead, or where the two directions disagree (the surface's fault,
// counted). Only two leaks at once, forward and backward, could hide behind this.
const char* originElsewhere(const EngineProbe& probe, Vec3f p, Vec3f d, const RayDifferential& beam, int orientation,
                             int forward) {
  if (forward == -1 || forward > 0) return nullptr;
  if (depthAhead(probe.crossings(Ray{p, -d}, beam), -d, orientation) != forward) return nullptr;
  return forward == 0 ? "the origin lies outside the shape this ray sees (both ways out balanced)"
                      : "the origin lies inside a nested shape (both ways agree)";
}

// The depth change along the seen crossings (`ahead`) and its lowest point, crossings within
// each other's rounding counted together.
void depthWalk(const std::vector<SurfaceCrossing>& x, const std::vector<Seen>& seen, Vec3f direction, int* ahead,
               int* lowest) {
  auto together = [&](const SurfaceCrossing& a, const SurfaceCrossing& b) {
    return std::abs(a.t - b.t) <= std::max(tRounding(a, direction), tRounding(b, direction));
  };
  int depth = 0, low = 0;
  for (size_t i = 0; i < seen.size();) {
    size_t j = i;
    while (j < seen.size() && (j == i || together(x[seen[j - 1].index], x[seen[j].index]))) depth += seen[j++].sense;
    low = std::min(low, depth);
    i = j;
  }
  *ahead = depth;
  *lowest = low;
}

// Whether the seen crossings of a line from outside are those of closed surfaces: the depth
// (entries minus exits) never below 0 and back to 0 at the end, and the nearest crossing no exit.
// Crossings at the same t count together: a line touching a convex corner or edge enters and
// leaves there at once, in either order.
bool closedAlongLine(const std::vector<SurfaceCrossing>& x, const std::vector<Seen>& seen, Vec3f direction) {
  int ahead, lowest;
  depthWalk(x, seen, direction, &ahead, &lowest);
  return ahead == 0 && lowest >= 0;
}

}  // namespace

bool lineSeesClosedSurfaces(const std::vector<SurfaceCrossing>& x, Vec3f direction, int orientation, uint64_t* seenAtTwoLevels) {
  const std::vector<int> sense = sensesOf(x, direction, orientation);
  std::vector<Seen> seen;
  return seenConsistently(
      x, sense, direction, [&](const std::vector<Seen>& v) { return closedAlongLine(x, v, direction); }, &seen,
      seenAtTwoLevels);
}

namespace {

// A ray's enumerated crossings, sorted by t, with the way each is crossed.
struct Enumerated {
  std::vector<SurfaceCrossing> x;
  std::vector<int> sense;
};

Enumerated enumerate(const EngineProbe& probe, const Ray& ray, const RayDifferential& diff, int orientation) {
  Enumerated e;
  e.x = probe.crossings(ray, diff);
  e.sense = sensesOf(e.x, ray.direction, orientation);
  return e;
}

// A shot from an origin inside the solid at `depth`: the closest hit exists and is the nearest
// enumerated crossing, and the seen crossings ahead leave exactly `depth` times.
Shot insideShot(const Enumerated& e, const Ray& ray, const RayDifferential& diff, int depth, int emptyLevel,
                const LineCheckOptions& o, LevelCounts* counts) {
  Shot s;
  s.ray = ray;
  s.diff = diff;
  s.mustHit = true;
  s.level = e.x.empty() ? emptyLevel : levelOf(e.x.front());
  if (e.x.empty()) {
    s.base.misses = 1;  // nothing ahead of an origin inside
    return s;
  }
  s.expected = true;
  s.expectedT = e.x.front().t;
  auto leavesDepthTimes = [&](const std::vector<Seen>& v) {
    int ahead, lowest;
    depthWalk(e.x, v, ray.direction, &ahead, &lowest);
    return ahead == -depth && lowest >= -depth;
  };
  std::vector<Seen> seen;
  if (!seenConsistently(e.x, e.sense, ray.direction, leavesDepthTimes, &seen, &counts->seenAtTwoLevels)) {
    s.base.windingErrors = 1;  // not exactly `depth` ways out
    debugCrossings("inside", e.x, e.sense);
  }
  if (!o.doublesExpected && hasDoubleHit(e.x, e.sense)) {
    s.base.doubleHits = 1;
    debugCrossings("inside, a double hit", e.x, e.sense);
  }
  return s;
}

// Where a ray from inside stands, for the blend it sees. A ray whose beam at its origin p is
// already t_p wide in units of its spread (dOrigin = dDirection t_p: the rays from a chord
// midpoint carry the scout's beam there) sees ahead of p the levels of a pinhole t_p behind it,
// and behind p (vertices project onto its origin there) the origin's scale. The line from a point
// q behind p outside the scene, whose beam has that very scale everywhere (the same spread, a
// floor at the origin's scale), sees the ray's blend: its seen crossings before p tell the depth
// at p. (A backward ray from p would not: its beam widens away from p, so it sees other levels
// behind p than the ray does.)
struct Placement {
  // NoLine: the ray's beam comes from no pinhole behind it; judged as it is.
  enum Kind { Inside, Elsewhere, NotPlaced, LineNotClosed, NoLine } kind = NotPlaced;
  std::string why;
  // The direction from the line's start q through the ray's origin p: q is a float point, off
  // the exact line through p by up to a spacing (1/64 at 1.5e5), so the ray judged is the one
  // along the line q -> p (the given direction turned by up to spacing / |q - p|).
  Vec3f direction;
};

Placement placeOnItsLine(const EngineProbe& probe, const Ray& ray, const RayDifferential& diff, int orientation) {
  Placement out;
  const Vec3f a = diff.dOriginX, b = diff.dDirectionX;
  const float bb = dot(b, b), tp = bb > 0 ? dot(a, b) / bb : 0.f;
  if (!(tp > 0) || length(a - b * tp) > 1e-4f * length(a) || diff.originScale > 0) {
    out.kind = Placement::NoLine;
    return out;
  }
  out.direction = ray.direction;
  // Back out of the scene's bounds (and at least t_p, so the floor below holds up to p).
  const Bounds3f box = probe.bounds();
  const float reach = length(box.diagonal()) + length(ray.origin - (box.lower + box.upper) * 0.5f);
  const float back = std::max(tp, reach);
  const Vec3f q = pointAlong(ray.origin, ray.direction, -double(back));
  // The line from q through p (the float difference of two floats is exact in double), so that
  // it passes p to the rounding of its direction, not to q's.
  const double qp[3] = {double(ray.origin.x) - q.x, double(ray.origin.y) - q.y, double(ray.origin.z) - q.z};
  const double qpLength = std::sqrt(qp[0] * qp[0] + qp[1] * qp[1] + qp[2] * qp[2]);
  const Vec3f d(float(qp[0] / qpLength), float(qp[1] / qpLength), float(qp[2] / qpLength));
  const float at = float(qpLength);  // p along the line
  out.direction = d;
  RayDifferential same;
  same.dDirectionX = diff.dDirectionX;
  same.dDirectionY = diff.dDirectionY;
  same.dOriginX = diff.dDirectionX * (tp - at);  // the apex t_p behind p
  same.dOriginY = diff.dDirectionY * (tp - at);
  same.originScale = std::min(length(diff.dOriginX), length(diff.dOriginY));  // the scale at p, behind it
  const std::vector<SurfaceCrossing> x = probe.crossings(Ray{q, d}, same);
  const std::vector<int> sense = sensesOf(x, d, orientation);
  std::vector<Seen> seen;
  if (!seenConsistently(x, sense, d, [&](const std::vector<Seen>& v) { return closedAlongLine(x, v, d); }, &seen, nullptr)) {
    out.kind = Placement::LineNotClosed;
    debugCrossings("the line from the beam's apex", x, sense);
    return out;
  }
  // p on the line at `at` from q; a crossing that close leaves p's side open.
  const float spacing = maxComponent(abs(q)) * 0x1p-23f;
  int depth = 0;
  for (const Seen& e : seen) {
    const SurfaceCrossing& c = x[e.index];
    const float t = c.t;
    // The crossings' own rounding at q's scale, over the cosine to the surface (the line passes
    // p to its direction's rounding only).
    const float n = length(c.normal), cosine = n > 0 ? std::abs(dot(c.normal, d)) / n : 0.f;
    const float margin = 1.5f * spacing / std::max(cosine, 0.05f) + 1e-5f * at + tRounding(c, d);
    if (std::abs(t - at) <= margin) {
      out.why = "the origin lies within the float line's rounding of the surface";
      return out;
    }
    if (t < at) depth += e.sense;
  }
  out.kind = depth == 1 ? Placement::Inside : Placement::Elsewhere;
  out.why = depth == 0 ? "the origin lies outside the blend this ray sees (the line of its beam)"
                       : "the origin lies inside a nested shape for the blend this ray sees";
  return out;
}

// The shot of a ray from an origin meant to lie at `depth`, where its own blend puts it there
// (placeOnItsLine, for depth 1): none where the origin lies elsewhere for that blend (counted as
// not placed, with the reason); a winding error where the line of its blend is itself not closed.
bool insideRay(const EngineProbe& probe, const Ray& given, const RayDifferential& diff, int depth, int emptyLevel,
               const LineCheckOptions& o, LevelCounts* counts, Shot* shot) {
  Ray ray = given;
  if (depth == 1) {
    const Placement where = placeOnItsLine(probe, ray, diff, o.orientation);
    ray.direction = where.direction;  // along the line that placed it
    if (where.kind == Placement::LineNotClosed) {
      *shot = Shot{};
      shot->ray = ray;
      shot->diff = diff;
      shot->level = emptyLevel;
      shot->mustHit = true;          // from inside: its queries must still hit and be blocked
      shot->base.windingErrors = 1;  // the engine's surface along that line is not closed
      return true;
    }
    if (where.kind != Placement::Inside && where.kind != Placement::NoLine) {
      counts->insideNotPlaced += 1;
      counts->insideNotPlacedBecause[where.why] += 1;
      return false;
    }
  }
  const Enumerated e = enumerate(probe, ray, diff, o.orientation);
  // Far from the origin the line passes the origin only to the float spacing there, while the
  // origin itself rounded off the chord it was placed on by as much: where the ray ahead does not
  // leave exactly once, the ray backward from the same origin decides as well (both agreeing on
  // another depth: the origin rounded out of the shape or into a nested one).
  if (depth == 1) {
    const int forward = depthAhead(e.x, ray.direction, o.orientation);
    if (const char* why = originElsewhere(probe, ray.origin, ray.direction, diff, o.orientation, forward)) {
      counts->insideNotPlaced += 1;
      counts->insideNotPlacedBecause[std::string(why) + ", rounded to float"] += 1;
      return false;
    }
  }
  *shot = insideShot(e, ray, diff, depth, emptyLevel, o, counts);
  return true;
}

// The rays along one line: the line itself (from outside) and, where it passed the checks, the
// rays from inside it.
void shotsAlongLine(const EngineProbe& probe, const LineRay& line, const LineCheckOptions& o, std::vector<Shot>* shots,
                    LevelCounts* counts) {
  const Enumerated e = enumerate(probe, line.ray, line.diff, o.orientation);
  const std::vector<SurfaceCrossing>& x = e.x;
  Shot s;
  s.ray = line.ray;
  s.diff = line.diff;
  s.level = x.empty() ? int(std::ceil(line.targetLevel)) : levelOf(x.front());
  s.mustHit = line.mustCross;
  if (!x.empty()) {
    s.expected = true;
    s.expectedT = x.front().t;
  } else if (line.mustCross) {
    s.base.misses = 1;  // the enumeration itself found no surface where the line was aimed
  }
  if (!o.doublesExpected && hasDoubleHit(x, e.sense)) {
    s.base.doubleHits = 1;
    debugCrossings("line, a double hit", x, e.sense);
  }
  std::vector<Seen> seen;
  const bool consistent = seenConsistently(
      x, e.sense, line.ray.direction, [&](const std::vector<Seen>& v) { return closedAlongLine(x, v, line.ray.direction); },
      &seen, &counts->seenAtTwoLevels);
  if (!consistent) {
    s.base.windingErrors = 1;
    debugCrossings("line", x, e.sense);
  }
  shots->push_back(s);
  if (!o.insideRays || !consistent || seen.size() < 2) return;

  // From inside: the midpoint between the first entry and the crossing after it (past any
  // place where the line only touches the surface).
  size_t first = 0;
  while (first + 1 < seen.size() && (seen[first].sense != 1 || sameT(x[seen[first].index].t, x[seen[first + 1].index].t)))
    ++first;
  if (first + 1 >= seen.size()) first = 0;
  const float tA = x[seen[first].index].t, tB = x[seen[first + 1].index].t;
  const float tMid = 0.5f * (tA + tB);
  // The ray from tMin = t has the line's windows that reach past t, clipped there (an earlier
  // segment's among them where its overlap does: tMin only clips a ray), so the line's
  // crossings beyond t.
  auto nextAfter = [&](float t) -> const SurfaceCrossing* {
    for (const SurfaceCrossing& c : x)
      if (c.t > t) return &c;
    return nullptr;
  };
  if (!(tMid > tA && tMid < tB) || sameT(tA, tB)) {
    counts->insideNotPlaced += 2;
    counts->insideNotPlacedBecause["the line touches the surface (entry and exit at the same t)"] += 2;
    return;
  }
  // (a) The same ray from tMin = tMid: the same windows, clipped, so the same triangles.
  Shot a;
  a.ray = line.ray;
  a.ray.tMin = tMid;
  a.diff = line.diff;
  const SurfaceCrossing* next = nextAfter(tMid);
  a.expected = next != nullptr;
  a.expectedT = next ? next->t : 0;
  a.level = next ? levelOf(*next) : s.level;
  if (!next) a.base.misses = 1;
  if (next && next->t - tMid <= tRounding(*next, line.ray.direction)) {
    // Another pair's crossing in an overlap within the triangle test's rounding of tMin: the
    // test may rightly take it for one behind the start.
    counts->insideNotPlaced += 1;
    counts->insideNotPlacedBecause["tMin within the rounding of a crossing (another level's, in an overlap)"] += 1;
  } else {
    shots->push_back(a);
  }
  // (b) A ray whose origin is the midpoint itself, rounded to float, with the line's beam there
  // (its differentials shifted so that every point sees the same scale, so the same blend).
  const Vec3f o0 = line.ray.origin, d = line.ray.direction;
  const Vec3f p = pointAlong(o0, d, tMid);
  const double tp = (double(p.x) - o0.x) * d.x + (double(p.y) - o0.y) * d.y + (double(p.z) - o0.z) * d.z;
  // The chord must leave room for the origin's rounding and the ulps by which this ray's blend
  // may differ from the line's.
  if (!(tp - tA > 1e-4 * tB && tB - tp > 1e-4 * tB)) {
    counts->insideNotPlaced += 1;
    counts->insideNotPlacedBecause["chord under 2e-4 of t: no origin well inside it"] += 1;
    return;
  }
  const Ray fromP{p, d};
  RayDifferential diffAtP = line.diff;
  diffAtP.dOriginX = line.diff.dDirectionX * float(tp);
  diffAtP.dOriginY = line.diff.dDirectionY * float(tp);
  Shot b;
  if (insideRay(probe, fromP, diffAtP, 1, a.level, o, counts, &b)) shots->push_back(b);
}

Answer scalarAnswer(const FrameEngine& e, const Shot& s) {
  Answer a;
  SurfaceHit hit;
  a.found = e.intersect(s.ray, s.diff, &hit);
  a.t = a.found ? hit.t : 0;
  if (a.found && !(std::isfinite(hit.t) && isFinite(hit.position))) a.t = std::numeric_limits<float>::quiet_NaN();
  a.blocked = e.occluded(s.ray, s.diff);
  return a;
}

// Judges every shot alone and in packets of `packetSize`.
void judgeShots(const FrameEngine& e, const std::vector<Shot>& shots, int packetSize, LevelCounts* counts) {
  std::vector<Answer> single(shots.size());
  for (size_t i = 0; i < shots.size(); ++i) {
    single[i] = scalarAnswer(e, shots[i]);
    const RayCounts c = judge(shots[i], single[i]);
    debugShot(shots[i], single[i], c, "single");
    counts->scalar[shots[i].level].add(c);
  }
  const size_t w = size_t(std::max(packetSize, 1));
  std::vector<Ray> rays(w);
  std::vector<RayDifferential> diffs(w);
  std::vector<SurfaceHit> hits(w);
  std::unique_ptr<bool[]> found(new bool[w]), blocked(new bool[w]);
  for (size_t first = 0; first < shots.size(); first += w) {
    const size_t n = std::min(w, shots.size() - first);
    for (size_t k = 0; k < n; ++k) rays[k] = shots[first + k].ray, diffs[k] = shots[first + k].diff;
    e.intersectPacket(rays.data(), diffs.data(), int(n), hits.data(), found.get());
    e.occludedPacket(rays.data(), diffs.data(), int(n), blocked.get());
    for (size_t k = 0; k < n; ++k) {
      const Shot& s = shots[first + k];
      Answer a;
      a.found = found[k];
      a.t = found[k] ? hits[k].t : 0;
      a.blocked = blocked[k];
      RayCounts c = judge(s, a);
      // The packet must answer as the single ray did (Razor: bit for bit; Embree's coherent
      // packets may round t a few ulps).
      const Answer& one = single[first + k];
      if (a.found != one.found || (a.found && !sameT(a.t, one.t)) || a.blocked != one.blocked) c.wrongClosest = 1;
      debugShot(s, a, c, "packet");
      counts->packets[s.level].add(c);
    }
  }
}

}  // namespace

LevelCounts checkLines(const EngineProbe& probe, const std::vector<LineRay>& lines, const LineCheckOptions& options) {
  LevelCounts counts;
  std::vector<Shot> shots;
  for (const LineRay& line : lines) shotsAlongLine(probe, line, options, &shots, &counts);
  judgeShots(probe.engine(), shots, options.packetSize, &counts);
  return counts;
}

LevelCounts checkCrossedOnce(const EngineProbe& probe, const std::vector<LineRay>& lines, const LineCheckOptions& options) {
  LevelCounts counts;
  std::vector<Shot> shots;
  for (const LineRay& line : lines) {
    const Enumerated e = enumerate(probe, line.ray, line.diff, options.orientation);
    Shot s;
    s.ray = line.ray;
    s.diff = line.diff;
    s.mustHit = true;
    s.level = e.x.empty() ? int(std::ceil(line.targetLevel)) : levelOf(e.x.front());
    if (e.x.empty()) {
      s.base.misses = 1;
    } else {
      s.expected = true;
      s.expectedT = e.x.front().t;
      std::vector<Seen> seen;
      auto once = [](const std::vector<Seen>& v) { return v.size() == 1; };
      if (!seenConsistently(e.x, e.sense, line.ray.direction, once, &seen, &counts.seenAtTwoLevels))
        s.base.windingErrors = 1;
      if (hasDoubleHit(e.x, e.sense)) s.base.doubleHits = 1;
    }
    shots.push_back(s);
  }
  judgeShots(probe.engine(), shots, options.packetSize, &counts);
  return counts;
}

LevelCounts checkFromInside(const EngineProbe& probe, const std::vector<LineRay>& rays, int depth,
                            const LineCheckOptions& options) {
  LevelCounts counts;
  std::vector<Shot> shots;
  for (const LineRay& r : rays) {
    // Each ray sees its own blend: one whose beam asks a coarser level than the line that placed
    // the origin sees a smaller convex surface, which may leave the origin outside.
    Shot s;
    if (insideRay(probe, r.ray, r.diff, depth, int(std::ceil(r.targetLevel)), options, &counts, &s)) shots.push_back(s);
  }
  judgeShots(probe.engine(), shots, options.packetSize, &counts);
  return counts;
}

// ---------------------------------------------------------------------------------------------
// The closed-shape experiment

namespace {

// Area-weighted points of the scene's cages in world space (fan triangles of every face).
class CageSampler {
 public:
  explicit CageSampler(const Scene& scene) {
    double total = 0;
    for (const SceneNode& node : scene.nodes) {
      if (node.mesh < 0) continue;
      const Mesh& mesh = scene.meshes[node.mesh];
      size_t offset = 0;
      for (int n : mesh.faceVertexCounts) {
        const int* f = &mesh.faceVertexIndices[offset];
        for (int k = 1; k + 1 < n; ++k) {
          // In object space (far from the origin world floats would collapse a small triangle),
          // weighted by the world area, the point taken to world space once.
          const Vec3f a = mesh.positions[f[0]], b = mesh.positions[f[k]], c = mesh.positions[f[k + 1]];
          // (The cofactor transform of an edge cross product is the cross product of the
          // transformed edges: twice the world area.)
          const double area = 0.5 * double(length(node.world.normal(cross(b - a, c - a))));
          if (!(area > 0) || !std::isfinite(area)) continue;
          total += area;
          tris_.push_back({a, b, c});
          world_.push_back(&node.world);
          cdf_.push_back(total);
        }
        offset += n;
      }
    }
  }
  bool empty() const { return tris_.empty(); }
  // A point and its triangle's unit normal.
  Vec3f sample(Rng& u, Vec3f* normal) const {
    const double pick = u.uniform() * cdf_.back();
    const size_t i = std::min(size_t(std::upper_bound(cdf_.begin(), cdf_.end(), pick) - cdf_.begin()), tris_.size() - 1);
    const auto& t = tris_[i];
    double s = u.uniform(), r = u.uniform();
    if (s + r > 1) s = 1 - s, r = 1 - r;
    const Transform& toWorld = *world_[i];
    *normal = normalize(toWorld.normal(cross(t[1] - t[0], t[2] - t[0])));
    return toWorld.point(t[0] + (t[1] - t[0]) * float(s) + (t[2] - t[0]) * float(r));
  }

 private:
  std::vector<std::array<Vec3f, 3>> tris_;
  std::vector<const Transform*> world_;
  std::vector<double> cdf_;
};

}  // namespace

double estimatedCells(const Scene& scene, float e0, float m, int level) {
  const double edge = double(e0) / (double(m) * std::exp2(double(level)));
  double cells = 0;
  for (const SceneNode& node : scene.nodes) {
    if (node.mesh < 0) continue;
    const Mesh& mesh = scene.meshes[node.mesh];
    size_t offset = 0;
    for (int n : mesh.faceVertexCounts) {
      double longest = 0;
      for (int k = 0; k < n; ++k) {
        const Vec3f a = node.world.point(mesh.positions[mesh.faceVertexIndices[offset + k]]);
        const Vec3f b = node.world.point(mesh.positions[mesh.faceVertexIndices[offset + (k + 1) % n]]);
        longest = std::max(longest, double(length(b - a)));
      }
      const double side = std::clamp(longest / edge, 1.0, 1024.0);
      cells += n == 4 ? side * side : n * std::max(1.0, side * side / 4);
      offset += n;
    }
  }
  return cells;
}

int finestAffordableLevel(const Scene& scene, float e0, float m, int maxCellsPerSide) {
  double longest = 0;
  for (const SceneNode& node : scene.nodes) {
    if (node.mesh < 0) continue;
    const Mesh& mesh = scene.meshes[node.mesh];
    size_t offset = 0;
    for (int n : mesh.faceVertexCounts) {
      for (int k = 0; k < n; ++k) {
        const Vec3f a = node.world.point(mesh.positions[mesh.faceVertexIndices[offset + k]]);
        const Vec3f b = node.world.point(mesh.positions[mesh.faceVertexIndices[offset + (k + 1) % n]]);
        longest = std::max(longest, double(length(b - a)));
      }
      offset += n;
    }
  }
  if (!(longest > 0)) return kMaxLevels - 1;
  // side = longest m 2^l / E_0 <= maxCellsPerSide.
  const int l = int(std::floor(std::log2(double(maxCellsPerSide) * e0 / (m * longest))));
  return std::clamp(l, 0, kMaxLevels - 1);
}

WatertightReport runWatertightExperiment(const Scene& scene, const WatertightExperiment& ex) {
  WatertightReport report;
  const CageSampler cage(scene);
  if (cage.empty()) throw Error("the scene has no surface with area to verify");
  const Bounds3f world = scene.bounds();
  const Vec3f centre = (world.lower + world.upper) * 0.5f;
  const float radius = 0.5f * length(world.diagonal());
  const int bands = std::clamp(ex.maxLevel, 0, kMaxLevels - 1) + 1;
  // About 30 rays per bundle: 9 lines, up to 2 rays from inside along each, 8 from the scout's chord.
  constexpr int kRaysPerBundle = 30;
  for (int level = 0; level < bands; ++level) {
    const int raysHere = ex.rays / bands + (level < ex.rays % bands ? 1 : 0);
    // Bundles until the band has shot its rays (a shape whose lines leave fewer rays from
    // inside, or none, takes more bundles), at most a bounded number of them.
    const int bundles = std::max(1, (raysHere + kRaysPerBundle - 1) / kRaysPerBundle);
    const int maxBundles = 16 * bundles + 64;
    // The engine's frame: when what the rays made outgrows the memory budget, the frame ends
    // (its lattices are freed) and the next chunk of bundles starts a new one.
    auto probePtr = std::make_unique<EngineProbe>(scene, ex.probe);
    if (!probePtr->enumerates()) throw Error("engine '{}' cannot enumerate its crossings", probePtr->engineName());
    report.engine = probePtr->engineName();
    int frames = 1;
    size_t peakBytes = 0;
    uint64_t micropolygons = 0;
    // Finer levels aim into a smaller part of the surface, from a narrower cone about its
    // inward normal there, so that the lattices the lines make (where they enter and leave)
    // stay within the budget.
    const double cells = estimatedCells(scene, probePtr->e0(), probePtr->micropolygonPixels(), level);
    const double share = ex.cellBudget > 0 ? std::min(1.0, ex.cellBudget / std::max(cells, 1.0)) : 1.0;
    Rng focusRng(ex.seed, 0xF0C05ull + uint64_t(level));
    Vec3f focusNormal;
    const Vec3f focus = cage.sample(focusRng, &focusNormal);
    const float focusRadius = float(std::sqrt(share)) * 2 * radius;
    const double coneAngle = share >= 1 ? M_PI : std::max(0.02, std::sqrt(share) * M_PI / 2);
    tbb::combinable<LevelCounts> sums;
    auto shotInBand = [&] {
      uint64_t n = 0;
      sums.combine_each([&](const LevelCounts& c) { n += c.scalarTotal().rays; });
      return n;
    };
    constexpr int kChunk = 16;
    // Chunks of at most kChunk bundles: the estimate first, then as many as the rays still
    // missing need at the rate the band's bundles have yielded so far.
    auto nextChunk = [&](int done, uint64_t shot) {
      if (done == 0) return std::min(bundles, kChunk);
      const double perBundle = std::max(1.0, double(shot) / done);
      const int want = int(std::ceil(double(uint64_t(raysHere) - shot) / perBundle));
      return std::clamp(want, 1, kChunk);
    };
    for (int chunk = 0, size = 0; chunk < maxBundles; chunk += size) {
    const uint64_t shotSoFar = shotInBand();
    if (shotSoFar >= uint64_t(raysHere)) break;
    size = std::min(nextChunk(chunk, shotSoFar), maxBundles - chunk);
    const EngineProbe& probe = *probePtr;
    tbb::parallel_for(chunk, chunk + size, [&](int b) {
      Rng u(ex.seed, uint64_t(level) << 40 | uint64_t(b));
      // The level at the aim: within the band's pair, a tenth of them right at its ends (the
      // windows' boundaries).
      double frac = u.uniform();
      if (b % 10 == 0) frac = (b / 10) % 2 ? 1 - 0x1p-16 : 0x1p-16;
      const float lambda = level == 0 ? 0.f : float(level - 1 + std::max(frac, 0x1p-20));
      Vec3f normal, aim = cage.sample(u, &normal);
      Vec3f d = u.sphere().toFloat();
      if (share < 1) {
        for (int tries = 0; tries < 64 && length(aim - focus) > focusRadius; ++tries) aim = cage.sample(u, &normal);
        if (length(aim - focus) > focusRadius) aim = focus, normal = focusNormal;
        d = u.cone(-focusNormal, coneAngle);
      }
      const float distance = length(aim - centre) + 1.5f * radius;
      LineRay scout;
      scout.ray = Ray{aim - d * distance, d};
      scout.diff = probe.differentialFor(scout.ray, distance, lambda);
      scout.targetLevel = lambda;
      std::vector<LineRay> lines = {scout};
      // The bundle: from the scout's origin at the micro-triangle it entered, with its beam.
      std::vector<SurfaceCrossing> x = probe.crossings(scout.ray, scout.diff);
      const SurfaceCrossing* entry = nullptr;
      for (const SurfaceCrossing& c : x)
        if (crossingSense(c, d, ex.orientation) == 1) { entry = &c; break; }
      // A line through a micro-vertex or micro-edge from outside may only touch a convex corner:
      // it must cross where it aims into the triangle (not grazing it), and rays from inside
      // (the scout's chord midpoint) aimed at the vertices and edges must get out there.
      std::vector<LineRay> fromInside;
      if (entry) {
        const SurfaceCrossing* exit = nullptr;
        for (const SurfaceCrossing& c : x)
          if (c.t > entry->t) { exit = &c; break; }
        std::vector<Vec3f> corners, interior;
        std::vector<std::array<double, 3>> interiorBarycentrics;  // of each interior aim
        if (entry->hasVertices) {
          const Vec3f* v = entry->vertex;
          double s = u.uniform(), r = u.uniform();
          if (s + r > 1) s = 1 - s, r = 1 - r;
          corners = {v[0], v[1], v[2], (v[0] + v[1]) * 0.5f, (v[1] + v[2]) * 0.5f, (v[2] + v[0]) * 0.5f};
          interior = {(v[0] + v[1] + v[2]) / 3.f, v[0] + (v[1] - v[0]) * float(s) + (v[2] - v[0]) * float(r)};
          interiorBarycentrics = {{1 / 3.0, 1 / 3.0, 1 / 3.0}, {1 - s - r, s, r}};
        } else {
          // No vertices from this engine: points around the scout's entry.
          const Vec3f hitPoint = scout.ray.origin + d * entry->t;
          for (int k = 0; k < 6; ++k) corners.push_back(hitPoint + u.sphere().toFloat() * (1e-3f * radius));
          interior = {hitPoint};
        }
        const float ln = length(entry->normal);
        const Vec3f n = ln > 0 ? entry->normal / ln : Vec3f(0.f);
        // The aims are world floats, and so are the lines' origins and directions: far from the
        // origin their rounding may move a line off the point it aims at by a few float spacings
        // there, and off the shape where the point lies near the triangle's edge (a silhouette
        // edge of the shape, say). A line must cross only where its aim lies well inside the
        // triangle: farther from each edge than 16 spacings.
        auto aimHolds = [&](size_t k) {
          if (!entry->hasVertices || k >= interiorBarycentrics.size()) return true;
          const Vec3f* v = entry->vertex;
          const float spacing = maxComponent(max(max(abs(v[0]), abs(v[1])), abs(v[2]))) * 0x1p-23f;
          const float opposite[3] = {length(v[2] - v[1]), length(v[0] - v[2]), length(v[1] - v[0])};
          for (int e = 0; e < 3; ++e) {
            const double altitude = opposite[e] > 0 ? ln / opposite[e] : 0.0;  // |normal| = 2 area
            if (!(interiorBarycentrics[k][e] * altitude > 16 * spacing)) return false;
          }
          return true;
        };
        // Lines from the scout's origin through the triangle's vertices and edges: convergent
        // rays meeting where micro-triangles meet.
        auto lineAt = [&](Vec3f target) {
          const Vec3f dir = target - scout.ray.origin;
          if (!(length(dir) > 0)) return;
          LineRay line;
          line.ray = Ray{scout.ray.origin, normalize(dir)};
          // The pinhole's beam: the same spread in every direction.
          Vec3f du, dv;
          coordinateSystem(line.ray.direction, &du, &dv);
          line.diff.dDirectionX = du * length(scout.diff.dDirectionX);
          line.diff.dDirectionY = dv * length(scout.diff.dDirectionY);
          line.targetLevel = lambda;
          lines.push_back(line);
        };
        // Lines through the triangle's interior that must cross it: parallel to the scout, from
        // the origin's foot on the scout's plane through the aim, with the scout's beam. Each
        // vertex projects onto them where it projects onto the scout, so they see the triangle
        // blended exactly as the scout saw it. (A line from the scout's origin sees its own
        // blend: a coarse beam moves the triangle by more than the aim's margin, and near a
        // silhouette (a cube's sharp corner) that line rightly crosses nothing.) The aim must lie
        // within the window where the scout crossed the triangle: a steep triangle entered in a
        // window's overlap may reach beyond it, where the line sees the next pair's blend (which
        // it may pass by).
        auto parallelLineAt = [&](Vec3f target, bool mustCross) {
          LineRay line = scout;
          const float along = dot(target - scout.ray.origin, d);
          line.ray.origin = target - d * along;
          line.mustCross = mustCross && std::abs(dot(n, d)) > 0.2f && along > entry->windowLo && along < entry->windowHi;
          lines.push_back(line);
        };
        for (size_t k = 0; k < interior.size(); ++k) parallelLineAt(interior[k], aimHolds(k));
        for (const Vec3f& t : corners) lineAt(t);
        // From the chord's midpoint, with the scout's beam there; only where the midpoint lies
        // well inside (other rays' blends move the surface a little): as far from the planes of
        // the entry and exit triangles as a perpendicular chord of 1e-2 radius would put it. (A
        // long chord of a scout grazing a face, its line nearly in the face's plane, has its
        // midpoint on that face: rays from there along the face may rightly cross nothing.)
        auto cosine = [&](const SurfaceCrossing& c) {
          const float len = length(c.normal);
          return len > 0 ? std::abs(dot(c.normal, d)) / len : 0.f;
        };
        if (exit && 0.5f * (exit->t - entry->t) * std::min(cosine(*entry), cosine(*exit)) > 0.5e-2f * radius) {
          const float tp = 0.5f * (entry->t + exit->t);
          const Vec3f origin = scout.ray.origin + d * tp;
          // Rounded to float the midpoint may leave the shape (far from the origin the spacing
          // is a large part of a short chord): confirmed along the scout's line both ways, as
          // shotsAlongLine confirms its origins, or left out and counted.
          RayDifferential beamHere = scout.diff;  // the scout's beam there: the same blend
          beamHere.dOriginX = scout.diff.dDirectionX * tp;
          beamHere.dOriginY = scout.diff.dDirectionY * tp;
          const int forward = depthAhead(probe.crossings(Ray{origin, d}, beamHere), d, ex.orientation);
          const char* why = originElsewhere(probe, origin, d, beamHere, ex.orientation, forward);
          if (why) {
            LevelCounts skipped;
            skipped.insideNotPlaced = 1;
            skipped.insideNotPlacedBecause[std::string(why) + ", a bundle's chord midpoint rounded to float"] = 1;
            sums.local().add(skipped);
          }
          for (int k = 0; k < int(corners.size()) + 2 && !why; ++k) {
            const Vec3f dir = k < int(corners.size()) ? corners[k] - origin : u.sphere().toFloat();
            if (!(length(dir) > 0)) continue;
            LineRay ray;
            ray.ray = Ray{origin, normalize(dir)};
            Vec3f du, dv;
            coordinateSystem(ray.ray.direction, &du, &dv);
            const float k0 = length(scout.diff.dDirectionX);
            ray.diff.dDirectionX = du * k0;
            ray.diff.dDirectionY = dv * k0;
            ray.diff.dOriginX = du * (k0 * tp);
            ray.diff.dOriginY = dv * (k0 * tp);
            ray.targetLevel = lambda;
            fromInside.push_back(ray);
          }
        }
      }
      LineCheckOptions o;
      o.orientation = ex.orientation;
      sums.local().add(checkLines(probe, lines, o));
      sums.local().add(checkFromInside(probe, fromInside, 1, o));
    });
    const size_t bytes = probePtr->memoryBytes();
    peakBytes = std::max(peakBytes, bytes);
    if (ex.memoryBudgetBytes > 0 && bytes > ex.memoryBudgetBytes && shotInBand() < uint64_t(raysHere)) {
      micropolygons += probePtr->finish().micropolygons;
      probePtr = std::make_unique<EngineProbe>(scene, ex.probe);
      ++frames;
    }
    }
    LevelCounts band;
    sums.combine_each([&](const LevelCounts& c) { band.add(c); });
    report.counts.add(band);
    micropolygons += probePtr->finish().micropolygons;
    report.perLevel.push_back({{"band_fine_level", level},
                               {"rays", band.scalarTotal().rays},
                               {"estimated_cells_whole_surface", cells},
                               {"surface_share_aimed_at", share},
                               {"frames", frames},
                               {"micropolygons_made", micropolygons},
                               {"peak_memory_bytes", peakBytes}});
  }
  return report;
}

}  // namespace razor::verify
