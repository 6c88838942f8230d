#include "razor/render/error_estimate.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "razor/core/error.h"

namespace razor {

namespace {

// A film of `width` x `height` pixels whose samples are independent normal draws of mean `mean`
// and standard deviation `sigma`, `samplesA` of them in half 0 and `samplesB` in half 1: the
// expected squared error of its image is sigma^2 / n exactly.
SampleFilm gaussianFilm(int width, int height, float mean, float sigma, int samplesA, int samplesB, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> sample(mean, sigma);
  SampleFilm film(width, height);
  for (int y = 0; y < height; ++y)
    for (int x = 0; x < width; ++x) {
      Vec3f halves[2];
      for (int half = 0; half < 2; ++half)
        for (int s = 0; s < (half == 0 ? samplesA : samplesB); ++s) halves[half] += Vec3f(sample(rng), sample(rng), sample(rng));
      film.add(x, y, halves[0] + halves[1], halves[0], halves[1]);
    }
  film.samples = samplesA + samplesB;
  film.halfSamples = {samplesA, samplesB};
  film.halfWeights = {double(samplesA), double(samplesB)};
  return film;
}

}  // namespace

// The squared errors kept per pass of a progressive render: k (A - B)^2 per value, whose mean is
// the estimate's mse, and relative to the film's own image, its relmse.
TEST(SamplingError, SquaredErrorsPerValueAreTheEstimatesTerms) {
  for (auto [samplesA, samplesB] : {std::pair{1, 1}, std::pair{5, 3}}) {
    const SampleFilm film = gaussianFilm(32, 32, 1.0f, 0.2f, samplesA, samplesB, 3);
    const Image squared = samplingSquaredError(film);
    const SamplingErrorEstimate estimate = estimateSamplingError(film);
    double sum = 0;
    for (const Vec3f& p : squared.pixels) sum += double(p.x) + p.y + p.z;
    EXPECT_NEAR(sum / double(estimate.error.values), estimate.error.mse, 1e-6 * estimate.error.mse);
    EXPECT_NEAR(relativeMeanSquare(squared, film.image()), estimate.error.relmse, 1e-6 * estimate.error.relmse);
    // Relative to a brighter image, the same squared errors weigh less: 1 / (4 + eps) against 1 / (1 + eps).
    Image brighter = film.image();
    for (Vec3f& p : brighter.pixels) p = Vec3f(2.f);
    Image unit = film.image();
    for (Vec3f& p : unit.pixels) p = Vec3f(1.f);
    EXPECT_NEAR(relativeMeanSquare(squared, brighter) / relativeMeanSquare(squared, unit),
                (1 + kRelMseEpsilon) / (4 + kRelMseEpsilon), 1e-6);
  }
  EXPECT_THROW(relativeMeanSquare(Image(4, 4), Image(4, 5)), Error);
}

// The estimator against the closed form, for equal and unequal halves. Over K = 128 * 128 * 3
// values, the mean of k (A - B)^2 (k times a chi-square of one degree of freedom) has a relative
// standard deviation of sqrt(2 / K) = 0.64%: mse within 3% is over 4 of them. k = 1/4 for
// halves of 5 and 3 samples (instead of 15/64) would be 6.7% off, k = 1/2 a factor of 2.
TEST(SamplingError, TheEstimateFromTwoHalvesIsTheImagesExpectedSquaredError) {
  constexpr float kMean = 1.0f, kSigma = 0.2f;
  for (auto [samplesA, samplesB] : {std::pair{4, 4}, std::pair{5, 3}, std::pair{1, 1}}) {
    SCOPED_TRACE(testing::Message() << samplesA << " + " << samplesB << " samples");
    const SampleFilm film = gaussianFilm(128, 128, kMean, kSigma, samplesA, samplesB, 7);
    const double variance = double(kSigma) * kSigma / (samplesA + samplesB);
    Image perPixel;
    const SamplingErrorEstimate estimate = estimateSamplingError(film, &perPixel);
    ASSERT_TRUE(estimate.available());
    EXPECT_EQ(estimate.error.values, 128u * 128 * 3);
    EXPECT_NEAR(estimate.error.mse / variance, 1.0, 0.03);
    // relmse puts the image M in the reference's place: E[1 / (M^2 + eps)] exceeds 1 / (R^2 +
    // eps) by about 3 Var(M) / R^2 (second order), 6% for 1 + 1 samples (Var = 0.02).
    const double relmse = variance / (double(kMean) * kMean + kRelMseEpsilon);
    EXPECT_NEAR(estimate.error.relmse / relmse, 1.0 + 3 * variance, 0.03);
    EXPECT_NEAR(estimate.error.relativeRmse / (std::sqrt(variance) / kMean), 1.0, 0.02);
    // The per-pixel image holds the relmse terms: its mean is the estimate.
    double sum = 0;
    for (const Vec3f& p : perPixel.pixels) sum += double(p.x) + p.y + p.z;
    EXPECT_NEAR(sum / double(estimate.error.values), estimate.error.relmse, 1e-6 * estimate.error.relmse);
    // The same measures of the image against its true value.
    Image truth(128, 128);
    for (Vec3f& p : truth.pixels) p = Vec3f(kMean);
    const ImageError measured = measureImageError(film.image(), truth);
    EXPECT_NEAR(measured.mse / variance, 1.0, 0.03);
    EXPECT_NEAR(estimate.error.relmse / measured.relmse, 1.0 + 3 * variance, 0.045);
  }
}

TEST(SamplingError, AFilmWithoutASecondHalfHasNoEstimate) {
  const SampleFilm film = gaussianFilm(8, 8, 1.f, 0.5f, 1, 0, 3);
  const SamplingErrorEstimate estimate = estimateSamplingError(film);
  EXPECT_FALSE(estimate.available());
  EXPECT_EQ(estimate.error.values, 0u);
  EXPECT_EQ(estimate.error.relmse, 0.0);
}

TEST(SamplingError, NoiseFreePixelsHaveNoErrorAndNonFinitePixelsAreLeftOut) {
  SampleFilm film(2, 1);
  film.add(0, 0, Vec3f(4.f), Vec3f(2.f), Vec3f(2.f));  // two samples of 1 in each half
  film.add(1, 0, Vec3f(NAN), Vec3f(NAN), Vec3f(2.f));
  film.samples = 4;
  film.halfSamples = {2, 2};
  film.halfWeights = {2, 2};
  const SamplingErrorEstimate estimate = estimateSamplingError(film);
  EXPECT_EQ(estimate.error.values, 3u);
  EXPECT_EQ(estimate.error.mse, 0.0);
  EXPECT_EQ(estimate.error.relmse, 0.0);
}

TEST(ImageError, MeasuresFollowTheirDefinitions) {
  Image image(1, 1), reference(1, 1);
  reference.at(0, 0) = Vec3f(1.f, 2.f, 0.f);
  image.at(0, 0) = Vec3f(1.5f, 2.f, 0.1f);
  const ImageError e = measureImageError(image, reference);
  EXPECT_NEAR(e.mse, (0.25 + 0.0 + 0.01) / 3, 1e-8);  // 0.1f is not 0.1
  EXPECT_NEAR(e.relmse, (0.25 / (1 + kRelMseEpsilon) + 0.01 / kRelMseEpsilon) / 3, 1e-7);
  EXPECT_NEAR(e.relativeRmse, std::sqrt(e.mse / (5.0 / 3)), 1e-7);
  EXPECT_THROW(measureImageError(Image(2, 1), reference), Error);
}

}  // namespace razor
