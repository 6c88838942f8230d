#include "razor/render/progressive_plan.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace razor {

namespace {

// The pass size aims this far below the target, so that a pass landing just above it (the
// estimate is itself noisy) does not cost one more.
constexpr double kAim = 0.95;
// A pass adds at most this many times the samples so far.
constexpr double kMaxGrowth = 3;
// The camera term's least share of the smallest measured per-sample variance: a fit that puts
// every bit of the noise in the rays (or below zero, from noise) would ask for unbounded counts.
constexpr double kCameraFloor = 0.05;

// a x = b for a small dense system, by Gaussian elimination with partial pivoting; false when
// it is singular (the passes give no lever on some term).
bool solve(std::vector<std::vector<double>> a, std::vector<double> b, std::vector<double>* x) {
  const size_t n = b.size();
  double scale = 0;
  for (const std::vector<double>& row : a)
    for (double v : row) scale = std::max(scale, std::abs(v));
  for (size_t col = 0; col < n; ++col) {
    size_t pivot = col;
    for (size_t r = col + 1; r < n; ++r)
      if (std::abs(a[r][col]) > std::abs(a[pivot][col])) pivot = r;
    if (!(std::abs(a[pivot][col]) > 1e-12 * scale)) return false;
    std::swap(a[col], a[pivot]);
    std::swap(b[col], b[pivot]);
    for (size_t r = col + 1; r < n; ++r) {
      const double f = a[r][col] / a[col][col];
      for (size_t c = col; c < n; ++c) a[r][c] -= f * a[col][c];
      b[r] -= f * b[col];
    }
  }
  x->assign(n, 0);
  for (size_t r = n; r-- > 0;) {
    double s = b[r];
    for (size_t c = r + 1; c < n; ++c) s -= a[r][c] * (*x)[c];
    (*x)[r] = s / a[r][r];
  }
  return std::all_of(x->begin(), x->end(), [](double v) { return std::isfinite(v); });
}

bool varies(const std::vector<PassMeasure>& passes, int RayCounts::*knob) {
  return std::any_of(passes.begin(), passes.end(), [&](const PassMeasure& p) { return p.rays.*knob != passes[0].rays.*knob; });
}

// The variance terms by least squares, each pass weighted by its samples: columns 1, 1/s, 1/a
// (the last two only for knobs the passes varied).
void fitVariance(const std::vector<PassMeasure>& passes, SampleModel* model) {
  const bool shadow = varies(passes, &RayCounts::shadow), ao = varies(passes, &RayCounts::ao);
  const auto row = [&](const PassMeasure& p) {
    std::vector<double> r{1.0};
    if (shadow) r.push_back(1.0 / p.rays.shadow);
    if (ao) r.push_back(1.0 / p.rays.ao);
    return r;
  };
  const size_t n = 1 + size_t(shadow) + size_t(ao);
  std::vector<std::vector<double>> normal(n, std::vector<double>(n, 0));
  std::vector<double> rhs(n, 0), x;
  double smallest = std::numeric_limits<double>::infinity(), mean = 0, weights = 0;
  for (const PassMeasure& p : passes) {
    const std::vector<double> r = row(p);
    const double w = p.samples, v = p.variancePerSample();
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = 0; j < n; ++j) normal[i][j] += w * r[i] * r[j];
      rhs[i] += w * r[i] * v;
    }
    smallest = std::min(smallest, v);
    mean += w * v;
    weights += w;
  }
  if (!solve(normal, rhs, &x)) x.assign(n, 0), x[0] = mean / weights;  // no lever: the mean, all camera
  size_t k = 1;
  model->camera = std::max(x[0], kCameraFloor * std::max(0.0, smallest));
  model->shadow = shadow ? std::max(0.0, x[k++]) : 0;
  model->ao = ao ? std::max(0.0, x[k]) : 0;
}

// Seconds per sample and per ray, the passes' means weighted by their samples; the first pass
// is left out once there are others (a lazy engine builds most of what the frame needs in it).
void fitSeconds(const std::vector<PassMeasure>& passes, SampleModel* model) {
  const size_t first = passes.size() > 1 ? 1 : 0;
  double camera = 0, shadow = 0, ao = 0, weights = 0;
  for (size_t i = first; i < passes.size(); ++i) {
    const PassMeasure& p = passes[i];
    const double perSample = p.secondsPerSample(), w = p.samples;
    camera += w * perSample * std::max(0.0, 1 - p.shadowShare - p.aoShare);
    if (p.rays.shadow > 0) shadow += w * perSample * p.shadowShare / p.rays.shadow;
    if (p.rays.ao > 0) ao += w * perSample * p.aoShare / p.rays.ao;
    weights += w;
  }
  if (weights <= 0) return;
  model->cameraSeconds = camera / weights;
  model->shadowSeconds = shadow / weights;
  model->aoSeconds = ao / weights;
}

}  // namespace

