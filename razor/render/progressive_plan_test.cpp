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

// The film of these passes, were their samples independent: n samples at relmse sum n_p v_p / n^2.
std::pair<int, double> filmOf(const std::vector<PassMeasure>& passes) {
  int n = 0;
  double sum = 0;
  for (const PassMeasure& p : passes) n += p.samples, sum += p.samples * p.variancePerSample();
  return {n, sum / (double(n) * n)};
}

SampleModel fit(const std::vector<PassMeasure>& passes) {
  const auto [n, relmse] = filmOf(passes);
  return fitSampleModel(passes, n, relmse);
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
  const SampleModel m = fit(passes);
  EXPECT_NEAR(m.camera, kFrame.camera, 1e-9);
  EXPECT_NEAR(m.shadow, kFrame.shadow, 1e-9);
  EXPECT_NEAR(m.ao, kFrame.ao, 1e-9);
  EXPECT_NEAR(m.cameraSeconds, kFrame.cameraSeconds, 1e-12);
  EXPECT_NEAR(m.shadowSeconds, kFrame.shadowSeconds, 1e-12);
  EXPECT_NEAR(m.aoSeconds, kFrame.aoSeconds, 1e-12);
}

// A pass's camera term depends on its size (how finely its samples cover the pixel), its rays'
// terms do not; an effect's seconds per sample are a fixed part (its batches' setup) plus a
// marginal cost per ray. The fit gives the rays' terms and marginal costs, the camera's of the
// last pass's size (less what the film gains over independent samples), with the effects'
// fixed parts in the camera's seconds.
TEST(ProgressivePlan, FitTakesTheCameraTermOfTheLastPassSizeAndTheRaysMarginalCosts) {
  constexpr double kShadowSetup = 3e-4, kAoSetup = 5e-4;
  const auto pass = [&](RayCounts rays, int samples, double camera) {
    PassMeasure p = measured(rays, samples);
    p.relmse += (camera - kFrame.camera) / samples;
    const double shadow = p.shadowShare * p.seconds + samples * kShadowSetup;
    const double ao = p.aoShare * p.seconds + samples * kAoSetup;
    p.seconds += samples * (kShadowSetup + kAoSetup);
    p.shadowShare = shadow / p.seconds;
    p.aoShare = ao / p.seconds;
    return p;
  };
  const std::vector<PassMeasure> passes = {pass({4, 4}, 2, 0.5), pass({1, 4}, 2, 0.5), pass({4, 1}, 2, 0.5),
                                           pass({2, 2}, 18, 0.1), pass({2, 8}, 60, 0.03)};
  const auto [n, relmse] = filmOf(passes);
  const SampleModel m = fitSampleModel(passes, n, relmse);
  EXPECT_NEAR(m.camera, 0.03, 1e-9);
  // A film whose samples stratify each other is below what independent samples give: the
  // camera's term loses that gain per sample, n (E_independent - E).
  EXPECT_NEAR(fitSampleModel(passes, n, relmse * 0.9).camera, std::max(0.03 - n * relmse * 0.1, 0.05 * 60 * passes.back().relmse), 1e-9);
  EXPECT_NEAR(m.shadow, kFrame.shadow, 1e-9);
  EXPECT_NEAR(m.ao, kFrame.ao, 1e-9);
  EXPECT_NEAR(m.shadowSeconds, kFrame.shadowSeconds, 1e-12);
  EXPECT_NEAR(m.aoSeconds, kFrame.aoSeconds, 1e-12);
  EXPECT_NEAR(m.cameraSeconds, kFrame.cameraSeconds + kShadowSetup + kAoSetup, 1e-12);
}

// A knob no pass varied has no lever: its noise is the camera term's.
TEST(ProgressivePlan, AKnobThePassesDidNotVaryFoldsIntoTheCameraTerm) {
  const std::vector<PassMeasure> passes = {measured({4, 4}, 2), measured({4, 4}, 4)};
  const SampleModel m = fit(passes);
  EXPECT_NEAR(m.camera, kFrame.variance({4, 4}), 1e-9);
  EXPECT_EQ(m.shadow, 0);
  EXPECT_EQ(m.ao, 0);
}

