"""Split-phase shading against hit-point shading (the paper's 5.5): where the surface shader runs.

Split-phase shading (variant full) runs the view-independent shader (texture lookup filtered at
the grid's scale, bump normal from differences on the grid) once per grid vertex the frame's
rays strike, and interpolates; hit-point shading (variant hit_shading) runs it at every shaded
hit, three times with a bump map (its derivatives). For the same image this counts
phase_one_vertices against shader_evaluations and texture_lookups, and sets the frame times of
the two side by side, across the micropolygon size target (the paper: at "high", 2-pixel
micropolygons and 8 samples per pixel, Forest shades 7.9M microvertices for a 1M-pixel image,
slightly fewer than a ray tracer's 8M hits). Image difference: against hit-point shading at
the finest target (mp1.41 of variant hit_shading), so the full-variant row at mp1.41 is the
split-against-hit difference alone, and the coarser rows add the blur that the grid's band
limit costs (phase one filters textures over one grid cell).

Scene: scenes/textured (texture-mapped, bump-mapped floor and a bump-mapped Catmull-Clark
box; the generated scenes have no textures).

Expected wall time on 2 cores: quick 2 variants x 3 targets x 3 repetitions at 128x128, 8
samples per pixel, high quality, about 2 s each: about 40 s. Full: 1024x1024: about 10 minutes.
"""

_SETTINGS = [
    {"label": "mp8", "args": "--micropolygon-pixels 8"},
    {"label": "mp4", "args": "--micropolygon-pixels 4"},
    {"label": "mp1.41", "args": "--micropolygon-pixels 1.41421356"},
]

EXPERIMENT = {
    "name": "shading_cost",
    "description": "Phase-one microvertices shaded against hit-point shader evaluations, frame time and image "
                   "difference of split-phase and hit-point shading.",
    "feeds": "Section 5.5 (shading at micropolygon vertices)",
    "timing": True,
    "reference": {"setting": "mp1.41", "variant": "hit_shading"},
    "base": {
        "scenes": ["scenes/textured/scene.json"],
        "frames": [0],
        "variants": ["full", "hit_shading"],
        "qualities": ["high"],
        "threads": "all",
        "spp": 8,
        "repetitions": 3,
        "settings": _SETTINGS,
        "extra_args": ["--sample-seed", "1"],
    },
    "presets": {
        "quick": {
            "resolutions": [[128, 128]],
            "timeout_s": 600,
            "budget_s": 25,
        },
        "full": {
            "resolutions": [[1024, 1024]],
            "timeout_s": 3600,
            "budget_s": 900,
        },
    },
}
