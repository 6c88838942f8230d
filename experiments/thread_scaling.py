"""Thread scaling: render time against thread count, per quality (the paper's Figure 10).

Speedup is measured against 1 thread in the same run, efficiency = speedup / threads. The
thread list is "scaling": 1, 2, 4, ... up to and including the number of usable cores of the
machine running the jobs, computed at run time, so the same command measures more cores on a
larger machine. The paper reports speedups of 6.21-7.17 on 8 cores at balanced and high, and
lower at fast (each core rebuilds the upper kD-tree levels). The full preset's Courtyard64 at
1 thread also gives the rays/s-per-core figure (paper: 1.3M rays/s, 72 rays/pixel).

A timing experiment: jobs run one at a time (run_experiment.py refuses --jobs > 1 for it),
and repetitions are the outer loop so that slow drift of the machine hits every setting alike.

Expected wall time on a 2-core machine (threads 1 and 2; design budget, correct it from the
"wall" line reproduce.py prints once the renderer exists):
  quick: 2 scenes x 2 qualities x 2 thread counts x 3 repetitions = 24 jobs, a few seconds
         each at 256x256                                     -> about 2-4 minutes
  full:  2 scenes x 3 qualities x 2 thread counts x 3 repetitions = 36 jobs at 1024x1024,
         Courtyard64 on one core near a minute per job      -> about 30-60 minutes
         (on 8 cores: 4 thread counts, 72 jobs)
"""

EXPERIMENT = {
    "name": "thread_scaling",
    "description": "Render time, speedup and parallel efficiency against thread count.",
    "feeds": "Figure 10 (parallel speedup per quality setting); Section 5.1 rays/s per core",
    "timing": True,
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, {"name": "forest", "size": 1}],
            "frames": [0],
            "variants": ["full"],
            "qualities": ["fast", "balanced"],
            "threads": "scaling",
            "resolutions": [[256, 256]],
            "spp": [None],
            "repetitions": 3,
            "timeout_s": 300,
            "budget_s": 240,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": 64}, {"name": "forest", "size": 1}],
            "frames": [0],
            "variants": ["full"],
            "qualities": ["fast", "balanced", "high"],
            "threads": "scaling",
            "resolutions": [[1024, 1024]],
            "spp": [None],
            "repetitions": 3,
            "timeout_s": 3600,
            "budget_s": 3600,
        },
    },
}