// The first pass at one ray per free knob, one probe per free knob at twice its count, then
// the counts the fitted model finds cheapest: the best power of two, next to the continuous
// optimum (s* = sqrt(shadow cameraSeconds / (camera shadowSeconds)) = 4.5, a* = 4.5).
TEST(ProgressivePlan, ProbesEachFreeKnobThenTakesTheModelsBestCounts) {
  const ProgressivePlan plan({4, 4}, true, true, 1e-3);
  std::vector<PassMeasure> passes;
  ProgressivePlan::Step step = plan.next(passes, 0, 0, 65536);
  EXPECT_EQ(step.rays, (RayCounts{1, 1}));
  EXPECT_EQ(step.samples, ProgressivePlan::kFirstPassSamples);
  passes.push_back(measured(step.rays, step.samples));
  step = plan.next(passes, 2, 0.5, 65534);
  EXPECT_EQ(step.rays, (RayCounts{2, 1}));
  passes.push_back(measured(step.rays, step.samples));
  step = plan.next(passes, 4, 0.3, 65532);
  EXPECT_EQ(step.rays, (RayCounts{1, 2}));
  passes.push_back(measured(step.rays, step.samples));
  const auto [n, relmse] = filmOf(passes);
  step = plan.next(passes, n, relmse, 65530);
  EXPECT_EQ(step.rays, plan.bestCounts(fitSampleModel(passes, n, relmse), passes));
  // Brute force over every allowed pair of powers of two (1..8: a factor 4 past the counts tried).
  double best = INFINITY;
  RayCounts expected;
  for (int s = 1; s <= 8; s *= 2)
    for (int a = 1; a <= 8; a *= 2) {
      const double cost = kFrame.variance({s, a}) * kFrame.seconds({s, a});
      if (cost < best) best = cost, expected = {s, a};
    }
  // The last pass's counts (the AO probe's, 1 and 2) stay unless the best is 15% cheaper.
  const double incumbent = kFrame.variance({1, 2}) * kFrame.seconds({1, 2});
  EXPECT_EQ(step.rays, (best < 0.85 * incumbent ? expected : RayCounts{1, 2}));
  EXPECT_NEAR(std::log2(step.rays.shadow), std::log2(continuousOptimum(kFrame.shadow, kFrame.shadowSeconds)), 1.0);
  EXPECT_NEAR(std::log2(step.rays.ao), std::log2(continuousOptimum(kFrame.ao, kFrame.aoSeconds)), 1.0);
}

// The model's best replaces the last pass's counts only by a margin: a fit from noisy timings
// would otherwise flip between near-equal counts, each new one costing a smaller pass.
TEST(ProgressivePlan, TheLastPassesCountsStayUnlessOthersAreClearlyCheaper) {
  const ProgressivePlan plan({4, 4}, true, true, 1e-3);
  std::vector<PassMeasure> passes = {measured({4, 4}, 2), measured({8, 4}, 2), measured({4, 8}, 2)};
  SampleModel model = kFrame;
  const double at = model.variance({4, 8}) * model.seconds({4, 8});
  // A frame whose best counts are far cheaper than the last pass's: they win.
  model.camera = 0.01;
  EXPECT_LT(model.variance(plan.bestCounts(model, passes)) * model.seconds(plan.bestCounts(model, passes)),
            0.85 * model.variance({4, 8}) * model.seconds({4, 8}));
  // kFrame itself: (4, 4) is 6% cheaper than (4, 8), not enough.
  EXPECT_GT(kFrame.variance({4, 4}) * kFrame.seconds({4, 4}), 0.85 * at);
  EXPECT_EQ(plan.bestCounts(kFrame, passes), (RayCounts{4, 8}));
}

