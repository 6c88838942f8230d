// The frame loop's record of one frame (render/renderer.cpp): its wall times, the threads'
// counters, the engine's own record, and what the loop measured itself (NaN pixels, memory,
// the geometric error against a finer reference). The report (report.cpp) writes each part.
#pragma once

#include "razor/accel/engine_stats.h"
#include "razor/core/stats.h"

namespace razor {

struct FrameStats {
  int frame = 0;
  double timeTotal = 0, timeBuild = 0, timeTrace = 0, timeShade = 0;  // build: the engine's beginFrame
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
  int threads = 1;
};

}  // namespace razor
