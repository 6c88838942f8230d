#include "razor/render/renderer.h"

#include <pmmintrin.h>
#include <tbb/blocked_range.h>
#include <tbb/enumerable_thread_specific.h>
#include <tbb/global_control.h>
#include <tbb/parallel_for.h>
#include <tbb/task_arena.h>
#include <unistd.h>
#include <xmmintrin.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <optional>
#include <thread>
#include <utility>

#include "razor/accel/engine_factory.h"
#include "razor/core/error.h"
#include "razor/core/rng.h"
#include "razor/core/sobol02.h"
#include "razor/render/camera.h"
#include "razor/render/geometric_error.h"
#include "razor/render/progressive_plan.h"
#include "razor/shade/integrator.h"

namespace razor {

namespace {

constexpr int kTileSize = 16;

// Denormals slow float code by orders of magnitude and change nothing visible (Embree asks for
// this in every rendering thread).
void enableFlushToZero() {
  _MM_SET_FLUSH_ZERO_MODE(_MM_FLUSH_ZERO_ON);
  _MM_SET_DENORMALS_ZERO_MODE(_MM_DENORMALS_ZERO_ON);
}

// Prints a progress bar to stderr once the render has run for a second.
class ProgressBar {
 public:
  ProgressBar(bool enabled, int total) : total_(total) {
    if (enabled && isatty(STDERR_FILENO)) thread_ = std::thread([this] { run(); });
  }
  ~ProgressBar() {
    done_ = true;
    if (thread_.joinable()) {
      thread_.join();
      if (shown_) std::fprintf(stderr, "\r%60s\r", "");
    }
  }
  void step() { ++count_; }

 private:
  void run() {
    Stopwatch clock;
    while (!done_) {
      std::this_thread::sleep_for(std::chrono::milliseconds(100));
      if (clock.seconds() < 1 || done_) continue;
      shown_ = true;
      const float f = float(count_) / std::max(1, total_);
      const int bars = int(f * 40);
      std::fprintf(stderr, "\r[%-40s] %3d%% %.1fs", std::string(bars, '#').c_str(), int(f * 100), clock.seconds());
      std::fflush(stderr);
    }
  }
  std::atomic<int> count_{0};
  std::atomic<bool> done_{false};
  bool shown_ = false;
  int total_;
  std::thread thread_;
};

// What every pixel sample of a frame shares. Its random numbers are keyed by (pixel of the
// whole frame, sample, frame), and its camera ray takes the stream's first draws.
struct PixelSampler {
  const PinholeCamera& camera;
  int frameWidth;
  // The pass's samples, from firstSample on, come in sets of strataX * strataY, each set
  // stratified on this grid.
  int firstSample;
  int strataX, strataY;
  bool depthOfField;     // a lens sample per (pixel, sample)
  uint64_t frameSeed;
  // > 0: a progressive render's pass (Renderer::renderToTarget), which gives each half this many
  // samples, its first perHalf to half 0, and whose pixel positions continue each half's own
  // shifted (0,2)-sequence (core/sobol02.h) from halfStart, the samples each half had before;
  // the strata above are then not used. So the samples so far stay stratified however the
  // passes split them, and the halves, two sequences with independent shifts, stay independent.
  int perHalf = 0, halfStart = 0;

  int stratum(int s) const { return (s - firstSample) % (strataX * strataY); }
  // The half sample s belongs to (render/error_estimate.h): a checkerboard over the strata of
  // its stratified set, flipped from one set to the next, so that in two consecutive sets each
  // half takes every stratum once and is itself a whole stratified set. A checkerboard, not
  // the first and second half of the strata, so that within one set both halves still cover
  // the whole pixel.
  int half(int s) const {
    if (perHalf > 0) return (s - firstSample) / perHalf;
    const int k = stratum(s), set = (s - firstSample) / (strataX * strataY);
    return (k % strataX + k / strataX + set) & 1;
  }

