"""Adaptive versus uniform level of detail on the shadow-wall scene (the paper's Figure 9).

The wall behind the camera is seen only by the soft-shadow rays of the foreground. Adaptive
LOD (variant full) lets those rays, whose beams widen towards the light, intersect the wall at
coarse levels; uniform LOD (variant uniform_lod) tessellates everything at the one level the
nearest visible geometry needs. Measured: frame time, geometry memory built for the frame
(built_memory_bytes) and the process's peak resident set, micropolygons made, and cache
misses. This machine exposes no hardware cache counters to `perf stat`, so the "cachegrind"
setting runs a crop window of the same frame (same camera, same level of detail) under
valgrind's cachegrind simulating the paper machine's caches (32 KB L1d, 4 MB 16-way L2):
"auto" picks perf where it works, and the CSV says which tool counted (cache_tool).

The paper: 92 s vs 139 s (1.51x), 247 MB vs 3,694 MB (15x), 7.6x the L2 misses for uniform.
Our targets (issue 3): uniform needs at least 10x the memory and 1.3x the time.

Expected wall time on 2 cores: quick 2 variants x 3 repetitions at 512x512 balanced, a few
seconds each, plus two cachegrind runs of a 128x64 crop (about 30 s each): about 2 minutes.
Full: 1024x1024, a 256x128 crop under cachegrind: about 10 minutes.
"""

EXPERIMENT = {
    "name": "adaptive_lod",
    "description": "Per-ray adaptive LOD against one uniform LOD on the shadow-wall scene: time, memory, "
                   "micropolygons and cache misses.",
    "feeds": "Figure 9 (adaptive vs uniform LOD)",
    "timing": True,
    "base": {
        "scenes": [{"name": "shadow_wall", "size": 1}],
        "frames": [0],
        "variants": ["full", "uniform_lod"],
        "qualities": ["balanced"],
        "repetitions": 3,
    },
    "presets": {
        "quick": {
            "threads": [1],
            "resolutions": [[512, 512]],
            "settings": [
                {"label": "frame"},
                {"label": "cachegrind", "cache_profile": "auto", "args": "--crop 192,352,128,64",
                 "repetitions": 1},
            ],
            "timeout_s": 600,
            "budget_s": 110,
        },
        "full": {
            "threads": "all",
            "resolutions": [[1024, 1024]],
            "settings": [
                {"label": "frame"},
                {"label": "cachegrind", "cache_profile": "auto", "args": "--crop 384,704,256,128",
                 "repetitions": 1},
            ],
            "timeout_s": 3600,
            "budget_s": 900,
        },
    },
}
