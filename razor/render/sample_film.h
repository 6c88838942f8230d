// The frame's samples as they accumulate, one pass after another: per pixel of the crop window
// the sum of every sample (the image is that sum over the count) and the sums of its two halves,
// the independent sample sets whose difference estimates the image's sampling error without a
// reference (render/error_estimate.h). Every pixel takes the same samples, so the counts are the
// film's, not the pixels'.
#pragma once

#include <array>

#include "razor/render/image.h"

namespace razor {

struct SampleFilm {
  SampleFilm() = default;
  SampleFilm(int width, int height) : sum(width, height), halfSum{Image(width, height), Image(width, height)} {}

  int width() const { return sum.width; }
  int height() const { return sum.height; }
  // Adds one pixel's samples of a pass: all of them, and each half's share. Tiles own their
  // pixels, so threads never add to one pixel at once.
  void add(int x, int y, Vec3f all, Vec3f half0, Vec3f half1) {
    sum.at(x, y) += all;
    halfSum[0].at(x, y) += half0;
    halfSum[1].at(x, y) += half1;
  }
  // Adds another film's samples of the same pixels, each of them weighted by `weight` (a
  // progressive render's pass, rendered into a film of its own so that it estimates its own
  // error, and weighted by how noisy its samples are: render/progressive_plan.h). Both halves
  // take the pass's weight, so they stay alike.
  void merge(const SampleFilm& pass, double weight = 1) {
    const float w = float(weight);
    for (size_t i = 0; i < sum.pixels.size(); ++i) {
      sum.pixels[i] += pass.sum.pixels[i] * w;
      halfSum[0].pixels[i] += pass.halfSum[0].pixels[i] * w;
      halfSum[1].pixels[i] += pass.halfSum[1].pixels[i] * w;
    }
    samples += pass.samples;
    for (int h = 0; h < 2; ++h) {
      halfSamples[h] += pass.halfSamples[h];
      halfWeights[h] += weight * pass.halfWeights[h];
    }
  }
  // The image: the weighted mean of the samples (for unit weights sum / spp, the division the
  // frame loop has always made, so an image is the same bits as before the film kept halves).
  Image image() const { return average(sum, halfWeights[0] + halfWeights[1]); }
  Image halfImage(int half) const { return average(halfSum[half], halfWeights[half]); }

  Image sum;                           // every sample, times its weight
  std::array<Image, 2> halfSum;        // the samples of half 0 and of half 1, times their weights
  int samples = 0;                     // samples per pixel so far, both halves
  std::array<int, 2> halfSamples{0, 0};
  // Per half, the sum of its samples' weights (every pixel takes the same samples and weights):
  // what its sum divides by; the sample counts where every weight is 1.
  std::array<double, 2> halfWeights{0, 0};

 private:
  // sum / count pixel by pixel.
  static Image average(const Image& sums, double count) {
    Image out(sums.width, sums.height);
    if (count <= 0) return out;
    for (size_t i = 0; i < sums.pixels.size(); ++i) out.pixels[i] = sums.pixels[i] / float(count);
    return out;
  }
};

}  // namespace razor
