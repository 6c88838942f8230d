"""The paper's Figure 6 performance table: every scene at fast, balanced and high quality and two
resolutions (the paper: 512x512 and 1024x1024), with frame time, base patches, micropolygons
made, microvertices shaded in phase one, rays per pixel and rays per second.

Microvertices shaded (phase_one_vertices) counts the grid vertices phase one shaded: fine
vertices plus, above level 0, their coarse points (the geomorph blends the two). Phase one runs
only where a material has a texture or bump map (an effect the scene lacks costs nothing), so
the generated scenes, which have none, show 0 there and their lattice vertices made
(grid_vertices) instead; scenes/textured is the scene with textures.

Expected wall time on 2 cores: quick 5 scenes (small sizes) x 3 qualities x 64^2 and 128^2,
one repetition: about 45 s (at 128^2 and 256^2: 150 s). Full: Courtyard64 and Forest at paper
scale (spec.PAPER_SCENE_SIZES), 512^2 and 1024^2, one repetition: at 1024^2 with 2 threads
Courtyard64 takes 4 / 24 / 53 s (fast / balanced / high) and Forest 24 / 108 / 380 s, 512^2
about a quarter of that: about 15-20 minutes.
"""

# Courtyard's and Forest's sizes are what the presets change (2 and 1 quick, paper scale full);
# the other scenes are the same.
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
        "repetitions": 1,
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, *_SCENES_BESIDE_COURTYARD],
            "resolutions": [[64, 64], [128, 128]],
            "timeout_s": 600,
            "budget_s": 30,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": "paper"}, {"name": "forest", "size": "paper"},
                       *_SCENES_BESIDE_COURTYARD[1:]],
            "resolutions": [[512, 512], [1024, 1024]],
            "timeout_s": 3600,
            "budget_s": 1200,
        },
    },
}
