#include "razor/render/progressive_plan.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace razor {

namespace {

// The pass size aims this far below the target, so that a pass landing just above it (the
// estimate is itself noisy) does not cost one more.
constexpr double kAim = 0.95;
// A pass adds at most this many times the samples so far (progressive_plan.h: the film at most
// doubles, so that a prediction that errs is corrected before the target is passed by much).
constexpr double kMaxGrowth = 1;
// The camera terms' least share of the last pass's per-sample variance and of the mean seconds
// per sample: a fit that puts all of the noise or time in the rays (or the camera's
// below zero, from noise) would ask for unbounded counts.
constexpr double kCameraFloor = 0.05;
// A ray's marginal seconds, at least this share of its mean seconds (a fit from noisy timings
// could call rays free).
constexpr double kMarginalFloor = 0.1;
// Probes are worth their time when the rest of the render is at least this many times their
// samples: once, since a probe's samples stay in the image and, from one ray per knob, cost
// little more than the first pass's (a render that never probes keeps one ray per knob).
constexpr double kProbeWorth = 1;
// Other counts replace the last pass's only when the model predicts them this much cheaper.
constexpr double kSwitchMargin = 0.15;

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

bool varies(const std::vector<PassMeasure>& passes, size_t first, int RayCounts::*knob) {
  for (size_t i = first; i < passes.size(); ++i)
    if (passes[i].rays.*knob != passes[first].rays.*knob) return true;
  return false;
}

// Weighted least squares, by the normal equations (a handful of unknowns); false when the rows
// give no lever on some coefficient.
bool leastSquares(const std::vector<std::vector<double>>& rows, const std::vector<double>& values,
                  const std::vector<double>& weights, std::vector<double>* coefficients) {
  const size_t n = rows.empty() ? 0 : rows[0].size();
  std::vector<std::vector<double>> normal(n, std::vector<double>(n, 0));
  std::vector<double> rhs(n, 0);
  for (size_t r = 0; r < rows.size(); ++r)
    for (size_t i = 0; i < n; ++i) {
      for (size_t j = 0; j < n; ++j) normal[i][j] += weights[r] * rows[r][i] * rows[r][j];
      rhs[i] += weights[r] * rows[r][i] * values[r];
    }
  return n > 0 && solve(normal, rhs, coefficients);
}

// The film's relmse were its samples independent: the passes' per-sample variances combined
// with their weights, sum w^2 n v / (sum w n)^2.
double independentRelMse(const std::vector<PassMeasure>& passes) {
  double weighted = 0, squares = 0;
  for (const PassMeasure& p : passes) {
    weighted += p.weight * p.samples;
    squares += p.weight * p.weight * p.samples * p.variancePerSample();
  }
  return weighted > 0 ? squares / (weighted * weighted) : 0;
}

// The variance terms, by least squares over the passes, each weighted by its samples: the
// rays' in 1/s and 1/a, common to every pass, and a camera term per pass size (how finely a
// pass's samples cover the pixel changes the camera's noise, not the rays' at a hit), so the
// rays' terms come from passes of one size that differ in their counts (the probes). The
// model's camera term is the last pass's size's, less what the film gains over independent
// samples per sample (each half's positions are one stratified sequence across the passes,
// which a pass alone does not see and the film's estimate does): the camera's gain, since the
// rays' noise at a hit does not depend on where in the pixel the hit is.
void fitVariance(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse, SampleModel* model) {
  const bool shadow = varies(passes, 0, &RayCounts::shadow), ao = varies(passes, 0, &RayCounts::ao);
  std::vector<int> sizes;
  for (const PassMeasure& p : passes)
    if (std::find(sizes.begin(), sizes.end(), p.samples) == sizes.end()) sizes.push_back(p.samples);
  std::vector<std::vector<double>> rows;
  std::vector<double> values, weights, x;
  for (const PassMeasure& p : passes) {
    std::vector<double> r(sizes.size(), 0.0);
    r[size_t(std::find(sizes.begin(), sizes.end(), p.samples) - sizes.begin())] = 1;
    if (shadow) r.push_back(1.0 / p.rays.shadow);
    if (ao) r.push_back(1.0 / p.rays.ao);
    rows.push_back(r);
    values.push_back(p.variancePerSample());
    weights.push_back(p.samples);
  }
  const PassMeasure& last = passes.back();
  double camera = last.variancePerSample();  // no lever on the rays: all of the noise is the camera's
  if (leastSquares(rows, values, weights, &x)) {
    size_t k = sizes.size();
    model->shadow = shadow ? std::max(0.0, x[k++]) : 0;
    model->ao = ao ? std::max(0.0, x[k]) : 0;
    camera = x[size_t(std::find(sizes.begin(), sizes.end(), last.samples) - sizes.begin())];
  }
  const double gain = std::max(0.0, filmSamples * (independentRelMse(passes) - filmRelMse));
  model->camera = std::max(camera - gain, kCameraFloor * last.variancePerSample());
}

// One effect's seconds per sample against its count, alpha + beta count, over the passes after
// the first (a lazy engine builds most of what the frame needs in the first): beta is the
// marginal cost of a ray, alpha what a sample pays for the effect at any count (a light's
// batch, the packets' setup: more rays per point trace more coherently). A count no two of
// those passes differ in gives beta the mean cost per ray.
void fitEffect(const std::vector<PassMeasure>& passes, size_t first, int RayCounts::*knob,
               double PassMeasure::*share, double* alpha, double* beta) {
  std::vector<std::vector<double>> rows;
  std::vector<double> values, weights, x;
  double perRay = 0, weightSum = 0;
  for (size_t i = first; i < passes.size(); ++i) {
    const PassMeasure& p = passes[i];
    const double seconds = p.secondsPerSample() * (p.*share);
    rows.push_back({1.0, double(p.rays.*knob)});
    values.push_back(seconds);
    weights.push_back(p.samples);
    if (p.rays.*knob > 0) perRay += p.samples * seconds / (p.rays.*knob), weightSum += p.samples;
  }
  perRay = weightSum > 0 ? perRay / weightSum : 0;
  if (varies(passes, first, knob) && leastSquares(rows, values, weights, &x)) {
    *beta = std::max(x[1], kMarginalFloor * perRay);
    *alpha = x[0];
  } else {
    *beta = perRay;
    *alpha = 0;
  }
}

// The camera's seconds (all but the two effects, plus their alphas) and each ray's marginal
// seconds.
void fitSeconds(const std::vector<PassMeasure>& passes, SampleModel* model) {
  const size_t first = passes.size() > 1 ? 1 : 0;
  double rest = 0, total = 0, weights = 0;
  for (size_t i = first; i < passes.size(); ++i) {
    const PassMeasure& p = passes[i];
    rest += p.samples * p.secondsPerSample() * std::max(0.0, 1 - p.shadowShare - p.aoShare);
    total += p.samples * p.secondsPerSample();
    weights += p.samples;
  }
  if (weights <= 0) return;
  double shadowAlpha, aoAlpha;
  fitEffect(passes, first, &RayCounts::shadow, &PassMeasure::shadowShare, &shadowAlpha, &model->shadowSeconds);
  fitEffect(passes, first, &RayCounts::ao, &PassMeasure::aoShare, &aoAlpha, &model->aoSeconds);
  model->cameraSeconds = std::max(rest / weights + shadowAlpha + aoAlpha, kCameraFloor * total / weights);
}

}  // namespace