double SampleModel::variance(RayCounts r) const {
  return camera + (shadow > 0 && r.shadow > 0 ? shadow / r.shadow : 0) + (ao > 0 && r.ao > 0 ? ao / r.ao : 0);
}

double SampleModel::seconds(RayCounts r) const { return cameraSeconds + r.shadow * shadowSeconds + r.ao * aoSeconds; }

SampleModel fitSampleModel(const std::vector<PassMeasure>& passes) {
  SampleModel model;
  if (passes.empty()) return model;
  fitVariance(passes, &model);
  fitSeconds(passes, &model);
  return model;
}

ProgressivePlan::ProgressivePlan(RayCounts start, bool shadowFree, bool aoFree, double targetRelMse)
    : start_(start), shadowFree_(shadowFree && start.shadow > 0), aoFree_(aoFree && start.ao > 0), target_(targetRelMse) {}

bool ProgressivePlan::nextProbe(const std::vector<PassMeasure>& passes, RayCounts* probe) const {
  // A quarter of the count: the lever of a fit in 1/s is the spread of 1/s, widest toward 1.
  const auto other = [](int count) { return count > 1 ? std::max(1, count / 4) : 4; };
  for (auto [free, knob] : {std::pair{shadowFree_, &RayCounts::shadow}, std::pair{aoFree_, &RayCounts::ao}}) {
    if (!free || varies(passes, knob)) continue;
    *probe = start_;
    probe->*knob = other(start_.*knob);
    return true;
  }
  return false;
}

std::vector<int> ProgressivePlan::candidates(bool free, int start, const std::vector<PassMeasure>& passes,
                                             int RayCounts::*knob) const {
  if (!free) return {start};
  int lo = start, hi = start;
  for (const PassMeasure& p : passes) lo = std::min(lo, p.rays.*knob), hi = std::max(hi, p.rays.*knob);
  lo = std::max(1, lo / 4), hi = std::min(kMaxRays, hi * 4);
  std::vector<int> out;
  for (int c = 1; c <= kMaxRays; c *= 2)
    if (c >= lo && c <= hi) out.push_back(c);
  for (const PassMeasure& p : passes)
    if (std::find(out.begin(), out.end(), p.rays.*knob) == out.end()) out.push_back(p.rays.*knob);
  return out;
}

RayCounts ProgressivePlan::bestCounts(const SampleModel& model, const std::vector<PassMeasure>& passes) const {
  RayCounts best = start_;
  double bestCost = std::numeric_limits<double>::infinity();
  for (int s : candidates(shadowFree_, start_.shadow, passes, &RayCounts::shadow))
    for (int a : candidates(aoFree_, start_.ao, passes, &RayCounts::ao)) {
      const RayCounts r{s, a};
      const double cost = model.variance(r) * model.seconds(r);
      if (cost < bestCost) bestCost = cost, best = r;
    }
  return best;
}

int ProgressivePlan::samplesToAim(double variance, int filmSamples, double filmRelMse) const {
  // x = n + m samples in all: aim x^2 - v x + (v n - S) >= 0 with S = n^2 E, past its larger
  // root (none: any pass reaches the aim).
  const double aim = kAim * target_, n = filmSamples, S = n * n * filmRelMse, v = std::max(0.0, variance);
  const double discriminant = v * v - 4 * aim * (v * n - S);
  const double total = discriminant > 0 ? (v + std::sqrt(discriminant)) / (2 * aim) : n;
  const double wanted = std::clamp(total - n, 2.0, std::max(2.0, kMaxGrowth * n));
  return 2 * int(std::ceil(wanted / 2));
}

ProgressivePlan::Step ProgressivePlan::next(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse,
                                            int room) const {
  const int limit = room / 2 * 2;
  if (passes.empty()) return {start_, std::min(kFirstPassSamples, limit)};
  RayCounts probe;
  if (nextProbe(passes, &probe)) return {probe, std::min(kFirstPassSamples, limit)};
  const SampleModel model = fitSampleModel(passes);
  const RayCounts rays = bestCounts(model, passes);
  return {rays, std::min(samplesToAim(model.variance(rays), filmSamples, filmRelMse), limit)};
}

}  // namespace razor
