// The `razor` command line: render a scene (one frame or an animation in one process), print
// facts about a scene, export a generated scene, print the version and switches.
#include <CLI/CLI.hpp>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <iostream>
#include <regex>

#include "razor/app/verify_command.h"
#include "razor/core/error.h"
#include "razor/render/report.h"
#include "razor/render/renderer.h"
#include "razor/render/staged_outputs.h"
#include "razor/scene/generators.h"
#include "razor/scene/scene_file.h"

namespace {

using namespace razor;

struct SceneArgs {
  std::string scene;
  int size = 1;
  uint64_t seed = 1;
};

void addSceneArgs(CLI::App* cmd, SceneArgs* args) {
  cmd->add_option("scene", args->scene, "scene JSON file, or a generator: courtyard, forest, shadow_wall, displacement")->required();
  cmd->add_option("--size", args->size, "generated scenes: size parameter (1..256)")->check(CLI::Range(1, 256));
  cmd->add_option("--seed", args->seed, "generated scenes: random seed");
}

Scene loadScene(const SceneArgs& args) {
  if (isGeneratorName(args.scene)) return generateScene(args.scene, {args.size, args.seed});
  return loadSceneFile(args.scene);
}

// Frames "K" or "A:B" (both inclusive).
std::pair<int, int> parseFrames(const std::string& text, int frameCount) {
  std::smatch m;
  static const std::regex range(R"(^\s*(\d+)\s*:\s*(\d+)\s*$)"), single(R"(^\s*(\d+)\s*$)");
  int a, b;
  if (std::regex_match(text, m, range)) { a = std::stoi(m[1]); b = std::stoi(m[2]); }
  else if (std::regex_match(text, m, single)) { a = b = std::stoi(m[1]); }
  else throw Error("--frames '{}': expected K or A:B (inclusive frame numbers)", text);
  if (a > b) throw Error("--frames '{}': the first frame is after the last", text);
  if (b >= frameCount) throw Error("--frames '{}': the scene has frames 0..{}", text, frameCount - 1);
  return {a, b};
}

// "out.exr" -> "out.a.exr": a name beside `path` for one of a render's companion images.
std::string withSuffix(const std::string& path, const std::string& suffix) {
  auto dot = path.rfind('.');
  if (dot == std::string::npos || path.find('/', dot) != std::string::npos) return path + "." + suffix;
  return path.substr(0, dot) + "." + suffix + path.substr(dot);
}

// "out.exr" -> "out.0007.exr" when rendering several frames; "out.####.exr" -> "out.0007.exr".
std::string framePath(const std::string& path, int frame, bool many) {
  char number[16];
  std::snprintf(number, sizeof number, "%04d", frame);
  auto hashes = path.find("####");
  if (hashes != std::string::npos) return path.substr(0, hashes) + number + path.substr(hashes + 4);
  return many ? withSuffix(path, number) : path;
}

// The image files of a run, each frame's under its own staged name.
struct ImageOutput {
  std::string path, option;        // as given, and the option that gave it
  std::vector<std::string> staged;  // per frame
};

// Writes the stats JSON to `path`, checking the stream after the last byte (a full disk fails
// at the flush, not the open).
void writeStats(const nlohmann::json& json, const std::string& path, const std::string& finalPath) {
  std::ofstream stats(path);
  if (!stats) throw Error("--stats '{}': cannot write the file ({})", finalPath, std::strerror(errno));
  stats << json.dump(2) << "\n";
  stats.close();
  if (!stats) throw Error("--stats '{}': writing the file failed ({})", finalPath, std::strerror(errno));
}

// The outputs of `razor render` beside the image: its two halves and its error estimate.
struct ErrorOutputs {
  std::string halfImages, errorImage;  // --half-images, --error-image
};

int runRender(const SceneArgs& sceneArgs, RenderOptions options, const std::string& out,
              const std::string& png, const ErrorOutputs& errorOutputs, const std::string& statsPath,
              const std::string& frames, int frame, bool quiet) {
  Scene scene = loadScene(sceneArgs);
  int first = 0, last = 0;
  if (!frames.empty()) std::tie(first, last) = parseFrames(frames, scene.frameCount);
  else if (frame >= 0) std::tie(first, last) = parseFrames(std::to_string(frame), scene.frameCount);
  options.progress = !quiet;
  options.keepHalves = !errorOutputs.halfImages.empty();
  options.keepErrorImage = !errorOutputs.errorImage.empty();
  if (!quiet && options.targetError > 0)
    options.onPass = [](const FrameStats& s) {
      const FrameStats::Pass& p = s.passes.back();
      std::fprintf(stderr,
                   "frame %d pass %zu: +%d spp at %d shadow, %d AO rays (%d spp in all), estimated relmse %.4g "
                   "(target %.4g), %.3f s\n",
                   s.frame, s.passes.size(), p.samples, p.rays.shadow, p.rays.ao, p.samplesPerPixel, p.estimatedRelMse,
                   s.targetRelMse, p.seconds);
    };
  // Every output is staged: written under a temporary name, renamed into place only when the
  // whole run has succeeded (StagedOutputs). Their directories are checked before rendering.
  StagedOutputs outputs;
  const bool many = last > first;
  ImageOutput outImages{out, "--out", {}}, pngImages{png, "--png", {}};
  ImageOutput halfImages[2] = {{withSuffix(errorOutputs.halfImages, "a"), "--half-images", {}},
                               {withSuffix(errorOutputs.halfImages, "b"), "--half-images", {}}};
  ImageOutput errorImages{errorOutputs.errorImage, "--error-image", {}};
  const bool withHalves = !errorOutputs.halfImages.empty();
  std::vector<ImageOutput*> images = {&outImages, &pngImages, &errorImages};
  if (withHalves) images.insert(images.end(), {&halfImages[0], &halfImages[1]});
  std::erase_if(images, [](const ImageOutput* o) { return o->path.empty(); });
  for (int f = first; f <= last; ++f)
    for (ImageOutput* o : images) o->staged.push_back(outputs.stage(framePath(o->path, f, many), o->option));
  const std::string statsFile = statsPath.empty() ? "" : outputs.stage(statsPath, "--stats");
  Renderer renderer(scene, options);
  std::vector<FrameStats> records;
  for (int f = first; f <= last; ++f) {
    FrameResult result = renderer.render(f);
    const auto write = [&](const Image& image, const ImageOutput& o) {
      if (!o.path.empty()) writeImage(image, o.staged[size_t(f - first)], framePath(o.path, f, many));
    };
    write(result.image, outImages);
    write(result.image, pngImages);
    write(result.errorImage, errorImages);
    if (withHalves) {
      write(result.halves[0], halfImages[0]);
      write(result.halves[1], halfImages[1]);
    }
    if (options.targetError > 0 && !result.stats.targetReached)
      std::fprintf(stderr, "razor: warning: frame %d stopped at %d samples per pixel (the limit) with estimated relmse %.4g, "
                   "above the target %.4g\n", f, result.stats.samplesPerPixel, result.stats.samplingError.error.relmse,
                   options.targetError);
    if (result.stats.nanPixels > 0)
      std::fprintf(stderr, "razor: warning: frame %d had %llu non-finite pixels (written as black)\n", f,
                   (unsigned long long)result.stats.nanPixels);
    if (!quiet)
      std::fprintf(stderr, "frame %d: %.3f s (build %.3f, trace %.3f, shade %.3f), %llu rays, %llu micropolygons\n", f,
                   result.stats.timeTotal, result.stats.timeBuild, result.stats.timeTrace, result.stats.timeShade,
                   (unsigned long long)result.stats.counters.totalRays(), (unsigned long long)result.stats.engine.micropolygons);
    records.push_back(result.stats);
  }
  if (!statsPath.empty())
    writeStats(runJson(scene.name.empty() ? sceneArgs.scene : scene.name, sceneArgs.size, sceneArgs.seed,
                       renderer.settings(), records),
               statsFile, statsPath);
  outputs.commit();
  return 0;
}

int runInfo(const SceneArgs& args) {
  Scene scene = loadScene(args);
  nlohmann::json meshes = nlohmann::json::array();
  for (const Mesh& m : scene.meshes)
    meshes.push_back({{"name", m.name}, {"scheme", schemeName(m.scheme)}, {"vertices", m.restPositions.size()},
                      {"faces", m.faceVertexCounts.size()}, {"base_patches", m.patches.size()}, {"tags", m.tags.size()}});
  const Bounds3f b = scene.bounds();
  nlohmann::json info = {
      {"scene", scene.name.empty() ? args.scene : scene.name},
      {"nodes", scene.nodes.size()},
      {"meshes", meshes},
      {"base_patches", scene.basePatchCount()},
      {"materials", scene.materials.size()},
      {"quad_lights", scene.quadLights.size()},
      {"point_lights", scene.pointLights.size()},
      {"frames", scene.frameCount},
      {"film", {{"width", scene.film.width}, {"height", scene.film.height}, {"spp", scene.film.samplesPerPixel}}},
      {"bounds", {{b.lower.x, b.lower.y, b.lower.z}, {b.upper.x, b.upper.y, b.upper.z}}},
      {"effects", EffectSet::fromScene(scene).describe()},
  };
  std::cout << info.dump(2) << "\n";
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"Razor: a dynamic multiresolution distribution ray tracer"};
  app.require_subcommand(0, 1);
  bool version = false;
  app.add_flag("--version", version, "print the version, variant and compile-time switches");

