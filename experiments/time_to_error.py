"""Time to reach an error (issue 18, item 3): `--target-error` against fixed samples per pixel,
Razor against the Embree tracer, and the calibration of the error the renderer estimates.

For each scene and renderer (`full`: Razor; `embree`: the Embree tracer on Razor's shading and
sampler):
  target<E>  `--target-error E --metric relmse`: the renderer chooses the samples per pixel and
             the shadow and AO rays per sample, in passes, until its own estimate of the
             relative MSE (from the two half-sample films, razor/render/error_estimate.h) is at
             most E (razor/render/progressive_plan.h)
  spp<N>     N samples per pixel, fixed (the sweep the target runs are set beside)
  reference  the same renderer, geometry and quality settings at many samples per pixel and
             another sample seed (7 against 1), so that its noise is independent of the images
             it judges
Every image is measured against its own renderer's reference (razorlab/accuracy.py; no
`variant` in the reference): the measured relmse (image_relative_mse) is then the sampling
error the target controls, not the gap between the two renderers' geometry. The reference's
own noise adds to what is measured (the two are independent): the plots module takes the
reference's estimated relmse (its stats' sampling_error) off the measured value and keeps both
(razorlab/plots/time_to_error.py). The quick preset's second scene file is not a generated
scene (scenes/textured: textures, bump maps, Catmull-Clark), which the controller was never
tuned on. The fixed sweep keeps the balanced preset's shadow and AO rays (4, 4); the target runs
start there and choose their own; micropolygons stay at the preset's 4 px in both.

Time is the frame's time_total_s (build + every pass; for the Embree tracer its tessellation
and BVH build), one repetition in quick. The report scores two targets of the issue: the share
of target runs whose measured error is within 1.5x of the requested one (either side), and the
target runs' time against the fixed-spp sweep at equal measured error; and sets Razor's time
against the Embree tracer's at equal error beside the paper's Figure 7.

A timing experiment: jobs run one at a time. Expected wall time on a 2-core machine:
  quick: 64x64, courtyard size 2, shadow_wall and scenes/textured, 2 renderers x (4 targets + 6
         fixed spp + a 256-spp reference) = 66 jobs      -> about 1.5 minutes (measured: 80 s,
         with another process keeping one of the two cores busy)
  full:  128x128, and scenes/cornell besides: 88 jobs of 4x the quick run's pixels (the whole
         full preset's budget leaves it 5 minutes; lower targets need far costlier references)
                                                          -> about 5 minutes (not measured)
"""

_SEED, _REFERENCE_SEED = 1, 7


def _target(error: float) -> dict:
    return {"label": f"target{error:g}", "args": f"--sample-seed {_SEED} --target-error {error:g} --metric relmse"}


def _fixed(spp: int) -> dict:
    return {"label": f"spp{spp}", "spp": spp, "args": f"--sample-seed {_SEED}"}


def _settings(targets: list[float], fixed: list[int], reference_spp: int) -> list[dict]:
    reference = {"label": "reference", "spp": reference_spp, "args": f"--sample-seed {_REFERENCE_SEED}",
                 "repetitions": 1}
    return [_target(e) for e in targets] + [_fixed(n) for n in fixed] + [reference]


EXPERIMENT = {
    "name": "time_to_error",
    "description": "Wall time to reach a sampling error: --target-error runs and fixed samples per pixel, "
                   "Razor and the Embree tracer, each against its own converged reference; the calibration "
                   "of requested against measured error.",
    "feeds": "Issue 18 item 3 (time to error; the equal-error comparison the paper's Figure 7 wants)",
    "timing": True,
    "reference": {"setting": "reference"},
    "base": {
        "frames": [0],
        "variants": ["full", "embree"],
        "qualities": ["balanced"],
        "threads": "all",
        "repetitions": 1,
        "settings": _settings([3e-2, 1e-2, 3e-3, 1e-3], [2, 4, 8, 16, 32, 64], 256),
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, {"name": "shadow_wall", "size": 1},
                       {"name": "scenes/textured/scene.json"}],
            "resolutions": [[64, 64]],
            "timeout_s": 300,
            "budget_s": 100,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": 4}, {"name": "shadow_wall", "size": 1},
                       {"name": "scenes/textured/scene.json"}, {"name": "scenes/cornell/scene.json"}],
            "resolutions": [[128, 128]],
            "timeout_s": 1800,
            "budget_s": 300,
        },
    },
}
