"""What geometric accuracy costs in time: a sweep of the micropolygon size target.

For each target (micropolygon edge in pixels, `--micropolygon-pixels`) the frame's geometric
error (the distance of camera-ray hits from a quarter-pixel reference tessellation, in pixels:
`--geometric-error-probes`) and its image error against the finest setting's render (relative
RMSE and HDR-FLIP; same sample pattern, so the difference is geometry and the shading it
moves) are set against frame time. Scenes: displacement (a procedurally displaced surface,
where coarse levels miss detail) and forest (Catmull-Clark trunks and leaves).

Expected wall time on 2 cores: quick 2 scenes x 4 settings x 2 repetitions at 160x160
balanced, the 0.5-pixel reference several seconds a job: about 3 minutes (measured 280 s with 3 repetitions at 701ee71). Full: 1024x1024, five targets, 3
repetitions: about 20 minutes.
"""

_QUICK_SWEEP = [16, 4, 1]
_FULL_SWEEP = [16, 8, 4, 2, 1]


def _settings(sweep):
    return [{"label": f"mp{m}", "args": f"--micropolygon-pixels {m} --geometric-error-probes 64"} for m in sweep]


_REFERENCE = {"label": "reference", "args": "--micropolygon-pixels 0.5 --geometric-error-probes 64"}

EXPERIMENT = {
    "name": "lod_accuracy",
    "description": "Micropolygon size target against geometric error, image error and frame time.",
    "feeds": "Accuracy versus time for the LOD knob (issue 3; the user's 'what accuracy costs in time')",
    "timing": True,
    "reference": {"setting": "reference"},
    "base": {
        "scenes": [{"name": "displacement", "size": 1}, {"name": "forest", "size": 1}],
        "frames": [0],
        "variants": ["full"],
        "qualities": ["balanced"],
        "threads": "all",
        "extra_args": ["--sample-seed", "1"],
    },
    "presets": {
        "quick": {
            "resolutions": [[160, 160]],
            "repetitions": 2,
            "settings": _settings(_QUICK_SWEEP) + [_REFERENCE],
            "timeout_s": 600,
            "budget_s": 180,
        },
        "full": {
            "resolutions": [[1024, 1024]],
            "repetitions": 3,
            "settings": _settings(_FULL_SWEEP) + [_REFERENCE],
            "timeout_s": 3600,
            "budget_s": 1500,
        },
    },
}
