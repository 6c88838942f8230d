"""Batch comparison (paper Figure 7) with the Embree tracer in Mental Ray's place.

Paper setting: 1024 x 1024, 16x supersampling, 96 shadow rays per pixel per light, two lights,
two threads; Courtyard64 and Forest; Razor was 3.6x to 7.3x faster than Mental Ray. Here both
renderers run the `batch` quality preset, which is that setting: 16 samples per pixel, 6 shadow
rays per light per sample (96 per pixel per light), 6 AO rays, micropolygons of at most 2
pixels in area; two area lights in both scenes, two threads. The full preset renders the paper's
scale (spec.PAPER_SCENE_SIZES: Courtyard64 and a Forest of 562K base patches). The speedup is
Embree's whole frame over Razor's (time_total_s: build + trace + shade), measured side by side
in one run, medians. The Embree tracer refits frame to frame, but a one-frame job is a full
build.

A timing experiment: jobs one at a time.
Expected wall time on a 2-core machine:
  quick: 128 x 128, courtyard size 2 and forest size 1, 2 variants x 3 reps -> about 1-2 minutes
  full:  1024 x 1024, Courtyard64 and Forest at paper scale, 2 variants x 2 reps -> see budget_s
"""

EXPERIMENT = {
    "name": "batch_comparison",
    "description": "Whole-frame time of Razor against the Embree tracer at batch-render settings.",
    "feeds": "Figure 7 (Razor vs a batch renderer: 3.6x-7.3x faster)",
    "timing": True,
    "base": {
        "frames": [0],
        "variants": ["full", "embree"],
        "qualities": ["batch"],
        "threads": [2],
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, {"name": "forest", "size": 1}],
            "resolutions": [[128, 128]],
            "repetitions": 3,
            "timeout_s": 600,
            "budget_s": 40,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": "paper"}, {"name": "forest", "size": "paper"}],
            "resolutions": [[1024, 1024]],
            "repetitions": 2,
            "timeout_s": 7200,
            # Measured per frame (2 threads): Courtyard64 at 1024^2 Razor 88 s, Embree 161 s;
            # Forest at 512^2 Razor 171 s, Embree 36 s (about 4x that at 1024^2).
            "budget_s": 2400,
        },
    },
}
