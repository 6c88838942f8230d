// Geometric error as the camera sees it: how far the frame's surface lies from a much finer
// tessellation of the same scene, in pixels, measured along a grid of probe camera rays: the
// distance of each hit from the reference surface along the reference's normal, divided by the
// pixel footprint there. The reference: razor/accel/reference_surface.h. Used by the lod_accuracy
// experiment to put geometric accuracy beside frame time, for any engine (Razor's or Embree's).
//
// And in the image's terms (issue 18), beside the sampling error: at each probe's pixel, S
// jittered samples shaded twice, on the frame's engine and on the reference, with the same
// random numbers (so that the two differ by the geometry and what it moves: hits, normals,
// shadows, never by the samples), d_s = L_frame - L_reference per channel. The level of
// detail's error in the expected image is the bias E[d]; with dbar the mean of the S
// differences and s^2 their variance, dbar^2 - s^2 / S estimates E[d]^2 without bias, and
//   geometric relmse = mean over probes and channels of (dbar^2 - s^2 / S) / (Lref^2 + eps),
// the relmse of render/error_estimate.h for the expected image against the reference's (Lref
// the reference samples' mean). Unbiased, so it can come out a little below 0 where the
// geometric error is none (a flat surface at any level).
#pragma once

#include <cstdint>
#include <functional>

#include "razor/accel/accelerator.h"
#include "razor/scene/scene.h"
#include "razor/shade/integrator.h"

namespace razor {

struct GeometricError {
  uint64_t probes = 0;           // probe rays that hit both surfaces
  uint64_t silhouetteMisses = 0;  // probes that hit one surface only (a silhouette moved)
  double meanPixels = 0;         // mean |(p - p_ref) . n_ref| / pixel footprint at the hit
  double p99Pixels = 0;
  double maxPixels = 0;
  int referenceLevel = -1;
  // In the image's terms (RadianceProbes given): probes shaded, samples per probe, and the
  // expected image's squared difference from the reference's, absolute and relative.
  uint64_t radianceProbes = 0;
  int radianceSamples = 0;
  double mse = 0, relmse = 0;
};

// What the image-terms measurement shades with: the frame's integrator (on the frame's engine)
// and the settings to shade the reference surface with (the same), S samples per probe.
struct RadianceProbes {
  const Integrator* frame = nullptr;
  EffectSet effects;
  ShadingSettings shading;
  int samples = 8;
  uint64_t seed = 0;
};

// `engine` is the frame's engine, ready to trace; `cameraRay(px, py, ...)` makes the camera ray
// through a film position; `probesPerSide`^2 probes at pixel centres; `radiance`, when given,
// adds the measurement in the image's terms.
GeometricError measureGeometricError(const Scene& scene, const Accelerator& engine, int width, int height,
                                     float micropolygonPixels,
                                     const std::function<void(float, float, Ray*, RayDifferential*)>& cameraRay,
                                     int probesPerSide, bool displacement, const RadianceProbes* radiance = nullptr);

}  // namespace razor
