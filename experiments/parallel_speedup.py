"""Parallel speedup (the paper's Figure 10): frame time against thread count, per quality, and
a model of it that projects the speedup to more cores than the machine has.

Measured: speedup against 1 thread in the same run, efficiency = speedup / threads, for fast,
balanced and high on Courtyard and Forest. The thread list is "scaling": 1, 2, 4, ... up to
and including the number of usable cores of the machine running the jobs, computed at run time,
so the same command measures more cores on a larger machine. The paper reports speedups of
6.21-7.17 on 8 cores at balanced and high, and lower at fast (each core rebuilds the upper
kD-tree levels). Both ways of sharing the lazy kD-tree run (issue 4 item 2): `full`, one
tree all threads expand together, and `per_thread_trees`, a tree per thread as the paper's
system had; their speedups side by side show what the per-thread trees' repeated expansions
cost. The full preset's Courtyard64 at 1 thread also gives the rays/s-per-core
figure (paper: 1.3M rays/s, 72 rays/pixel).

Modelled (razorlab/analysis.py, speedup_model; every model column of the CSV, line of the
figure and row of the report is labelled "model"): per scene, quality and resolution,
    T(p) / T(1) = s + (1 - s) / p + c (p - 1)
  s  the serial fraction, measured from the 1-thread frame's stats: the share of time_total_s
     outside the parallel tile render, 1 - (time_trace_s + time_shade_s) / time_total_s, i.e.
     the engine's beginFrame (time_build_s: animation, and what an engine builds before the
     first ray) and the end-of-frame bookkeeping. Razor's lazy engine builds most of its tree
     inside the trace, in parallel, so its s is small; an eager engine's is not.
  c  the parallel overhead per added thread, as a fraction of T(1): redundant work (at fast
     quality every thread builds the same upper kD-tree levels), contention for the lazily
     built tree and memory, load imbalance over tiles. Fitted by least squares to the measured
     T(p) / T(1) at p = 2 .. nproc and clamped at 0.
  The projection S(p) = 1 / (s + (1 - s) / p + c (p - 1)) is given at 8 and 16 threads
  (model_speedup_at_8, model_speedup_at_16), beside the bound the serial fraction alone allows,
  1 / (s + (1 - s) / p) (model_amdahl_bound_at_8, _16: no overhead, and no dependence on the
  multi-thread timings); the CSV also holds model_serial_fraction, model_overhead_per_thread,
  model_fit_points, model_fit_rms_speedup, model_peak_threads and model_speedup at each row's
  own thread count. On a 2-core machine c rests on one point (the
  speedup at 2 threads), so the projection extrapolates one number by a factor of 4-8: it says
  what today's overhead would cost at 8 or 16 cores if it grew linearly with the thread count,
  not what a bigger machine measures (memory bandwidth, shared caches and a second socket are
  not in it). Run the same command on a bigger machine to test it.

A timing experiment: jobs run one at a time (run_experiment.py refuses --jobs > 1 for it),
and repetitions are the outer loop so that slow drift of the machine hits every setting alike.
The speedup is only as good as the machine is quiet: another process on the cores (a compile)
makes the 2-thread run look slower than it is, and the fitted overhead c absorbs it. Each row
records host_other_busy_cores (the cores other processes kept busy during the job, from
/proc/stat less the renderer's own CPU time); the report and the figure say when it was high.

Expected wall time on a 2-core machine (threads 1 and 2):
  quick: 2 scenes x 2 variants x 3 qualities x 2 thread counts x 2 repetitions = 48 jobs at
         128x128; fast and balanced under 2 s a job, high 2-5 s   -> about 90 s (one variant
         and 3 repetitions measured 68 s)
  full:  Courtyard64 and Forest at paper scale (spec.PAPER_SCENE_SIZES) x 2 variants x 3
         qualities x 2 thread counts x 2 repetitions = 48 jobs at 512x512; from single frames
         measured at 1024x1024 with 2 threads (Courtyard64 fast 4 s, balanced 24 s, high 53 s;
         Forest fast 24 s, balanced 108 s, high 380 s) scaled by pixels, a job at 1 thread
         about twice the 2-thread one                                   -> about 30-40 minutes
         (on 8 cores: 4 thread counts; on 16 cores: 5, each faster)
"""

EXPERIMENT = {
    "name": "parallel_speedup",
    "description": "Speedup and parallel efficiency against thread count per quality, with a model "
                   "(serial fraction from the stats, fitted per-thread overhead) projecting 8 and 16 cores.",
    "feeds": "Figure 10 (parallel speedup per quality setting); Section 5.1 rays/s per core",
    "timing": True,
    "speedup_model": True,
    "base": {
        "frames": [0],
        "variants": ["full", "per_thread_trees"],
        "qualities": ["fast", "balanced", "high"],
        "threads": "scaling",
        "spp": [None],
        "repetitions": 2,
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, {"name": "forest", "size": 1}],
            "resolutions": [[128, 128]],
            "timeout_s": 300,
            "budget_s": 90,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": "paper"}, {"name": "forest", "size": "paper"}],
            "resolutions": [[512, 512]],
            "timeout_s": 3600,
            "budget_s": 2200,
        },
    },
}
