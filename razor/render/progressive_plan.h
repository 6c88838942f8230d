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
// and its cost, in seconds, is that of the camera ray and its shading plus each ray's:
//   seconds(s, a)  = cameraSeconds + s shadowSeconds + a aoSeconds.
// A render of n samples has relmse variance(s, a) / n in time n seconds(s, a): the counts that
// reach a target soonest minimise variance x seconds (the efficiency of splitting: Veach's
// thesis, 10.4.1; the optimum is s* = sqrt(shadow cameraSeconds / (camera shadowSeconds)), a*
// alike). The variance terms come from the passes' own estimates (each pass has two halves of
// its own, so it estimates its per-sample variance alone) fitted by least squares on the ray
// counts the passes had; the seconds from each pass's time split by the cycles its threads
// spent in soft shadows and AO (ThreadCounters::effectCycles).
//
// The passes. The first at the frame's counts, then one probe per free knob at a quarter of
// its count (four times it when the count is 1), so that the fit has a lever on each term; then
// every pass at the counts the model finds best, refitted after each, among powers of two
// within a factor 4 of the counts tried (the model extrapolates no further than that per pass).
// A pass's samples are what the target needs by the model (the film's error so far and the
// chosen counts' variance), aimed a little below it, at most three times the samples so far
// (passes grow geometrically, so their fixed cost is spread) and at least 2 (two stratified
// sets, one per half). Mixing passes of different counts keeps the image unbiased (each
// sample's expectation is the pixel's, whatever its counts) and the error estimate too: every
// pass puts half its samples in each half, so both halves have the same mix.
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

// The model fitted on the passes so far (at least one). A knob whose count no two passes differ
// in has its variance term folded into the camera's.
SampleModel fitSampleModel(const std::vector<PassMeasure>& passes);

class ProgressivePlan {
 public:
  static constexpr int kMaxRays = 64;  // per knob; beyond, a sample's rays outweigh its camera ray
  static constexpr int kFirstPassSamples = 2;
  // `start`: the frame's counts (scene, preset and options); a knob is free when the plan may
  // change it (its effect is on and the user did not give its count).
  ProgressivePlan(RayCounts start, bool shadowFree, bool aoFree, double targetRelMse);

  struct Step {
    RayCounts rays;
    int samples = 0;  // per pixel, even
  };
  // The next pass after `passes` (none: the first), whose film holds `filmSamples` per pixel
  // with estimated relmse `filmRelMse`, with room for `room` more samples per pixel (>= 2).
  Step next(const std::vector<PassMeasure>& passes, int filmSamples, double filmRelMse, int room) const;

  // The counts among the candidates that minimise the model's variance x seconds.
  RayCounts bestCounts(const SampleModel& model, const std::vector<PassMeasure>& passes) const;
  // Samples per pixel of counts of per-sample variance `variance` that bring a film of
  // `filmSamples` at `filmRelMse` to the aim (equal weights: (n^2 E + m v) / (n + m)^2).
  int samplesToAim(double variance, int filmSamples, double filmRelMse) const;

 private:
  // The probe that the passes still lack, if any.
  bool nextProbe(const std::vector<PassMeasure>& passes, RayCounts* probe) const;
  std::vector<int> candidates(bool free, int start, const std::vector<PassMeasure>& passes, int RayCounts::*knob) const;

  RayCounts start_;
  bool shadowFree_, aoFree_;
  double target_;
};

}  // namespace razor
