"""Batch comparison (paper Figure 7) with the Embree tracer in Mental Ray's place.

Paper setting: 1024 x 1024, 16x supersampling, 96 shadow rays per pixel per light, two lights,
two threads; Courtyard and Forest; Razor was 3.6x to 7.3x faster than Mental Ray. Here both
renderers run at `high` quality with --spp 16: 8 shadow rays per light per sample, i.e. 128 per
pixel per light (the CLI has no shadow-ray option and the presets give 4 or 8 per sample; 96
would need 6), two area lights in both scenes, two threads. The speedup is Embree's whole frame
over Razor's (time_total_s: build + trace + shade), measured side by side in one run, medians of
3. The Embree tracer refits frame to frame, but a one-frame job is a full build.

A timing experiment: jobs one at a time.
Expected wall time on a 2-core machine:
  quick: 128 x 128, 16 spp, courtyard size 2 and forest, 2 variants x 3 reps -> about 1-2 minutes
  full:  1024 x 1024, 16 spp, Courtyard size 16 and Forest, 2 variants x 3 reps -> 1-3 hours
"""

EXPERIMENT = {
    "name": "batch_comparison",
    "description": "Whole-frame time of Razor against the Embree tracer at batch-render settings.",
    "feeds": "Figure 7 (Razor vs a batch renderer: 3.6x-7.3x faster)",
    "timing": True,
    "base": {
        "frames": [0],
        "variants": ["full", "embree"],
        "qualities": ["high"],
        "threads": [2],
        "spp": [16],
        "repetitions": 3,
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, {"name": "forest", "size": 1}],
            "resolutions": [[128, 128]],
            "timeout_s": 600,
            "budget_s": 120,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": 16}, {"name": "forest", "size": 1}],
            "resolutions": [[1024, 1024]],
            "timeout_s": 7200,
            "budget_s": 10800,
        },
    },
}
