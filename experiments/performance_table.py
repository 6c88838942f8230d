"""The paper's Figure 6 performance table: every scene at fast, balanced and high quality and two
resolutions (the paper: 512x512 and 1024x1024), with frame time, base patches, micropolygons
made, microvertices shaded in phase one, rays per pixel and rays per second.

Microvertices shaded (phase_one_vertices) counts the grid vertices phase one shaded: fine
vertices plus, above level 0, their coarse points (the geomorph blends the two). Phase one runs
only where a material has a texture or bump map (an effect the scene lacks costs nothing), so
the generated scenes, which have none, show 0 there and their lattice vertices made
(grid_vertices) instead; scenes/textured is the scene with textures.

Expected wall time on 2 cores: quick 5 scenes (small sizes) x 3 qualities x 64^2 and 128^2,
one repetition: about 45 s (at 128^2 and 256^2: 150 s). Full: courtyard size 64, 512^2 and 1024^2, 3 repetitions:
an hour or more.
"""

# Courtyard's size is what the presets change (2 quick, 64 full); the other scenes are the same.
_SCENES_BESIDE_COURTYARD = [
    {"name": "forest", "size": 1},
    {"name": "shadow_wall", "size": 1},
    {"name": "displacement", "size": 1},
    "scenes/textured/scene.json",
]

EXPERIMENT = {
    "name": "performance_table",
    "description": "Every scene x fast/balanced/high x two resolutions: frame time, base patches, micropolygons, "
                   "microvertices shaded, rays per pixel, rays/s.",
    "feeds": "Figure 6 (performance table)",
    "timing": True,
    "base": {
        "frames": [0],
        "variants": ["full"],
        "qualities": ["fast", "balanced", "high"],
        "threads": "all",
        "spp": [None],
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, *_SCENES_BESIDE_COURTYARD],
            "resolutions": [[64, 64], [128, 128]],
            "repetitions": 1,
            "timeout_s": 600,
            "budget_s": 40,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": 64}, *_SCENES_BESIDE_COURTYARD],
            "resolutions": [[512, 512], [1024, 1024]],
            "repetitions": 3,
            "timeout_s": 3600,
            "budget_s": 5400,
        },
    },
}
