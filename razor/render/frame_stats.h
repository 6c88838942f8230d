// The frame loop's record of one frame (render/renderer.cpp): its wall times, the threads'
// counters, the engine's own record, and what the loop measured itself (NaN pixels, memory,
// the geometric error against a finer reference). The report (report.cpp) writes each part.
#pragma once

#include <vector>

#include "razor/accel/engine_stats.h"
#include "razor/core/stats.h"
#include "razor/render/error_estimate.h"
#include "razor/render/progressive_plan.h"

namespace razor {

struct FrameStats {
  int frame = 0;
  double timeTotal = 0, timeBuild = 0, timeTrace = 0, timeShade = 0;  // build: the engine's beginFrame
  // Of timeTrace, what a lazy engine spent building inside its queries (kD nodes, lattices and
  // the waits for them; 0 for engines that build everything in beginFrame): timeTrace minus it
  // is the traversal alone, the part comparable with an eager tracer's trace.
  double timeLazyBuild = 0;
  ThreadCounters counters;
  EngineStats engine;
  // --repeat-trace: the frame rendered a second time over what the first pass built (trace and
  // shade; build time = timeBuild + timeTrace + timeShade - timeRetrace, paper 5.3).
  double timeRetrace = -1;
  uint64_t peakMemoryBytes = 0;   // the process's peak resident set so far
  uint64_t nanPixels = 0;
  // Geometric error against a finer reference (render --geometric-error-probes; 0 probes: off).
  uint64_t geometricErrorProbes = 0, geometricErrorSilhouettes = 0;
  double geometricErrorMeanPixels = 0, geometricErrorP99Pixels = 0, geometricErrorMaxPixels = 0;
  int geometricErrorReferenceLevel = -1;
  // The same in the image's terms (render/geometric_error.h): the expected image's squared
  // difference from the reference surface's, over the probes' pixels.
  uint64_t geometricErrorRadianceProbes = 0;
  int geometricErrorRadianceSamples = 0;
  double geometricErrorMse = 0, geometricErrorRelMse = 0;
  int threads = 1;
  int samplesPerPixel = 0;  // what the frame took (a progressive render chooses it)
  // The image's sampling error estimated from its two halves (render/error_estimate.h), and
  // whether the halves were independent sample sets of one distribution (a progressive
  // render's: each half its own shifted (0,2)-sequence of positions; an estimate without bias)
  // or a checkerboard of one stratified set's strata (an estimate that errs high).
  SamplingErrorEstimate samplingError;
  bool halvesWholeSets = false;
  // A progressive render (RenderOptions::targetError > 0): its target, whether the estimate
  // reached it, and its passes.
  double targetRelMse = 0;
  bool targetReached = false;
  struct Pass {
    int samplesPerPixel = 0;  // so far, this pass included
    double seconds = 0, estimatedRelMse = 0;  // estimatedRelMse: the frame's image so far
    int samples = 0;          // this pass's own, per pixel
    RayCounts rays;           // this pass's shadow rays (per area light) and AO rays per sample
    double passRelMse = 0;    // this pass's samples alone (render/progressive_plan.h)
  };
  std::vector<Pass> passes;
};

}  // namespace razor
