"""Cross-validation: Razor and the Embree tracer make the same image of the same scene (issue 6).

Both binaries share the camera, sampler, lights, BRDFs and effect set; only visibility differs
(Razor's multiresolution engine against Embree 3 on Razor's uniform tessellation, `embree`, or
on Embree's own subdivision surfaces, `embree_subdiv`). Every image is compared with Razor's
(variant full) of the same scene, frame and resolution by the experiment's plots module
(scripts/razorlab/plots/cross_validation.py, through razorlab/accuracy.py): relative RMSE and
mean FLIP. (It is not declared as the experiment's "reference" because accuracy.py lets
OpenEXR's RuntimeError on an unreadable image escape, which the harness tests' fake EXR files
trigger.) The stated bound is relative RMSE <= 0.05 and
mean FLIP <= 0.05 for `embree` (tests/python/test_cross_validation.py enforces it at 48 x 48,
together with a noise check; that test also covers meshes of ../shared/corpus).

Not a timing experiment (jobs may run side by side with --jobs 2).
Expected wall time on a 2-core machine:
  quick: 4 scenes x 3 variants at 128 x 128, 64 spp           -> about 1 minute
  full:  4 scenes x 3 variants at 512 x 512, 128 spp          -> about 10-20 minutes
"""

SCENES = [{"name": "courtyard", "size": 1}, {"name": "forest", "size": 1},
          {"name": "shadow_wall", "size": 1}, {"name": "displacement", "size": 1}]

EXPERIMENT = {
    "name": "cross_validation",
    "description": "Razor against the Embree tracer on every generated scene: relative RMSE and mean FLIP.",
    "feeds": "Issue 6 cross-validation (the Embree tracer stands in for the paper's Mental Ray, Figure 7)",
    "timing": False,
    "base": {
        "scenes": SCENES,
        "frames": [0],
        "variants": ["full", "embree", "embree_subdiv"],
        "qualities": ["balanced"],
        "threads": "all",
        "settings": [{"label": "converged"}],
        "repetitions": 1,
    },
    "presets": {
        "quick": {
            "resolutions": [[128, 128]],
            "spp": [64],
            "timeout_s": 300,
            "budget_s": 50,
        },
        "full": {
            "resolutions": [[512, 512]],
            "spp": [128],
            "timeout_s": 3600,
            "budget_s": 1200,
        },
    },
}
