"""What accuracy costs in time: each quality knob swept alone around a base setting, for Razor
and the Embree tracer, every image measured against one converged reference per scene.

Knobs (one at a time, the others held at the base, which spells out the balanced preset: 4
samples per pixel, 4 shadow rays per sample per area light, 4 ambient occlusion rays per
sample, 4-pixel micropolygons):
  spp     samples per pixel (--spp)
  shadow  shadow rays per sample per area light (--shadow-rays)
  ao      ambient occlusion rays per sample (--ao-rays)
  mp      the LOD threshold, the micropolygon edge target in pixels (--micropolygon-pixels)
The CLI has no separate shading-rate option: in Razor the micropolygon size also sets the
shading rate of phase one (the grid vertices shaded per pixel), so the mp sweep is the
shading-rate sweep as well. On the generated Courtyard and Forest it is a pure LOD sweep:
they carry no texture or bump map, so phase one shades nothing there (phase_one_vertices is
0 in their stats; the report says so when the CSV shows it).

Renderers: `full` (Razor) and `embree` (the Embree tracer: the same scenes and Razor's shading
and sampler on a tessellation made before the frame). The reference is Razor's render at
16x the base samples (64 spp quick, 256 full) with 0.5-pixel micropolygons and another
sample seed than the sweep (7 against 1), so that its noise is independent of the images it
judges; the experiment's `reference` names the variant, so every image of both renderers is
measured against that one image (razorlab/accuracy.py): HDR-FLIP (image_mean_flip) and
relative RMSE / RMSE (image_relative_rmse, image_rmse). Razor makes the reference because its
lazy engine builds only what rays touch: the Embree tracer tessellates every patch first, and
at 0.5-pixel micropolygons it needs about 10 GB at 256x256 and far more at 1024x1024. In the
quick preset the Embree tracer renders the reference setting too, and its error there is how
far apart the two renderers converge (the floor under which their errors say nothing); in
the full preset the reference and the 1-pixel micropolygons are Razor's alone (the setting's
`variants`). The reference's own noise is a floor as well: about 0.02 relative RMSE at 64 spp
on these scenes, which the best swept settings (about 0.04) are not far above in the quick
preset.

Time is the frame's time_total_s (build + trace + shade; for the Embree tracer the
tessellation and BVH build are part of it), median over repetitions; the figure puts error
against time per knob, with each renderer's Pareto front over all its settings (no other
setting of that renderer both faster and more accurate; razorlab/analysis.py, pareto_front).

A timing experiment: jobs run one at a time. Expected wall time on a 2-core machine:
  quick: 128x128, courtyard size 2 and forest size 1, base + 2 values per knob = 9 settings x
         2 renderers x 2 repetitions = 72 jobs of 0.3-3 s, plus the reference of each
         renderer once (Razor's about 10 s on Courtyard and 20 s on Forest)
                                                       -> about 2.5 minutes (measured: 148 s)
  full:  512x512, Courtyard size 16 and Forest, base + 17 sweep points (spp 1-32, shadow and
         AO rays 1-16, micropolygons 16-1 px; the Embree tracer to 2 px) x 2 repetitions,
         plus Razor's two 256-spp references: 16x the quick run's pixels (a knob sweep, not
         a paper-scale figure)                                          -> about 20-25 minutes
         (extrapolated from the quick run by pixel count; not measured)
"""

_SEED, _REFERENCE_SEED = 1, 7
_BASE = {"spp": 4, "shadow": 4, "ao": 4, "mp": 4}  # the balanced preset, spelled out
_FLAGS = {"shadow": "--shadow-rays", "ao": "--ao-rays", "mp": "--micropolygon-pixels"}


def _setting(label: str, knobs: dict, seed: int = _SEED, **extra) -> dict:
    """One point: spp as the job's spp (so the CSV's spp column is right), the rest as flags."""
    flags = " ".join(f"{flag} {knobs[k]:g}" for k, flag in _FLAGS.items())
    return {"label": label, "spp": knobs["spp"], "args": f"--sample-seed {seed} {flags}", **extra}


def _sweep(values: dict[str, list[float]], razor_only: dict[str, list[float]] | None = None) -> list[dict]:
    """The base, then each knob's other values with the rest at the base (labels: knob+value)."""
    points = [_setting("base", _BASE)]
    for knob, vals in values.items():
        for v in vals:
            extra = {"variants": ["full"]} if v in (razor_only or {}).get(knob, []) else {}
            points.append(_setting(f"{knob}{v:g}", {**_BASE, knob: v}, **extra))
    return points


def _reference(spp: int, **extra) -> dict:
    return _setting("reference", {**_BASE, "spp": spp, "mp": 0.5}, _REFERENCE_SEED, repetitions=1, **extra)


_QUICK = {"spp": [1, 16], "shadow": [1, 16], "ao": [1, 16], "mp": [16, 1]}
_FULL = {"spp": [1, 2, 8, 16, 32], "shadow": [1, 2, 8, 16], "ao": [1, 2, 8, 16], "mp": [16, 8, 2, 1]}

EXPERIMENT = {
    "name": "accuracy_vs_time",
    "description": "Image error (HDR-FLIP, relative RMSE) against frame time, one quality knob at a time, "
                   "Razor and the Embree tracer against one converged reference per scene.",
    "feeds": "Accuracy versus time for every quality knob (issue 6; the user's 'what accuracy costs in time')",
    "timing": True,
    "reference": {"setting": "reference", "variant": "full"},
    "base": {
        "frames": [0],
        "variants": ["full", "embree"],
        "qualities": ["balanced"],
        "threads": "all",
        "repetitions": 2,
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, {"name": "forest", "size": 1}],
            "resolutions": [[128, 128]],
            "settings": _sweep(_QUICK) + [_reference(64)],
            "timeout_s": 600,
            "budget_s": 110,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": 16}, {"name": "forest", "size": 1}],
            "resolutions": [[512, 512]],
            "settings": _sweep(_FULL, razor_only={"mp": [1]}) + [_reference(256, variants=["full"])],
            "timeout_s": 7200,
            "budget_s": 1500,
        },
    },
}