  SceneArgs renderScene, infoScene, genArgs;
  RenderOptions options;
  std::string out, png, stats, frames, generateOut;
  int frame = -1;
  bool quiet = false;
  CLI::App* render = app.add_subcommand("render", "render frames of a scene");
  addSceneArgs(render, &renderScene);
  render->add_option("--out", out, "image to write (.exr linear, .png sRGB); several frames get .NNNN before the extension");
  render->add_option("--png", png, "also write an sRGB PNG");
  render->add_option("--threads", options.threads, "render threads (default: every core)")->check(CLI::Range(1, 1024));
  std::vector<std::string> presetNames;
  for (const QualityPreset& q : kQualityPresets) presetNames.push_back(q.name);
  render->add_option("--quality", options.quality, "quality preset: fast, balanced, high or batch (default: the scene's)")
      ->check(CLI::IsMember(presetNames));
  auto* frameOpt = render->add_option("--frame", frame, "render one frame")->check(CLI::NonNegativeNumber);
  render->add_option("--frames", frames, "render frames A:B (inclusive) in one process")->excludes(frameOpt);
  auto* sppOpt = render->add_option("--spp", options.samplesPerPixel, "samples per pixel")->check(CLI::Range(1, 65536));
  render->add_option("--width", options.width, "image width")->check(CLI::Range(1, 32768));
  render->add_option("--height", options.height, "image height")->check(CLI::Range(1, 32768));
  render->add_option("--sample-seed", options.seed, "seed of the sample pattern");
  render->add_option("--micropolygon-pixels", options.micropolygonPixels,
                     "micropolygon edge target in pixels (default: the scene's, else the quality's)")
      ->check(CLI::Range(0.01, 10000.0));
  int shadowRays = -1, aoRays = -1;  // -1: not given
  render->add_option("--shadow-rays", shadowRays,
                     "shadow rays per sample per area light, 0..4096; 0: none, soft shadows off (default: scene, else quality)")
      ->check(CLI::Range(0, 4096));
  render->add_option("--ao-rays", aoRays,
                     "ambient occlusion rays per sample, 0..4096; 0: none, ambient occlusion off (default: scene, else quality)")
      ->check(CLI::Range(0, 4096));
  render->add_option("--geometric-error-probes", options.geometricErrorProbes,
                     "measure geometric error against a finer tessellation with N x N probe rays (stats JSON)")
      ->check(CLI::Range(1, 4096));
  render->add_option("--geometric-error-samples", options.geometricErrorSamples,
                     "with --geometric-error-probes: jittered samples per probe shaded on the frame's and the reference "
                     "surface, for the geometric error as relmse (default 8)")
      ->check(CLI::Range(2, 4096));
  std::vector<int> crop;
  render->add_option("--crop", crop, "render only the window X,Y,W,H of the frame (pixels; same camera and level of detail)")
      ->delimiter(',');
  render->add_option("--stats", stats, "write statistics JSON (one record per frame)");
  ErrorOutputs errorOutputs;
  render->add_option("--half-images", errorOutputs.halfImages,
                     "also write the means of the two halves of each pixel's samples, X.a.exr and X.b.exr for X.exr "
                     "(their difference estimates the sampling error; the counts are in the stats)");
  render->add_option("--error-image", errorOutputs.errorImage,
                     "also write each pixel's estimated relative MSE from the two halves (its mean: the stats' "
                     "sampling_error relmse)");
  auto* targetErrorOpt = render->add_option(
      "--target-error", options.targetError,
      "render progressively until the estimated sampling error (--metric) is at most this; chooses samples per pixel "
      "and the shadow and AO rays not given (--shadow-rays, --ao-rays)");
  std::string metric = "relmse";
  auto* metricOpt = render->add_option("--metric", metric, "the error --target-error is in: relmse");
  render->add_flag("--repeat-trace", options.repeatTrace,
                   "render each frame twice without discarding what the first pass built (time_retrace_s)");
  render->add_flag("--quiet", quiet, "no progress bar or per-frame summary");

