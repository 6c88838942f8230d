// Image error without a reference (issue 18): the sampling error of a frame, estimated from the
// two halves of its samples (SampleFilm), and the same measures against a reference image, so
// that an estimate and a measurement compare number for number.
//
// The estimator. Each pixel's samples fall into two halves of nA and nB samples, whose means are
// A and B; the image is the mean of all n = nA + nB samples, M = (nA A + nB B) / n. The halves
// are independent: a sample's random numbers are keyed by (pixel, sample, frame) alone
// (core/rng.h), so no two samples share a draw. For samples of one variance s^2 per sample,
//   Var(M) = s^2 / n,        E[(A - B)^2] = Var(A) + Var(B) = s^2 (1/nA + 1/nB) = s^2 n / (nA nB),
// hence
//   Var(M) = k E[(A - B)^2],   k = nA nB / n^2   (1/4 for equal halves: Var(mean) = Var(A - B) / 4).
// k (A - B)^2 is the estimate of the pixel's expected squared sampling error, without bias when
// the halves have one expectation. A progressive render's halves (render --target-error) are
// also alike in distribution: each half's pixel positions are its own randomised
// (0,2)-sequence (core/sobol02.h), its samples dependent within the half (that is how they
// stratify) but independent of the other half's, and for equal halves of one distribution
// Var(M) = Var(A) / 2 = E[(A - B)^2] / 4 holds whatever the dependence inside each. When the
// halves take different strata of one stratified set (a single pass, PixelSampler::half: a
// checkerboard of strata), the estimate gains k (E[A] - E[B])^2 from what varies across the pixel: it errs high, never low (the
// collapsed-strata variance estimator of survey sampling; Cochran, Sampling Techniques).
//
// The measures, over every pixel and channel (X the image, R the reference; the estimate puts
// k (A - B)^2 in the place of (X - R)^2 and M in the place of R):
//   mse            mean (X - R)^2
//   relmse         mean (X - R)^2 / (R^2 + eps), eps = kRelMseEpsilon: the relative MSE of
//                  rendering papers (Rousselle, Knaus and Zwicker 2011), where dark pixels count
//                  by their absolute error
//   relative_rmse  sqrt(mse / mean R^2): the harness's image_relative_rmse (rmse over the
//                  reference's RMS); the estimate takes mean R^2 = mean M^2 - mse, since
//                  E[M^2] = R^2 + Var(M)
// M in R's place in relmse's denominator costs a second-order bias: E[1 / (M^2 + eps)] exceeds
// 1 / (R^2 + eps) by about 3 Var(M) / R^2, 3% where a pixel's noise is 10% of its value (the
// estimates at 2 spp, 30-50% noise in dark pixels, came out up to 1.2x the measured relmse).
// Non-finite pixels (the frame loop writes them black and counts them) are left out.
#pragma once

#include <cstdint>

#include "razor/render/image.h"
#include "razor/render/sample_film.h"

namespace razor {

inline constexpr double kRelMseEpsilon = 0.01;

struct ImageError {
  double mse = 0, relmse = 0, relativeRmse = 0;
  uint64_t values = 0;  // pixel channels measured
};

struct SamplingErrorEstimate {
  ImageError error;
  int samples[2] = {0, 0};  // per pixel, in half 0 and half 1
  // The estimate needs samples in both halves (a film of one sample per pixel has none).
  bool available() const { return samples[0] > 0 && samples[1] > 0; }
};

// The film's sampling error from its halves. `perPixel`, when given, receives each pixel's
// relmse term per channel, k (A - B)^2 / (M^2 + eps): its mean is the estimate's relmse.
SamplingErrorEstimate estimateSamplingError(const SampleFilm& film, Image* perPixel = nullptr);

// Each pixel's k (A - B)^2 per channel, the film's estimated squared sampling error before any
// division: a progressive render keeps it per pass, to judge every pass against the frame's
// image as that improves (render/progressive_plan.h).
Image samplingSquaredError(const SampleFilm& film);
// The mean of squared / (scale^2 + eps) over every finite value (eps = kRelMseEpsilon): the
// relmse of those squared errors relative to `scale` (same size; throws razor::Error otherwise).
double relativeMeanSquare(const Image& squared, const Image& scale);

// `image` against `reference`, same size (throws razor::Error otherwise).
ImageError measureImageError(const Image& image, const Image& reference);

}  // namespace razor