// A render nearly at its target does not probe: the 1/n law asks 2 (2.5e-3 / 1e-3 - 1) = 3 more
// samples, fewer than the two probes' 2 each. The counts stay the frame's, with no lever
// to move them by.
TEST(ProgressivePlan, ARenderNearItsTargetDoesNotProbe) {
  const ProgressivePlan plan({4, 4}, true, true, 1e-3);
  const std::vector<PassMeasure> passes = {measured({4, 4}, 2)};
  const ProgressivePlan::Step step = plan.next(passes, 2, 2.5e-3, 65534);
  EXPECT_EQ(step.rays, (RayCounts{4, 4}));
  EXPECT_EQ(plan.next(passes, 2, 0.5, 65534).rays, (RayCounts{8, 4}));  // far from it: the shadow probe, from the first pass's counts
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

// Samples to the aim, 0.95 of the target: the fewest even count (within [2, n]: a pass at most
// doubles the film) whose combination with the film, weights 1 / variance, reaches it.
TEST(ProgressivePlan, SamplesToAimAreTheFewestThatReachIt) {
  const double target = 1e-3, aim = 0.95 * target;
  const ProgressivePlan plan({1, 1}, false, false, target);
  // A film of one pass of n samples of per-sample variance nE, weighted 1 / (nE).
  const auto film = [](int n, double relmse) {
    PassMeasure p = measured({1, 1}, n);
    p.relmse = relmse;
    p.weight = 1 / (n * relmse);
    return std::vector<PassMeasure>{p};
  };
  const auto predicted = [](int n, double filmRelMse, int m, double v) {  // inverse-variance weights
    return 1 / (n / (n * filmRelMse) + m / v) * 1.0;
  };
  for (auto [n, filmRelMse, v] : {std::tuple{8, 1.5e-3, 0.012}, std::tuple{8, 2e-3, 0.004}, std::tuple{16, 1.2e-3, 0.01}}) {
    SCOPED_TRACE(testing::Message() << n << " samples at " << filmRelMse << ", variance " << v);
    const int m = plan.samplesToAim(film(n, filmRelMse), filmRelMse, v, 0);
    EXPECT_EQ(m % 2, 0);
    EXPECT_LT(m, n);
    EXPECT_NEAR(ProgressivePlan::predictedRelMse(film(n, filmRelMse), filmRelMse, v, m, 0), predicted(n, filmRelMse, m, v), 1e-12);
    EXPECT_LE(predicted(n, filmRelMse, m, v), aim * (1 + 1e-12));
    if (m > 2) {
      EXPECT_GT(predicted(n, filmRelMse, m - 2, v), aim);
    }
  }
  // The 1/n law when the new samples are like the film's: 8 at 1.2e-3 need 8 (1.2e-3 / aim - 1) = 2.1 more.
  EXPECT_EQ(plan.samplesToAim(film(8, 1.2e-3), 1.2e-3, 8 * 1.2e-3, 0), 4);
  // Far from the target: at most the samples so far; at it: the least pass.
  EXPECT_EQ(plan.samplesToAim(film(8, 1e-1), 1e-1, 8 * 1e-1, 0), 8);
  EXPECT_EQ(plan.samplesToAim(film(8, 1e-4), 1e-4, 8 * 1e-4, 0), 2);
}

// A film that fell below what independent samples predict (its halves' sequences stratify
// across the passes) by 2^0.5 over a pass that doubled its samples shows an excess of 0.5, and
// the pass that follows is sized for it: fewer samples than the 1/n law asks, and the
// predicted error at the aim.
TEST(ProgressivePlan, TheFilmsFasterConvergenceIsMeasuredAndSizesTheNextPass) {
  constexpr double kPerSample = 0.02;  // what each pass alone shows
  std::vector<PassMeasure> passes;
  for (int samples : {2, 2, 4, 8}) {
    PassMeasure p = measured({1, 1}, samples);
    p.relmse = kPerSample / samples;
    p.weight = 1 / kPerSample;
    passes.push_back(p);
  }
  passes[2].filmRelMse = kPerSample / 8;  // 8 samples so far, as independent ones
  const double independent = (64 * kPerSample / 8 + 8 * kPerSample) / 256;
  passes[3].filmRelMse = independent / std::sqrt(2.0);
  EXPECT_NEAR(ProgressivePlan::convergenceExcess(passes), 0.5, 1e-9);
  const ProgressivePlan plan({1, 1}, false, false, 5e-4);
  const double film = passes[3].filmRelMse;
  const int faster = plan.samplesToAim(passes, film, kPerSample, 0.5), plain = plan.samplesToAim(passes, film, kPerSample, 0);
  EXPECT_LT(faster, plain);
  EXPECT_LE(ProgressivePlan::predictedRelMse(passes, film, kPerSample, faster, 0.5), 0.95 * 5e-4);
  EXPECT_GT(ProgressivePlan::predictedRelMse(passes, film, kPerSample, faster - 2, 0.5), 0.95 * 5e-4);
  // A pass that fell no faster than independent samples: no excess (nor below 0 from noise).
  passes[3].filmRelMse = 2 * independent;
  EXPECT_EQ(ProgressivePlan::convergenceExcess(passes), 0.0);
}

// The last pass, whose fewest samples at the best counts would pass the aim: the cheapest counts
// whose two samples the model still predicts at the aim (brute force over the candidates, 1..16:
// a factor 4 past the counts tried), and the best counts themselves when two of theirs do not
// reach it.
TEST(ProgressivePlan, ALastPassThatWouldPassTheAimByFarTakesTheCheapestCountsThatReachIt) {
  const std::vector<PassMeasure> passes = {measured({1, 1}, 2), measured({2, 1}, 2), measured({1, 2}, 2),
                                           measured({4, 4}, 8)};
  const double film = filmOf(passes).second;
  const auto predicted = [&](RayCounts r) {
    return ProgressivePlan::predictedRelMse(passes, film, kFrame.variance(r), ProgressivePlan::kFirstPassSamples, 0);
  };
  const RayCounts best{4, 4};
  int landings = 0;
  for (double scale : {0.9, 0.97, 1.0, 1.03, 1.1}) {
    const double target = predicted({1, 1}) / 0.95 * scale;
    SCOPED_TRACE(testing::Message() << "target " << target);
    const ProgressivePlan plan({4, 4}, true, true, target);
    const RayCounts chosen = plan.lightestLanding(kFrame, passes, film, 0, best, kFrame.variance(best));
    if (predicted(best) > 0.95 * target) {
      EXPECT_EQ(chosen, best);
      continue;
    }
    ++landings;
    EXPECT_LE(predicted(chosen), 0.95 * target);
    EXPECT_LE(kFrame.seconds(chosen), kFrame.seconds(best));
    for (int s = 1; s <= 16; s *= 2)
      for (int a = 1; a <= 16; a *= 2)
        if (kFrame.seconds({s, a}) < kFrame.seconds(chosen)) EXPECT_GT(predicted({s, a}), 0.95 * target) << s << " " << a;
  }
  EXPECT_GE(landings, 3);  // the targets around (1, 1)'s landing, not only ones where nothing lands
  // A target two samples at the best counts do not reach: those counts.
  const ProgressivePlan tight({4, 4}, true, true, predicted(best) / 2);
  EXPECT_EQ(tight.lightestLanding(kFrame, passes, film, 0, best, kFrame.variance(best)), best);
}

}  // namespace razor