  CLI::App* info = app.add_subcommand("info", "print facts about a scene as JSON");
  addSceneArgs(info, &infoScene);
  CLI::App* generate = app.add_subcommand("generate", "write a generated scene as JSON + OBJ files");
  addSceneArgs(generate, &genArgs);
  generate->add_option("--out", generateOut, "directory to write")->required();

  std::function<int()> runVerify;
  addVerifyCommands(app, &runVerify);

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    if (version) {
      std::cout << versionLine() << "\n";
      return 0;
    }
    if (*render) {
      if (out.empty() && png.empty() && stats.empty() && errorOutputs.halfImages.empty() && errorOutputs.errorImage.empty())
        throw Error("render: give --out, --png, --stats, --half-images or --error-image");
      if (targetErrorOpt->count() > 0) {
        if (!(options.targetError > 0) || !std::isfinite(options.targetError))
          throw Error("--target-error {}: expected a relative MSE above 0 (e.g. 0.001)", options.targetError);
        if (sppOpt->count() > 0)
          throw Error("--spp and --target-error: the target chooses the samples per pixel");
        if (metric != "relmse")
          throw Error("--metric {}: the renderer estimates relmse only; FLIP is estimated by the harness from "
                      "--half-images (razorlab.image_error.estimated_errors)", metric);
      } else if (metricOpt->count() > 0) {
        throw Error("--metric {}: give it with --target-error", metric);
      }
      if (!crop.empty()) {
        if (crop.size() != 4) throw Error("--crop: expected X,Y,W,H (four integers), got {} values", crop.size());
        std::copy(crop.begin(), crop.end(), options.crop.begin());
      }
      if (shadowRays >= 0) options.shadowRays = shadowRays;
      if (aoRays >= 0) options.aoRays = aoRays;
      return runRender(renderScene, options, out, png, errorOutputs, stats, frames, frame, quiet);
    }
    if (*info) return runInfo(infoScene);
    if (runVerify) return runVerify();
    if (*generate) {
      if (!isGeneratorName(genArgs.scene)) throw Error("generate: '{}' is not a generator", genArgs.scene);
      saveSceneFile(generateScene(genArgs.scene, {genArgs.size, genArgs.seed}), generateOut);
      return 0;
    }
    std::cout << app.help();
    return 0;
  } catch (const razor::Error& e) {
    std::fprintf(stderr, "razor: error: %s\n", e.what());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "razor: internal error: %s\n", e.what());
    return 2;
  }
}