double SampleModel::variance(RayCounts r) const {
  return camera + (shadow > 0 && r.shadow > 0 ? shadow / r.shadow : 0) + (ao > 0 && r.ao > 0 ? ao / r.ao : 0);
}

double SampleModel::seconds(RayCounts r) const { return cameraSeconds + r.shadow * shadowSeconds + r.ao * aoSeconds; }

SampleModel fitSampleModel(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse) {
  SampleModel model;
  if (passes.empty()) return model;
  fitVariance(passes, filmSamples, filmRelMse, &model);
  fitSeconds(passes, &model);
  return model;
}

ProgressivePlan::ProgressivePlan(RayCounts start, bool shadowFree, bool aoFree, double targetRelMse)
    : shadowFree_(shadowFree && start.shadow > 0), aoFree_(aoFree && start.ao > 0), target_(targetRelMse) {
  // The first pass is the cheapest measurement there is: one ray per free knob. At the frame's
  // counts, two samples of a render with a loose target could already pass it by far (the
  // render then costs more and lands further from the target than it needs to); the probes and
  // the model raise the counts where that pays.
  start_ = start;
  if (shadowFree_) start_.shadow = 1;
  if (aoFree_) start_.ao = 1;
}

bool ProgressivePlan::nextProbe(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse,
                                RayCounts* probe) const {
  // Worth probing only when the rest of the render, by the 1/n law at the counts so far, is at
  // least the probes' samples: a render that is nearly there gains less from better counts
  // than the probes cost.
  int missing = 0;
  for (auto [free, knob] : {std::pair{shadowFree_, &RayCounts::shadow}, std::pair{aoFree_, &RayCounts::ao}})
    missing += free && !varies(passes, 0, knob);
  const double rest = filmSamples * (filmRelMse / target_ - 1);
  if (missing == 0 || rest <= kProbeWorth * missing * kFirstPassSamples) return false;
  // Twice the count (half where that passes the limit). A probe's samples stay in the image
  // with the weight of any other, so a probe with fewer rays, whose samples can be many times
  // noisier (a penumbra from one shadow ray), would cost the image more than it tells; more
  // rays cost time only, and twice, not four times, keeps that small (the probes are a large
  // share of a render that needs few samples). Toward more rays the 1/s law also holds better:
  // a sample's shadow rays are stratified on the light, which makes the noise of a few fall
  // faster than 1/s, so a probe at 1 would overstate what each added ray gains.
  const auto other = [](int count) { return count * 2 <= kMaxRays ? count * 2 : std::max(1, count / 2); };
  for (auto [free, knob] : {std::pair{shadowFree_, &RayCounts::shadow}, std::pair{aoFree_, &RayCounts::ao}}) {
    if (!free || varies(passes, 0, knob)) continue;
    *probe = passes.front().rays;  // the first pass's counts, the other knob's too
    probe->*knob = other(passes.front().rays.*knob);
    return true;
  }
  return false;
}

