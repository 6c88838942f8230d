// How a progressive render (render --target-error, Renderer::renderToTarget) spends its next
// pass: the shadow and AO rays per sample, and the samples per pixel. Everything it decides on
// is measured during the render, pass by pass; nothing is tuned to a scene.
//
// The model. A pixel sample's estimate of the pixel's radiance has a variance (in relmse units,
// error_estimate.h) that splits by where its randomness comes from (the law of total variance
// over the camera ray, then the rays spawned at its hit): the camera ray's own (its position in
// the pixel, the lens, the texture and geometry it lands on), the shadow rays' (per area light,
// a mean over s of them) and the AO rays' (a mean over a of them):
//   variance(s, a) = camera + shadow / s + ao / a
// and its cost, in seconds, is what the camera ray, its shading and the effects' fixed parts
// cost, plus each ray's marginal cost:
//   seconds(s, a)  = cameraSeconds + s shadowSeconds + a aoSeconds.
// n samples reach relmse variance(s, a) / n in time n seconds(s, a): the counts that reach a
// target soonest minimise variance x seconds (the efficiency of splitting: Veach's thesis,
// 10.4.1; the optimum is s* = sqrt(shadow cameraSeconds / (camera shadowSeconds)), a* alike).
//   Ray terms: each pass renders into a film of its own, whose halves estimate its samples'
//     variance alone; a least-squares fit over the passes in 1/s and 1/a, with a camera term
//     per pass size (how finely a pass covers the pixel changes the camera's noise only).
//   Camera term: the frame's film's per-sample variance, n E, less the rays' share; the film
//     sees what a pass alone does not, the stratification of each half's positions across the
//     passes (one (0,2)-sequence per half, core/sobol02.h).
//   Seconds: each pass's time split by its threads' cycles in soft shadows and in AO
//     (ThreadCounters::effectCycles); per effect a line alpha + beta count over the passes
//     after the first (whose time holds a lazy engine's builds), beta the marginal cost.
//
// The passes. The first at one ray per free knob (the cheapest measurement: at the frame's
// counts two samples can pass a loose target by far); then, where the rest of the render (by
// the 1/n law) is at least their samples, one probe per free knob at twice its count (more rays
// cost time only, fewer could add much noise to the image), so that the fit has a lever on
// each term (a knob not probed keeps its count); then every pass at the counts the model
// finds best (the last pass's unless others are 15% cheaper: the fit is noisy), refitted after
// each, among powers of two within a factor 4 of the counts tried
// (no further extrapolation per pass) and up to kMaxRays. A pass's samples are the fewest the
// model predicts reach 0.95 of the target: the film's error so far, the chosen counts'
// variance, and how much faster than 1/n the film's error fell over the last pass (its
// stratification across passes); at least 2 (one per half), at most the samples so far (the
// film at most doubles per pass, so that a prediction that errs is corrected before the
// target is passed by much; passes still grow geometrically, which spreads their fixed cost).
// A pass whose fewest samples would pass the aim (the last) takes the cheapest counts whose
// two samples still reach it, so that a loose target is not passed by far.
// Mixing passes of different counts keeps the image unbiased (each sample's expectation is the
// pixel's, whatever its counts) and the error estimate too: every pass puts half its samples
// in each half, so both halves have the same mix.
#pragma once

#include <vector>

