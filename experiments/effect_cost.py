"""What each effect costs and what leaving it out does to the image.

The textured scene (scenes/textured: soft shadows from a quad light, ambient occlusion from the
sky, a Schlick coat, an albedo texture and bump maps) rendered with everything on and then with
one effect switched off at a time (scenes/textured/effects/no_<effect>.json, written by
scenes/textured/make_effect_variants.py). Reported: each effect's share of the frame time
(the stats' effect_time_s, cycles inside the effect's code including its rays, from the full
render), the frame time saved by leaving it out, and the image error of leaving it out against
the full render (relative RMSE and HDR-FLIP, computed by the plots module from the images).
The effect set runs only what the scene calls for, so "off" removes the effect's rays and
lookups altogether (the stats show zero of its rays).

Expected wall time on 2 cores: quick 6 scenes x 3 repetitions at 128x128 balanced, about a
second each: about 30 s. Full: 512x512: about 5 minutes.
"""

_SCENES = ["scenes/textured/scene.json"] + [
    f"scenes/textured/effects/no_{e}.json"
    for e in ["soft_shadows", "ambient_occlusion", "glossy", "textures", "bump"]
]

EXPERIMENT = {
    "name": "effect_cost",
    "description": "Each effect's share of frame time and the image error of leaving it out.",
    "feeds": "Issue 5 (only the effects the scene calls for)",
    "timing": True,
    "base": {
        "scenes": _SCENES,
        "frames": [0],
        "variants": ["full"],
        "qualities": ["balanced"],
        "threads": "all",
        "spp": [None],
        "repetitions": 3,
        "extra_args": ["--sample-seed", "1"],
    },
    "presets": {
        "quick": {
            "resolutions": [[128, 128]],
            "timeout_s": 600,
            "budget_s": 15,
        },
        "full": {
            "resolutions": [[512, 512]],
            "timeout_s": 3600,
            "budget_s": 300,
        },
    },
}