  SampleStream stream(int x, int y, int s) const {
    return SampleStream(uint32_t(y) * uint32_t(frameWidth) + uint32_t(x), uint32_t(s), frameSeed);
  }
  // Pixel (x, y)'s camera ray of sample s: its position in the sample's stratum (or its half's
  // sequence), then the lens. The stream's two jitter draws are taken either way, so that the
  // lens and shading draw the same dimensions in both.
  void cameraRay(int x, int y, int s, SampleStream& stream, Ray* ray, RayDifferential* diff) const {
    const float jx = stream.next(), jy = stream.next();
    float fx, fy;
    if (perHalf > 0) {
      const int h = half(s);
      const uint64_t shift = mix64(frameSeed ^ mix64((uint64_t(y) * uint64_t(frameWidth) + uint64_t(x)) * 2 + uint64_t(h)));
      Sobol02::sample(uint32_t(halfStart + (s - firstSample) % perHalf), uint32_t(shift), uint32_t(shift >> 32), &fx, &fy);
    } else {
      Stratified2D::sample(uint32_t(stratum(s)), strataX, strataY, jx, jy, &fx, &fy);
    }
    if (depthOfField) {
      const float lu = stream.next(), lv = stream.next();
      camera.generate(x + fx, y + fy, lu, lv, ray, diff);
    } else {
      camera.generate(x + fx, y + fy, ray, diff);
    }
  }
};

// Pixels [x0, x1) x [y0, y1) of the whole frame.
struct PixelRect {
  int x0, y0, x1, y1;
};

// Camera packets: the pixels of a block, row by row, are the lanes of one packet.
constexpr int kBlockSize = 4;
static_assert(kTileSize % kBlockSize == 0, "blocks tile a tile");

// One pixel's samples of a pass: their sum, and each half's.
struct PixelSums {
  Vec3f all{0.f}, half[2] = {Vec3f(0.f), Vec3f(0.f)};
  void add(int whichHalf, Vec3f sample) {
    all += sample;
    half[whichHalf] += sample;
  }
};

// Renders the samples [sampleBegin, sampleEnd) of pixels of the crop window (its top left
// corner: left, top) into its film, pixel by pixel or block by block; both give the same
// film, sample for sample.
struct WindowRenderer {
  const Integrator& integrator;
  const PixelSampler& sampler;
  int sampleBegin, sampleEnd;
  SampleFilm* film;
  int left, top;

  void store(int x, int y, const PixelSums& sums) const {
    film->add(x - left, y - top, sums.all, sums.half[0], sums.half[1]);
  }

  // Each sample's camera ray traced and shaded alone.
  void renderPixels(PixelRect rect, ThreadCounters& counters) const {
    for (int y = rect.y0; y < rect.y1; ++y)
      for (int x = rect.x0; x < rect.x1; ++x) {
        PixelSums sums;
        for (int s = sampleBegin; s < sampleEnd; ++s) {
          SampleStream stream = sampler.stream(x, y, s);
          Ray ray;
          RayDifferential diff;
          sampler.cameraRay(x, y, s, stream, &ray, &diff);
          sums.add(sampler.half(s), integrator.radiance(ray, diff, stream, counters));
        }
        store(x, y, sums);
      }
  }

  // The tile's blocks of kBlockSize x kBlockSize pixels (partial at the window's edges).
  void renderBlocks(PixelRect tile, ThreadCounters& counters) const {
    for (int y = tile.y0; y < tile.y1; y += kBlockSize)
      for (int x = tile.x0; x < tile.x1; x += kBlockSize)
        renderBlock({x, y, std::min(x + kBlockSize, tile.x1), std::min(y + kBlockSize, tile.y1)}, counters);
  }

