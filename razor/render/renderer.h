// The frame loop: animate the persistent scene graph, start the variant's engine on the frame
// (FrameEngine: what it builds up front and what rays build lazily), render tiles over a thread
// pool, collect the statistics and discard what was built. Random numbers are keyed by
// (pixel, sample, dimension), so the image is bit-identical for every thread count.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>

#include "razor/accel/frame_engine.h"
#include "razor/core/stats.h"
#include "razor/render/frame_stats.h"
#include "razor/render/image.h"
#include "razor/render/quality.h"
#include "razor/render/sample_film.h"
#include "razor/scene/effects.h"
#include "razor/scene/scene.h"

namespace razor {

inline constexpr int kMaxSamplesPerPixel = 65536;

struct RenderOptions {
  int threads = 0;          // 0: every core
  std::string quality;      // empty: the scene's setting
  int samplesPerPixel = 0;  // 0: the scene's film, else the preset
  int width = 0, height = 0;  // 0: the scene's film
  uint64_t seed = 0;
  bool progress = false;    // a progress bar on stderr for renders over a second
  float micropolygonPixels = 0;  // > 0: the micropolygon edge target, over the scene and preset
  // Set: rays per sample (per area light) over the scene and preset; 0 casts none, switching
  // soft shadows (area lights) or ambient occlusion off.
  std::optional<int> shadowRays, aoRays;
  int geometricErrorProbes = 0;  // > 0: measure geometric error with N x N probes (lod_accuracy)
  // With geometricErrorProbes: jittered samples per probe shaded on the frame's engine and on
  // the reference, for the geometric error in the image's terms (render/geometric_error.h).
  int geometricErrorSamples = 8;
  // Render each frame's pixels a second time before its engine discards what the first pass
  // built; the second pass's time is FrameStats::timeRetrace (build ablation, paper 5.3).
  bool repeatTrace = false;
  // A window of the frame, in pixels (x, y, width, height); width 0: the whole frame. The camera
  // and the level of detail stay those of the whole frame; the image holds the window only.
  std::array<int, 4> crop{0, 0, 0, 0};
  // Trace each sample's camera rays of a 4x4-pixel block as one packet (Accelerator::
  // intersectPacket) instead of pixel by pixel; the image is the same. Unset: the variant's
  // choice (on where it traces ray packets: all but variants/single_ray).
  std::optional<bool> cameraPackets;
  // > 0: the lanes of the engine's ray packets (FrameContext::packetWidth: 4, 8 or 16; 1: every
  // ray alone), over the variant's; for tests of packets in any build.
  int packetWidth = 0;
  // > 0: render each frame progressively until its estimated sampling error, relmse
  // (render/error_estimate.h), is at most this (render --target-error): passes add samples per
  // pixel, half to each half (Renderer::renderToTarget), and choose how many and at
  // which shadow and AO ray counts (render/progressive_plan.h); samplesPerPixel and the scene's
  // and preset's samples are not used, their ray counts are where the choice starts. A count
  // given here (shadowRays, aoRays) stays as given; the micropolygon size stays as set.
  double targetError = 0;
  // Progressive renders: called after every pass with the frame's record so far (its last
  // entry of passes is that pass; the progress line of render --target-error).
  std::function<void(const FrameStats&)> onPass;
  bool keepHalves = false;       // FrameResult::halves: the two half images (render --half-images)
  bool keepErrorImage = false;   // FrameResult::errorImage (render --error-image)
};

// What a frame's settings came to, after the scene, the preset and the options.
struct ResolvedSettings {
  const QualityPreset* quality = nullptr;
  int width = 0, height = 0, samplesPerPixel = 1, threads = 1;
  int cropX = 0, cropY = 0, cropWidth = 0, cropHeight = 0;  // the pixels rendered
  int shadowRays = 1, aoRays = 1;  // 0: that effect is off
  float micropolygonPixels = 4;
  EffectSet effects;
  std::string engine;  // the visibility engine of this variant
  bool cameraPackets = false;  // camera rays traced in blocks of pixels (RenderOptions::cameraPackets)
};

struct FrameResult {
  Image image;
  FrameStats stats;
  std::array<Image, 2> halves;  // RenderOptions::keepHalves: each half's mean (error_estimate.h)
  Image errorImage;             // RenderOptions::keepErrorImage: each pixel's estimated relmse
};

class PinholeCamera;
// What the renderer tells its engine about a frame seen by `camera` (the camera must outlive
// the context: its level-of-detail callbacks read it); also for tools that trace a frame's rays
// themselves (razor/verify). `packetWidth` 0: the variant's.
FrameContext cameraFrameContext(const PinholeCamera& camera, const ResolvedSettings& settings, int packetWidth = 0);

class Renderer {
 public:
  Renderer(Scene& scene, const RenderOptions& options);  // throws razor::Error on bad options
  ~Renderer();
  FrameResult render(int frame);
  const ResolvedSettings& settings() const { return settings_; }

 private:
  // The samples [begin, end) of every pixel, in stratified sets of setSize samples (end - begin
  // a multiple of it); or, `sequence`, a progressive render's pass: half the samples to each
  // half, whose pixel positions continue that half's (0,2)-sequence (PixelSampler::perHalf).
  struct SampleRange {
    int begin, end, setSize;
    bool sequence = false;
  };
  // Adds the range's samples of every pixel of the crop window to `film`.
  void renderTiles(const class Integrator& integrator, const class PinholeCamera& camera, int frame, SampleRange range,
                   SampleFilm* film, ThreadCounters* counters);
  // Passes into `film` (`renderPass(begin, samples, rays, passFilm, counters)` renders one: the
  // samples [begin, begin + samples), half to each half, at those ray counts into a film of the
  // pass's own, merged with its weight) until its estimated relmse reaches the target or the
  // samples per pixel their limit; ProgressivePlan chooses each pass.
  using RenderPass = std::function<void(int, int, RayCounts, SampleFilm*, ThreadCounters*)>;
  void renderToTarget(const RenderPass& renderPass, SampleFilm* film, FrameStats* stats) const;

  Scene& scene_;
  RenderOptions options_;
  ResolvedSettings settings_;
  std::unique_ptr<FrameEngine> engine_;
};

}  // namespace razor