std::vector<int> ProgressivePlan::candidates(bool free, int start, const std::vector<PassMeasure>& passes,
                                             int RayCounts::*knob) const {
  if (!free || !varies(passes, 0, knob))  // not probed: no lever to move it by
    return {passes.empty() ? start : passes.front().rays.*knob};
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
  // The last pass's counts stay unless others are predicted clearly cheaper: the model is
  // refitted from noisy timings after every pass, and counts not rendered yet get a smaller
  // pass (next()), so flipping between near-equal counts would cost more than it gains.
  const RayCounts incumbent = passes.empty() ? start_ : passes.back().rays;
  const auto cost = [&](RayCounts r) { return model.variance(r) * model.seconds(r); };
  RayCounts best = incumbent;
  double bestCost = cost(incumbent) * (1 - kSwitchMargin);
  for (int s : candidates(shadowFree_, start_.shadow, passes, &RayCounts::shadow))
    for (int a : candidates(aoFree_, start_.ao, passes, &RayCounts::ao)) {
      const RayCounts r{s, a};
      if (cost(r) < bestCost) bestCost = cost(r), best = r;
    }
  return best;
}

double ProgressivePlan::combinedRelMse(double filmWeight, double filmRelMse, double variance, int samples) {
  const double v = std::max(variance, 1e-300), added = samples / v;  // samples of weight 1 / v
  return (filmWeight * filmWeight * filmRelMse + added) / ((filmWeight + added) * (filmWeight + added));
}

double ProgressivePlan::convergenceExcess(const std::vector<PassMeasure>& passes) {
  if (passes.size() < 2) return 0;
  const PassMeasure& last = passes.back();
  double n = 0, weight = 0;
  for (size_t i = 0; i + 1 < passes.size(); ++i) n += passes[i].samples, weight += passes[i].weight * passes[i].samples;
  const double m = last.samples, before = passes[passes.size() - 2].filmRelMse;
  // The last pass as merged, with its own weight: (W^2 E + w^2 m v) / (W + w m)^2.
  const double w = last.weight, added = w * m;
  const double independent = (weight * weight * before + w * added * last.variancePerSample()) /
                             ((weight + added) * (weight + added));
  if (!(independent > 0) || !(last.filmRelMse > 0)) return 0;
  return std::clamp(std::log(independent / last.filmRelMse) / std::log((n + m) / n), 0.0, 1.0);
}