  // Per sample, the block's camera rays traced as one packet, then its hits shaded together
  // (their shadow and AO rays in shared packets), each with the pixel's stream continuing after
  // the camera ray's draws.
  void renderBlock(PixelRect block, ThreadCounters& counters) const {
    constexpr int kLanes = kBlockSize * kBlockSize;
    const int width = block.x1 - block.x0, count = width * (block.y1 - block.y0);
    PixelSums sums[kLanes];
    for (int s = sampleBegin; s < sampleEnd; ++s) {
      std::optional<SampleStream> streams[kLanes];  // a stream has no empty state
      Ray rays[kLanes];
      RayDifferential diffs[kLanes];
      for (int k = 0; k < count; ++k) {
        const int x = block.x0 + k % width, y = block.y0 + k / width;
        streams[k].emplace(sampler.stream(x, y, s));
        sampler.cameraRay(x, y, s, *streams[k], &rays[k], &diffs[k]);
      }
      SurfaceHit hits[kLanes];
      bool found[kLanes];
      integrator.traceCameraRays(rays, diffs, count, hits, found, counters);
      const SurfaceHit* hitOf[kLanes];
      SampleStream* streamOf[kLanes];
      for (int k = 0; k < count; ++k) hitOf[k] = found[k] ? &hits[k] : nullptr, streamOf[k] = &*streams[k];
      Vec3f radiance[kLanes];
      integrator.shade(count, rays, diffs, hitOf, streamOf, counters, radiance);
      for (int k = 0; k < count; ++k) sums[k].add(sampler.half(s), radiance[k]);
    }
    for (int k = 0; k < count; ++k) store(block.x0 + k % width, block.y0 + k / width, sums[k]);
  }
};

// A progressive render's pass's weight in the frame's film: 1 / its samples' per-sample variance
// (inverse-variance weights, so that a noisy pass, the first or a probe, does not hold the image
// back), from its own estimate `passError` against the film's image so far; both halves take
// it. A weight is one number for the whole image, so its dependence on any one pixel's samples,
// the only way it could bias that pixel, is of the order of 1 / pixels.
double passWeight(const Image& passError, const SampleFilm& pass, const SampleFilm& film) {
  const double variance = relativeMeanSquare(passError, film.samples > 0 ? film.image() : pass.image()) * pass.samples;
  return variance > 0 ? 1 / variance : 1;
}

// What a progressive render's pass measured besides its error: its time, split by its threads'
// cycles in soft shadows and AO.
PassMeasure measurePass(const ProgressivePlan::Step& step, double seconds, const ThreadCounters& counters) {
  PassMeasure m;
  m.rays = step.rays;
  m.samples = step.samples;
  m.seconds = seconds;
  const double busy = double(counters.busyCycles);
  if (busy > 0) {
    m.shadowShare = double(counters.effectCycles[size_t(EffectTimer::SoftShadows)]) / busy;
    m.aoShare = double(counters.effectCycles[size_t(EffectTimer::AmbientOcclusion)]) / busy;
  }
  return m;
}

}  // namespace

FrameContext cameraFrameContext(const PinholeCamera& camera, const ResolvedSettings& settings, int packetWidth) {
  FrameContext context;
  context.width = settings.width;
  context.height = settings.height;
  context.micropolygonPixels = settings.micropolygonPixels;
  context.displacement = settings.effects.displacement;
  context.threads = settings.threads;
  context.packetWidth = packetWidth;
  const float mp = settings.micropolygonPixels;
  context.edgeTarget = [&camera, mp](const Bounds3f& region) { return mp * camera.pixelWidthNear(region); };
  context.cameraRay = [&camera](float px, float py, Ray* ray, RayDifferential* diff) { camera.generate(px, py, ray, diff); };
  return context;
}

Renderer::Renderer(Scene& scene, const RenderOptions& options) : scene_(scene), options_(options) {
  settings_.quality = &qualityPreset(options.quality.empty() ? scene.settings.quality : options.quality);
  const QualityPreset& q = *settings_.quality;
  settings_.width = options.width > 0 ? options.width : scene.film.width;
  settings_.height = options.height > 0 ? options.height : scene.film.height;
  if (settings_.width > 32768 || settings_.height > 32768)
    throw Error("resolution {}x{} is out of range (1..32768)", settings_.width, settings_.height);
  const auto [cx, cy, cw, ch] = options.crop;
  if (cw == 0 && ch == 0) {
    settings_.cropWidth = settings_.width;
    settings_.cropHeight = settings_.height;
  } else {
    if (cx < 0 || cy < 0 || cw <= 0 || ch <= 0 || cx + cw > settings_.width || cy + ch > settings_.height)
      throw Error("crop window {},{},{},{} does not lie inside the {}x{} frame (x,y,width,height)", cx, cy, cw, ch,
                  settings_.width, settings_.height);
    settings_.cropX = cx, settings_.cropY = cy, settings_.cropWidth = cw, settings_.cropHeight = ch;
  }
  // Memory before allocation: the film (the sum of all samples and of each half), the frame's
  // image, a second film for --repeat-trace, the half and error images asked for, and the two
  // the image writer makes (its copy, and the sRGB conversion of a PNG).
  const std::string filmSource = options.width > 0 || options.height > 0 ? std::string("--width/--height")
                                 : scene.sourcePath.empty()             ? std::string("the scene's film")
                                                                        : "film of " + scene.sourcePath;
  // A progressive render's pass has its own film (3), the frame's image so far (1), and each
  // pass keeps its squared errors (1 a pass: room for 16, passes grow 4x from 2 samples).
  const int images = 6 + (options.repeatTrace ? 3 : 0) + (options.targetError > 0 ? 20 : 0) + (options.keepHalves ? 2 : 0) + (options.keepErrorImage ? 1 : 0);
  checkFilmSize(settings_.cropWidth, settings_.cropHeight, images, filmSource, availableMemoryBytes());
  settings_.samplesPerPixel = options.samplesPerPixel > 0 ? options.samplesPerPixel
                              : scene.film.samplesPerPixel > 0 ? scene.film.samplesPerPixel
                                                               : q.samplesPerPixel;
  if (settings_.samplesPerPixel > kMaxSamplesPerPixel)
    throw Error("samples per pixel {} is out of range (1..{})", settings_.samplesPerPixel, kMaxSamplesPerPixel);
  if (!(options.targetError >= 0) || !std::isfinite(options.targetError))
    throw Error("--target-error {} is not a positive relative MSE", options.targetError);
  if (options.targetError > 0 && options.repeatTrace)
    throw Error("--target-error and --repeat-trace: a progressive render has no one pass to repeat");
  if ((options.keepHalves || options.keepErrorImage) && options.targetError == 0 && settings_.samplesPerPixel < 2)
    throw Error("--half-images and --error-image need at least 2 samples per pixel, one for each half (this frame "
                "takes 1: give --spp 2 or more)");
  // An explicit count wins, 0 included (that effect off); the scene file's 0 means "the preset".
  settings_.shadowRays = options.shadowRays        ? *options.shadowRays
                         : scene.settings.shadowRays > 0 ? scene.settings.shadowRays
                                                         : q.shadowRaysPerLight;
  settings_.aoRays = options.aoRays ? *options.aoRays : scene.settings.aoRays > 0 ? scene.settings.aoRays : q.aoRays;
  for (auto [count, name] : {std::pair{options.shadowRays, "--shadow-rays"}, std::pair{options.aoRays, "--ao-rays"}})
    if (count && (*count < 0 || *count > 4096)) throw Error("{} {} is out of range (0..4096)", name, *count);
  settings_.micropolygonPixels = options.micropolygonPixels > 0      ? options.micropolygonPixels
                                 : scene.settings.micropolygonPixels > 0 ? scene.settings.micropolygonPixels
                                                                         : q.micropolygonPixels;
  if (!(settings_.micropolygonPixels >= 0.01f && settings_.micropolygonPixels <= 1e4f))
    throw Error("micropolygon size {} pixels is out of range (0.01..10000)", settings_.micropolygonPixels);
  if (options.geometricErrorProbes < 0 || options.geometricErrorProbes > 4096)
    throw Error("--geometric-error-probes {} is out of range (0..4096)", options.geometricErrorProbes);
  if (options.geometricErrorSamples < 2 || options.geometricErrorSamples > 4096)
    throw Error("--geometric-error-samples {} is out of range (2..4096: a variance needs two)", options.geometricErrorSamples);
  if (options.packetWidth != 0 && options.packetWidth != 1 && options.packetWidth != 4 && options.packetWidth != 8 &&
      options.packetWidth != 16)
    throw Error("packet width {} is not 1, 4, 8 or 16", options.packetWidth);
  settings_.threads = options.threads > 0 ? options.threads : logicalCores();
  if (options.threads < 0 || options.threads > 1024) throw Error("--threads {} is out of range (1..1024)", options.threads);
  settings_.effects = EffectSet::fromScene(scene);
  if (settings_.shadowRays == 0) settings_.effects.softShadows = false;
  if (settings_.aoRays == 0) settings_.effects.ambientOcclusion = false;
  settings_.cameraPackets = options.cameraPackets.value_or(variantRayPackets());
  engine_ = makeFrameEngine();
  settings_.engine = engine_->name();
}

Renderer::~Renderer() = default;

FrameResult Renderer::render(int frame) {
  FrameResult result;
  FrameStats& stats = result.stats;
  stats.frame = frame;
  stats.threads = settings_.threads;
  Stopwatch total;
  // TBB caps its workers at the core count unless told otherwise; --threads N means N, also
  // above the core count (oversubscription is then the user's choice).
  tbb::global_control parallelism(tbb::global_control::max_allowed_parallelism, size_t(settings_.threads));
  tbb::task_arena arena(settings_.threads);

  // Build: animate the upper graph, then start the engine on the frame (an eager engine
  // tessellates and builds its tree here, a lazy one only what every ray needs).
  scene_.animate(float(frame));
  const PinholeCamera camera(scene_.camera, settings_.width, settings_.height);
  const FrameContext context = cameraFrameContext(camera, settings_, options_.packetWidth);
  arena.execute([&] { engine_->beginFrame(scene_, context); });
  stats.timeBuild = total.seconds();

  // Render.
  ShadingSettings shading;
  shading.shadowRaysPerLight = settings_.shadowRays;
  shading.aoRays = settings_.aoRays;
  shading.maxDepth = scene_.settings.maxDepth;
  shading.mode = variantShadingMode();
  Integrator integrator(scene_, *engine_, settings_.effects, shading);
  SampleFilm film(settings_.cropWidth, settings_.cropHeight);
  const auto renderPass = [&](int begin, int samples, RayCounts rays, SampleFilm* passFilm, ThreadCounters* counters) {
    integrator.setRayCounts(rays.shadow, rays.ao);
    arena.execute([&] { renderTiles(integrator, camera, frame, {begin, begin + samples, samples / 2, true}, passFilm, counters); });
  };
  Stopwatch renderClock;
  const int spp = settings_.samplesPerPixel;
  if (options_.targetError > 0) renderToTarget(renderPass, &film, &stats);
  else arena.execute([&] { renderTiles(integrator, camera, frame, {0, spp, spp}, &film, &stats.counters); });
  const double renderSeconds = renderClock.seconds();
  result.image = film.image();
  stats.samplesPerPixel = film.samples;
  stats.samplingError = estimateSamplingError(film, options_.keepErrorImage ? &result.errorImage : nullptr);
  stats.halvesWholeSets = options_.targetError > 0;  // renderToTarget's halves: two independent sequences
  if (options_.keepHalves) result.halves = {film.halfImage(0), film.halfImage(1)};

  // Trace and shade are interleaved per ray: split the render time by the cycles spent inside
  // visibility queries (a lazy engine's builds happen inside them and count as trace).
  const auto secondsOf = [&](uint64_t cycles) {
    const uint64_t busy = stats.counters.busyCycles;
    return busy > 0 ? renderSeconds * double(cycles) / double(busy) : 0.0;
  };
  stats.timeTrace = secondsOf(stats.counters.traceCycles);
  stats.timeShade = renderSeconds - stats.timeTrace;
  stats.timeLazyBuild = secondsOf(stats.counters.lazyBuildCycles);  // part of timeTrace
  if (options_.repeatTrace) {
    // The same pixels again over what the first pass built (nothing is discarded in between).
    SampleFilm again(settings_.cropWidth, settings_.cropHeight);  // the crop window's pixels, as the first pass
    ThreadCounters counters;
    Stopwatch retraceClock;
    arena.execute([&] { renderTiles(integrator, camera, frame, {0, spp, spp}, &again, &counters); });
    stats.timeRetrace = retraceClock.seconds();
  }
  double measureSeconds = 0;  // a measurement, not part of the frame's time
  if (options_.geometricErrorProbes > 0) {
    Stopwatch measureClock;
    // The image-terms part shades as the frame's last pass did (a progressive render's counts).
    RadianceProbes radiance{&integrator, settings_.effects, shading, options_.geometricErrorSamples, options_.seed};
    if (!stats.passes.empty()) {
      radiance.shading.shadowRaysPerLight = stats.passes.back().rays.shadow;
      radiance.shading.aoRays = stats.passes.back().rays.ao;
    }
    arena.execute([&] {
      const GeometricError e = measureGeometricError(scene_, *engine_, settings_.width, settings_.height, settings_.micropolygonPixels,
                                                     context.cameraRay, options_.geometricErrorProbes,
                                                     settings_.effects.displacement, &radiance);
      stats.geometricErrorProbes = e.probes;
      stats.geometricErrorSilhouettes = e.silhouetteMisses;
      stats.geometricErrorMeanPixels = e.meanPixels;
      stats.geometricErrorP99Pixels = e.p99Pixels;
      stats.geometricErrorMaxPixels = e.maxPixels;
      stats.geometricErrorReferenceLevel = e.referenceLevel;
      stats.geometricErrorRadianceProbes = e.radianceProbes;
      stats.geometricErrorRadianceSamples = e.radianceSamples;
      stats.geometricErrorMse = e.mse;
      stats.geometricErrorRelMse = e.relmse;
    });
    measureSeconds = measureClock.seconds();
  }
  engine_->endFrame(&stats.engine);
  stats.timeTotal = total.seconds() - measureSeconds - std::max(stats.timeRetrace, 0.0);  // measurements excluded
  stats.peakMemoryBytes = peakResidentBytes();
  for (Vec3f& p : result.image.pixels)
    if (!isFinite(p)) { p = Vec3f(0.f); ++stats.nanPixels; }
  for (Image& half : result.halves)
    for (Vec3f& p : half.pixels)
      if (!isFinite(p)) p = Vec3f(0.f);  // as the image's (counted there)
  return result;
}

void Renderer::renderToTarget(const RenderPass& renderPass, SampleFilm* film, FrameStats* stats) const {
  // Each pass renders into a film of its own, so that its halves estimate its own samples'
  // variance (what the plan fits on), then joins the frame's film. Every pass gives each half
  // the same number of samples, which continue that half's own (0,2)-sequence of pixel
  // positions (PixelSampler::perHalf): the halves stay independent and alike, both hold the
  // same mix of passes and ray counts, so the estimate stays without bias, and the samples so
  // far stay stratified however the passes split them. A knob is free unless its effect is off
  // or the user gave its count.
  stats->targetRelMse = options_.targetError;
  const RayCounts start{settings_.effects.softShadows ? settings_.shadowRays : 0,
                        settings_.effects.ambientOcclusion ? settings_.aoRays : 0};  // 0: that effect is off
  const ProgressivePlan plan(start,
                             settings_.effects.softShadows && !options_.shadowRays,
                             settings_.effects.ambientOcclusion && !options_.aoRays, options_.targetError);
  std::vector<PassMeasure> measures;
  // Each pass's k (A - B)^2, judged anew against the frame's image after every pass: one image
  // in every pass's denominator, the steadiest there is, so that the passes' estimates differ by
  // their samples' noise alone.
  std::vector<Image> passErrors;
  double relmse = 0;
  while (kMaxSamplesPerPixel - film->samples >= 2) {  // else at the limit, short of the target
    const ProgressivePlan::Step step = plan.next(measures, film->samples, relmse, kMaxSamplesPerPixel - film->samples);
    Stopwatch passClock;
    SampleFilm pass(film->width(), film->height());
    ThreadCounters counters;
    renderPass(film->samples, step.samples, step.rays, &pass, &counters);
    const double tileSeconds = passClock.seconds();
    passErrors.push_back(samplingSquaredError(pass));
    const double weight = passWeight(passErrors.back(), pass, *film);
    film->merge(pass, weight);
    stats->counters.add(counters);
    relmse = estimateSamplingError(*film).error.relmse;
    measures.push_back(measurePass(step, tileSeconds, counters));
    measures.back().filmRelMse = relmse;
    measures.back().weight = weight;
    const Image image = film->image();
    for (size_t i = 0; i < measures.size(); ++i) measures[i].relmse = relativeMeanSquare(passErrors[i], image);
    stats->passes.push_back({film->samples, passClock.seconds(), relmse, step.samples, step.rays, measures.back().relmse});
    if (options_.onPass) options_.onPass(*stats);
    if (relmse <= options_.targetError) {
      stats->targetReached = true;
      return;
    }
  }
}

void Renderer::renderTiles(const Integrator& integrator, const PinholeCamera& camera, int frame, SampleRange range,
                           SampleFilm* film, ThreadCounters* counters) {
  // Pixels are numbered in the whole frame (so a crop renders exactly the samples of the whole
  // frame there); the tiles cover the crop window.
  const int spp = range.setSize;
  const int left = settings_.cropX, top = settings_.cropY;
  const int right = left + settings_.cropWidth, bottom = top + settings_.cropHeight;
  const int tilesX = (settings_.cropWidth + kTileSize - 1) / kTileSize;
  const int tilesY = (settings_.cropHeight + kTileSize - 1) / kTileSize;
  // Stratify each set of samples on the squarest grid its size allows.
  int strataX = int(std::sqrt(float(spp)));
  while (spp % strataX) --strataX;
  PixelSampler sampler{camera, settings_.width, range.begin, strataX, spp / strataX,
                       settings_.effects.depthOfField && camera.aperture() > 0,
                       mix64(options_.seed * 0x9e3779b97f4a7c15ULL + uint64_t(frame))};
  if (range.sequence) {
    sampler.perHalf = (range.end - range.begin) / 2;
    sampler.halfStart = range.begin / 2;
  }
  const WindowRenderer window{integrator, sampler, range.begin, range.end, film, left, top};
  const bool cameraPackets = settings_.cameraPackets;
  tbb::enumerable_thread_specific<ThreadCounters> perThread;
  ProgressBar progress(options_.progress, tilesX * tilesY);

  tbb::parallel_for(tbb::blocked_range<int>(0, tilesX * tilesY, 1), [&](const tbb::blocked_range<int>& range) {
    enableFlushToZero();
    ThreadCounters& local = perThread.local();
    const uint64_t start = cycleCount();
    for (int tile = range.begin(); tile < range.end(); ++tile) {
      const int x0 = left + (tile % tilesX) * kTileSize, y0 = top + (tile / tilesX) * kTileSize;
      const PixelRect rect{x0, y0, std::min(x0 + kTileSize, right), std::min(y0 + kTileSize, bottom)};
      if (cameraPackets) window.renderBlocks(rect, local);
      else window.renderPixels(rect, local);
      progress.step();
    }
    local.busyCycles += cycleCount() - start;
  }, tbb::simple_partitioner());
  for (const ThreadCounters& c : perThread) counters->add(c);
  film->samples += range.end - range.begin;
  for (int s = range.begin; s < range.end; ++s) {
    ++film->halfSamples[size_t(sampler.half(s))];
    film->halfWeights[size_t(sampler.half(s))] += 1;  // unit weights; a progressive pass's come at its merge
  }
}

}  // namespace razor
