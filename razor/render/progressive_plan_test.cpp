#include "razor/render/progressive_plan.h"

#include <gtest/gtest.h>

#include <cmath>

namespace razor {

namespace {

// A frame whose samples follow the plan's model exactly.
const SampleModel kFrame{0.2, 0.8, 0.4, 1e-3, 2e-4, 1e-4};

// What a pass of `samples` at `rays` measures on kFrame: its relmse (variance / samples) and its
// time split by effect; `extraSeconds` stands for a lazy engine's builds in the pass.
PassMeasure measured(RayCounts rays, int samples, double extraSeconds = 0) {
  PassMeasure p;
  p.rays = rays;
  p.samples = samples;
  p.relmse = kFrame.variance(rays) / samples;
  const double shadow = samples * rays.shadow * kFrame.shadowSeconds, ao = samples * rays.ao * kFrame.aoSeconds;
  p.seconds = samples * kFrame.seconds(rays) + extraSeconds;
  p.shadowShare = shadow / p.seconds;
  p.aoShare = ao / p.seconds;
  return p;
}

double continuousOptimum(double variance, double seconds) {
  return std::sqrt(variance * kFrame.cameraSeconds / (kFrame.camera * seconds));
}

}  // namespace

// Three passes that vary each knob give the three variance terms exactly; the seconds per ray
// come from the effects' shares, the first pass (a lazy engine's builds) left out.
TEST(ProgressivePlan, FitRecoversTheModelsTerms) {
  const std::vector<PassMeasure> passes = {measured({4, 4}, 2, 5.0), measured({1, 4}, 2), measured({4, 1}, 2),
                                           measured({8, 2}, 6)};
  const SampleModel m = fitSampleModel(passes);
  EXPECT_NEAR(m.camera, kFrame.camera, 1e-9);
  EXPECT_NEAR(m.shadow, kFrame.shadow, 1e-9);
  EXPECT_NEAR(m.ao, kFrame.ao, 1e-9);
  EXPECT_NEAR(m.cameraSeconds, kFrame.cameraSeconds, 1e-12);
  EXPECT_NEAR(m.shadowSeconds, kFrame.shadowSeconds, 1e-12);
  EXPECT_NEAR(m.aoSeconds, kFrame.aoSeconds, 1e-12);
}

// A knob no pass varied has no lever: its noise is the camera term's.
TEST(ProgressivePlan, AKnobThePassesDidNotVaryFoldsIntoTheCameraTerm) {
  const std::vector<PassMeasure> passes = {measured({4, 4}, 2), measured({4, 4}, 4)};
  const SampleModel m = fitSampleModel(passes);
  EXPECT_NEAR(m.camera, kFrame.variance({4, 4}), 1e-9);
  EXPECT_EQ(m.shadow, 0);
  EXPECT_EQ(m.ao, 0);
}

// The first pass at the frame's counts, one probe per free knob at a quarter of its count, then
// the counts the fitted model finds cheapest: the best power of two, next to the continuous
// optimum (s* = sqrt(shadow cameraSeconds / (camera shadowSeconds)) = 4.5, a* = 4.5).
TEST(ProgressivePlan, ProbesEachFreeKnobThenTakesTheModelsBestCounts) {
  const ProgressivePlan plan({4, 4}, true, true, 1e-3);
  std::vector<PassMeasure> passes;
  ProgressivePlan::Step step = plan.next(passes, 0, 0, 65536);
  EXPECT_EQ(step.rays, (RayCounts{4, 4}));
  EXPECT_EQ(step.samples, ProgressivePlan::kFirstPassSamples);
  passes.push_back(measured(step.rays, step.samples));
  step = plan.next(passes, 2, 0.5, 65534);
  EXPECT_EQ(step.rays, (RayCounts{1, 4}));
  passes.push_back(measured(step.rays, step.samples));
  step = plan.next(passes, 4, 0.3, 65532);
  EXPECT_EQ(step.rays, (RayCounts{4, 1}));
  passes.push_back(measured(step.rays, step.samples));
  step = plan.next(passes, 6, 0.2, 65530);
  const SampleModel fitted = fitSampleModel(passes);
  EXPECT_EQ(step.rays, plan.bestCounts(fitted, passes));
  // Brute force over every allowed pair of powers of two (1..16: a factor 4 past the counts tried).
  double best = INFINITY;
  RayCounts expected;
  for (int s = 1; s <= 16; s *= 2)
    for (int a = 1; a <= 16; a *= 2) {
      const double cost = kFrame.variance({s, a}) * kFrame.seconds({s, a});
      if (cost < best) best = cost, expected = {s, a};
    }
  EXPECT_EQ(step.rays, expected);
  EXPECT_NEAR(std::log2(step.rays.shadow), std::log2(continuousOptimum(kFrame.shadow, kFrame.shadowSeconds)), 1.0);
  EXPECT_NEAR(std::log2(step.rays.ao), std::log2(continuousOptimum(kFrame.ao, kFrame.aoSeconds)), 1.0);
}

// A knob that is not free (given by the user, or its effect off) never changes and is not probed.
TEST(ProgressivePlan, AFixedKnobStaysAsGiven) {
  for (RayCounts start : {RayCounts{4, 0}, RayCounts{0, 0}}) {
    const ProgressivePlan plan(start, false, true, 1e-3);
    std::vector<PassMeasure> passes = {measured(start, 2)};
    for (int pass = 0; pass < 4; ++pass) {
      const ProgressivePlan::Step step = plan.next(passes, 2 * (pass + 1), 0.1, 1000);
      EXPECT_EQ(step.rays, start);
      passes.push_back(measured(step.rays, step.samples));
    }
  }
}

// Samples to the aim, 0.95 of the target, with equal weights: (n^2 E + m v) / (n + m)^2. The
// fewest even count that gets there, within [2, 3 n].
TEST(ProgressivePlan, SamplesToAimAreTheFewestThatReachIt) {
  const double target = 1e-3, aim = 0.95 * target;
  const ProgressivePlan plan({1, 1}, false, false, target);
  const auto predicted = [](int n, double filmRelMse, int m, double v) {
    return (double(n) * n * filmRelMse + m * v) / ((n + m) * double(n + m));
  };
  for (auto [n, filmRelMse, v] : {std::tuple{8, 2e-3, 0.016}, std::tuple{8, 2e-3, 0.004}, std::tuple{16, 1.2e-3, 0.05}}) {
    SCOPED_TRACE(testing::Message() << n << " samples at " << filmRelMse << ", variance " << v);
    const int m = plan.samplesToAim(v, n, filmRelMse);
    EXPECT_EQ(m % 2, 0);
    EXPECT_LE(predicted(n, filmRelMse, m, v), aim * (1 + 1e-12));
    if (m > 2) EXPECT_GT(predicted(n, filmRelMse, m - 2, v), aim);
  }
  // The 1/n law when the new samples are like the film's: 8 at 2e-3 need 8 (2e-3 / aim - 1) = 8.8 more.
  EXPECT_EQ(plan.samplesToAim(8 * 2e-3, 8, 2e-3), 10);
  // Far from the target: at most three times the samples so far; at it: the least pass.
  EXPECT_EQ(plan.samplesToAim(8 * 1e-1, 8, 1e-1), 24);
  EXPECT_EQ(plan.samplesToAim(8 * 1e-4, 8, 1e-4), 2);
}

}  // namespace razor