double ProgressivePlan::predictedRelMse(const std::vector<PassMeasure>& passes, double filmRelMse, double variance,
                                        int samples, double excess) {
  double n = 0, weight = 0;
  for (const PassMeasure& p : passes) n += p.samples, weight += p.weight * p.samples;
  return combinedRelMse(weight, filmRelMse, variance, samples) * std::pow(n / (n + samples), excess);
}

int ProgressivePlan::samplesToAim(const std::vector<PassMeasure>& passes, double filmRelMse, double variance,
                                  double excess) const {
  int n = 0;
  for (const PassMeasure& p : passes) n += p.samples;
  const int most = 2 * int(std::ceil(std::max(2.0, kMaxGrowth * n) / 2));
  for (int m = 2; m < most; m += 2)
    if (predictedRelMse(passes, filmRelMse, variance, m, excess) <= kAim * target_) return m;
  return most;
}

ProgressivePlan::Step ProgressivePlan::next(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse,
                                            int room) const {
  const int limit = room / 2 * 2;
  if (passes.empty()) return {start_, std::min(kFirstPassSamples, limit)};
  RayCounts probe;
  if (nextProbe(passes, filmSamples, filmRelMse, &probe)) return {probe, std::min(kFirstPassSamples, limit)};
  const SampleModel model = fitSampleModel(passes, filmSamples, filmRelMse);
  const RayCounts rays = bestCounts(model, passes);
  // Counts a pass has had: that pass's measured variance. Counts none has had: the model's, for
  // half the samples it asks (the 1/s law extrapolates a sample's rays conservatively, since
  // stratified rays gain faster, so a whole pass could pass the target by far), then measured.
  const auto same = std::find_if(passes.rbegin(), passes.rend(), [&](const PassMeasure& p) { return p.rays == rays; });
  const double variance = varianceOf(model, passes, rays);
  const double excess = convergenceExcess(passes);
  int samples = samplesToAim(passes, filmRelMse, variance, excess);
  if (same == passes.rend()) samples = 2 * std::max(1, samples / 4);
  if (samples == kFirstPassSamples)
    return {lightestLanding(model, passes, filmRelMse, excess, rays, variance), std::min(samples, limit)};
  return {rays, std::min(samples, limit)};
}

double ProgressivePlan::varianceOf(const SampleModel& model, const std::vector<PassMeasure>& passes, RayCounts rays) {
  const auto same = std::find_if(passes.rbegin(), passes.rend(), [&](const PassMeasure& p) { return p.rays == rays; });
  return same != passes.rend() ? same->variancePerSample() : model.variance(rays);
}

RayCounts ProgressivePlan::lightestLanding(const SampleModel& model, const std::vector<PassMeasure>& passes,
                                           double filmRelMse, double excess, RayCounts rays, double variance) const {
  // The last pass: its fewest samples at the best counts reach the aim, perhaps by far (a pass
  // cannot be smaller than one sample per half). Fewer rays per sample then reach it for less:
  // the cheapest counts whose two samples are still predicted at the aim (the model's variance
  // for counts no pass has had; toward fewer rays the 1/s law understates their noise, so such
  // a pass may fall short and cost one more small pass, never an image further from the target).
  if (predictedRelMse(passes, filmRelMse, variance, kFirstPassSamples, excess) > kAim * target_) return rays;
  RayCounts best = rays;
  for (int s : candidates(shadowFree_, start_.shadow, passes, &RayCounts::shadow))
    for (int a : candidates(aoFree_, start_.ao, passes, &RayCounts::ao)) {
      const RayCounts r{s, a};
      if (model.seconds(r) < model.seconds(best) &&
          predictedRelMse(passes, filmRelMse, varianceOf(model, passes, r), kFirstPassSamples, excess) <= kAim * target_)
        best = r;
    }
  return best;
}

}  // namespace razor