namespace razor {

struct RayCounts {
  int shadow = 0, ao = 0;  // per sample (shadow rays: per area light); 0: that effect is off
  bool operator==(const RayCounts&) const = default;
};

// What one pass of a progressive render measured.
struct PassMeasure {
  RayCounts rays;
  int samples = 0;      // per pixel, in this pass
  double relmse = 0;    // this pass's samples alone, relative to the frame's image so far
  double seconds = 0;   // its tiles' wall time
  double filmRelMse = 0;  // the frame's film's estimate after this pass
  // Its samples' weight in the film: 1 / their per-sample variance (inverse-variance weights,
  // so that a noisy pass, a probe's or the first, does not hold the image back).
  double weight = 1;
  double shadowShare = 0, aoShare = 0;  // of its threads' busy cycles, in soft shadows and in AO
  double variancePerSample() const { return relmse * samples; }
  double secondsPerSample() const { return samples > 0 ? seconds / samples : 0; }
};

// The model above, per sample.
struct SampleModel {
  double camera = 0, shadow = 0, ao = 0;                     // variance terms
  double cameraSeconds = 0, shadowSeconds = 0, aoSeconds = 0;  // seconds per sample, per ray
  double variance(RayCounts r) const;
  double seconds(RayCounts r) const;
};

// The model fitted on the passes so far (at least one), whose film holds `filmSamples` per pixel
// at estimated relmse `filmRelMse`. A knob whose count no two passes differ in has its variance
// term folded into the camera's.
SampleModel fitSampleModel(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse);

class ProgressivePlan {
 public:
  static constexpr int kMaxRays = 64;  // per knob; beyond, a sample's rays outweigh its camera ray
  static constexpr int kFirstPassSamples = 2;
  // `start`: the frame's counts (scene, preset and options); a knob is free when the plan may
  // change it (its effect is on and the user did not give its count). The first pass has the
  // fixed knobs' counts and one ray per free knob.
  ProgressivePlan(RayCounts start, bool shadowFree, bool aoFree, double targetRelMse);

  struct Step {
    RayCounts rays;
    int samples = 0;  // per pixel, even
  };
  // The next pass after `passes` (none: the first), whose film holds `filmSamples` per pixel
  // with estimated relmse `filmRelMse`, with room for `room` more samples per pixel (>= 2).
  Step next(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse, int room) const;

  // The counts among the candidates that minimise the model's variance x seconds; the last
  // pass's unless others are predicted at least 15% cheaper.
  RayCounts bestCounts(const SampleModel& model, const std::vector<PassMeasure>& passes) const;
  // The relmse of a film of weight `filmWeight` (sum of w n) at `filmRelMse` and `samples` more
  // of per-sample variance `variance` with weight 1 / variance: (W^2 E + m / v) / (W + m / v)^2.
  static double combinedRelMse(double filmWeight, double filmRelMse, double variance, int samples);
  // The film's relmse after `samples` more of per-sample variance `variance`, when the film of
  // `passes` is at `filmRelMse`: combinedRelMse for independent samples, times (n / (n + m))^excess
  // for what stratification across the passes adds (each half's positions one sequence: the
  // film's error falls as n^-(1 + excess)).
  static double predictedRelMse(const std::vector<PassMeasure>& passes, double filmRelMse, double variance,
                                int samples, double excess);
  // How much faster than independent samples the film's error fell over the last pass (excess:
  // 0..1): the exponent by which its estimate came out below their prediction.
  static double convergenceExcess(const std::vector<PassMeasure>& passes);
  // The fewest even samples (2 at least, the film's at most) whose predicted relmse is at the
  // aim, 0.95 of the target.
  int samplesToAim(const std::vector<PassMeasure>& passes, double filmRelMse, double variance, double excess) const;

  // A pass's per-sample variance at `rays`: the last pass's at those counts, else the model's.
  static double varianceOf(const SampleModel& model, const std::vector<PassMeasure>& passes, RayCounts rays);
  // The counts for a pass of the fewest samples: `rays` (per-sample `variance`) unless that
  // passes the aim, else the cheapest counts the model predicts still reach it.
  RayCounts lightestLanding(const SampleModel& model, const std::vector<PassMeasure>& passes, double filmRelMse,
                            double excess, RayCounts rays, double variance) const;

 private:
  // The probe that the passes still lack, if any.
  bool nextProbe(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse, RayCounts* probe) const;
  std::vector<int> candidates(bool free, int start, const std::vector<PassMeasure>& passes, int RayCounts::*knob) const;

  RayCounts start_;  // the first pass's counts
  bool shadowFree_, aoFree_;
  double target_;
};

}  // namespace razor
