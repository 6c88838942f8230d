#include "razor/render/error_estimate.h"

#include <algorithm>
#include <cmath>

#include "razor/core/error.h"

namespace razor {

namespace {

// Sums of the three measures' terms, in double: an image has up to 2^28 pixels.
struct ErrorSums {
  double squared = 0, relative = 0, reference = 0;  // (X - R)^2, (X - R)^2 / (R^2 + eps), R^2
  uint64_t values = 0;

  void add(double squaredError, double referenceValue) {
    squared += squaredError;
    relative += squaredError / (referenceValue * referenceValue + kRelMseEpsilon);
    reference += referenceValue * referenceValue;
    ++values;
  }
  // `referenceSquares`: the mean R^2 relative_rmse divides by.
  ImageError finish(double referenceSquares) const {
    ImageError e;
    e.values = values;
    if (values == 0) return e;
    e.mse = squared / double(values);
    e.relmse = relative / double(values);
    e.relativeRmse = referenceSquares > 0 ? std::sqrt(e.mse / referenceSquares) : 0;
    return e;
  }
};

}  // namespace

SamplingErrorEstimate estimateSamplingError(const SampleFilm& film, Image* perPixel) {
  SamplingErrorEstimate out;
  out.samples[0] = film.halfSamples[0];
  out.samples[1] = film.halfSamples[1];
  if (perPixel) *perPixel = Image(film.width(), film.height());
  if (!out.available()) return out;
  // Weighted halves: the weight sums stand for the counts (each half's weighted mean is its sum
  // over them; a progressive render's halves are weighted alike, so k stays 1/4).
  const double nA = film.halfWeights[0], nB = film.halfWeights[1], n = nA + nB;
  const double k = nA * nB / (n * n);
  ErrorSums sums;
  for (size_t i = 0; i < film.sum.pixels.size(); ++i) {
    const Vec3f sumA = film.halfSum[0].pixels[i], sumB = film.halfSum[1].pixels[i];
    if (!isFinite(sumA) || !isFinite(sumB)) continue;
    for (int c = 0; c < 3; ++c) {
      const double a = sumA[c] / nA, b = sumB[c] / nB;
      const double mean = (sumA[c] + double(sumB[c])) / n;
      const double squared = k * (a - b) * (a - b);
      sums.add(squared, mean);
      if (perPixel) perPixel->pixels[i][c] = float(squared / (mean * mean + kRelMseEpsilon));
    }
  }
  // mean M^2 overstates mean R^2 by the mean variance, which the estimate itself gives.
  const double values = double(std::max<uint64_t>(1, sums.values));
  out.error = sums.finish(std::max(0.0, sums.reference / values - sums.squared / values));
  return out;
}

Image samplingSquaredError(const SampleFilm& film) {
  Image out(film.width(), film.height());
  if (film.halfSamples[0] <= 0 || film.halfSamples[1] <= 0) return out;
  const double nA = film.halfWeights[0], nB = film.halfWeights[1], n = nA + nB;
  const double k = nA * nB / (n * n);
  for (size_t i = 0; i < out.pixels.size(); ++i)
    for (int c = 0; c < 3; ++c) {
      const double d = double(film.halfSum[0].pixels[i][c]) / nA - double(film.halfSum[1].pixels[i][c]) / nB;
      out.pixels[i][c] = float(k * d * d);
    }
  return out;
}

double relativeMeanSquare(const Image& squared, const Image& scale) {
  if (squared.width != scale.width || squared.height != scale.height)
    throw Error("squared errors {}x{} and scale image {}x{} differ in size", squared.width, squared.height, scale.width,
                scale.height);
  ErrorSums sums;
  for (size_t i = 0; i < squared.pixels.size(); ++i) {
    if (!isFinite(squared.pixels[i]) || !isFinite(scale.pixels[i])) continue;
    for (int c = 0; c < 3; ++c) sums.add(squared.pixels[i][c], scale.pixels[i][c]);
  }
  return sums.finish(0).relmse;
}

ImageError measureImageError(const Image& image, const Image& reference) {
  if (image.width != reference.width || image.height != reference.height)
    throw Error("image {}x{} and reference {}x{} differ in size", image.width, image.height, reference.width,
                reference.height);
  ErrorSums sums;
  for (size_t i = 0; i < image.pixels.size(); ++i) {
    if (!isFinite(image.pixels[i]) || !isFinite(reference.pixels[i])) continue;
    for (int c = 0; c < 3; ++c) {
      const double d = double(image.pixels[i][c]) - reference.pixels[i][c];
      sums.add(d * d, reference.pixels[i][c]);
    }
  }
  return sums.finish(sums.reference / double(std::max<uint64_t>(1, sums.values)));
}

}  // namespace razor
