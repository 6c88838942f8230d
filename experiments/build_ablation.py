"""Build ablation: kD-tree build and trace time with lazy, hierarchical and scan build on and off
(the paper's Figure 8, Section 5.3).

Courtyard from frame 0 (standing in the west gate looking along the rows: high depth complexity,
few visible polygons) and frame 30 (from above: low depth complexity, many visible polygons), one
thread, fast quality with patch tessellation nearly off (micropolygons of 1000 pixels: every
patch stays at its cage level), all eight combinations of the three build techniques:

  full (lazy+hier+scan), no_lazy, no_hier, sort_build, no_lazy_no_hier, no_lazy_sort_build,
  no_hier_sort_build, no_lazy_no_hier_sort_build (eager sorting build over all geometry).

Each frame is rendered with --repeat-trace: the pixels a second time before the engine discards
what the first pass built, so the second pass is pure trace (and shade) time, as the paper
measured it; build time = first pass (build before the first ray + render) - second pass. The
stats also give the tree's quality (kd_sah_cost over the built nodes, and the retrace time of an
eager hierarchical tree against the eager tree over all geometry) and the laziness (scene-graph
nodes opened, base patches bounded, kD nodes made, per frame).

A timing experiment (jobs one at a time). Expected wall time on a 2-core machine:
  quick: courtyard size 4, 256x256, 2 frames x 8 variants x 3 repetitions = 48 jobs of about
         1-3 s                                      -> about 1.5-2 minutes (measured 51 s)
  full:  Courtyard64 (606K base patches), 1024x1024, 2 frames x 8 variants x 3 repetitions =
         48 jobs of 5-60 s (the eager sorting build over all geometry is the slowest)
                                                                 -> about 10-15 minutes
"""

VARIANTS = [
    "full", "no_lazy", "no_hier", "sort_build",
    "no_lazy_no_hier", "no_lazy_sort_build", "no_hier_sort_build", "no_lazy_no_hier_sort_build",
]

EXPERIMENT = {
    "name": "build_ablation",
    "description": "kD-tree build and trace time for every combination of lazy, hierarchical "
                   "and scan build, at a high and a low depth-complexity viewpoint.",
    "feeds": "Figure 8 (build techniques); Section 4.2.2 (tree quality of the hierarchical build)",
    "timing": True,
    "base": {
        "frames": [0, 30],
        "variants": VARIANTS,
        "qualities": ["fast"],
        "threads": [1],
        "spp": [1],
        "repetitions": 3,
        "extra_args": ["--repeat-trace", "--micropolygon-pixels", "1000"],
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 4}],
            "resolutions": [[256, 256]],
            "timeout_s": 300,
            "budget_s": 90,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": "paper"}],
            "resolutions": [[1024, 1024]],
            "timeout_s": 1800,
            "budget_s": 900,
        },
    },
}
