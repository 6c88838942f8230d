"""Rays per second per core (paper 5.1), Razor beside the Embree tracer on the same frames.

Both renderers trace the same ray population (same camera, sampler, shading and effects; the
Embree tracer's only change is visibility), so rays/s compares the engines. Two figures per run:
  trace only      rays_total / time_trace_s (time inside visibility queries; Razor's lazy
                  builds happen inside them and count)
  with build      rays_total / time_total_s (the frame's tessellation and BVH build included)
per core = divided by the thread count. Variants: full (Razor, SIMD packets), single_ray (Razor,
every ray alone: what the packets gain), patch_lattices (Razor without the merged multi-scale
kD-tree: what that tree gains), embree (Embree, a LOW-quality
rebuild every frame) and embree_refit (refit from frame to frame; a one-frame job is a full build
at refit quality); where Razor traces packets the Embree tracer hands camera rays to
rtcIntersect16 (coherent) too. The paper's
Courtyard64 figure is 1.3M rays/s on one core at 1024 x 1024, 72 rays/pixel (2007 hardware).

A timing experiment: jobs run one at a time, repetitions are the outer loop, medians of 3.
Expected wall time on a 2-core machine:
  quick: courtyard size 2 at 256 x 256, balanced, 1 thread, 5 variants x 3 reps -> about 40 s
  full:  Courtyard64 at 1024 x 1024, balanced, 1 thread, 5 variants x 3 reps (a frame 24 s
         with 2 threads, Embree 17 s)                                    -> about 10-15 minutes
"""

EXPERIMENT = {
    "name": "rays_per_second",
    "description": "Rays/s per core of Razor and of the Embree tracer, trace only and with build time.",
    "feeds": "Section 5.1 (rays/s per core); issue 6 target: Razor trace-only rays/s >= 0.5x Embree's",
    "timing": True,
    "base": {
        "frames": [0],
        "variants": ["full", "single_ray", "patch_lattices", "embree", "embree_refit"],
        "qualities": ["balanced"],
        "threads": [1],
        "spp": [None],
        "repetitions": 3,
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}],
            "resolutions": [[256, 256]],
            "timeout_s": 300,
            "budget_s": 50,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": "paper"}],
            "resolutions": [[1024, 1024]],
            "timeout_s": 3600,
            "budget_s": 800,
        },
    },
}
