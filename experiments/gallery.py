"""Gallery: one image of every generated scene, at Razor's primary design point (balanced).

Feeds a contact sheet like the paper's Figure 6 thumbnails / Figure 11 images, with each
image's render time and base-patch count as its caption (so a reader sees at once what each
scene costs). Not a timing experiment: the jobs may run side by side with --jobs N.

Expected wall time on a 2-core machine (design budget; check the "wall" line reproduce.py
prints and correct it here once the renderer exists):
  quick: 4 scenes at 256x256, small sizes, 1 repetition  -> under 1 minute
  full:  4 scenes at 1024x1024, courtyard size 64        -> roughly 5-15 minutes
"""

GENERATED_SCENES = ["courtyard", "forest", "shadow_wall", "displacement"]

EXPERIMENT = {
    "name": "gallery",
    "description": "An image of every generated scene at balanced quality.",
    "feeds": "Figure 6 (scenes used for evaluation) and Figure 11 (images produced by Razor)",
    "timing": False,
    "presets": {
        "quick": {
            "scenes": [
                {"name": "courtyard", "size": 2},
                {"name": "forest", "size": 1},
                {"name": "shadow_wall", "size": 1},
                {"name": "displacement", "size": 1},
            ],
            "frames": [0],
            "variants": ["full"],
            "qualities": ["balanced"],
            "threads": "all",
            "resolutions": [[256, 256]],
            "spp": [None],
            "repetitions": 1,
            "timeout_s": 300,
            "budget_s": 30,
        },
        "full": {
            "scenes": [
                {"name": "courtyard", "size": 64},
                {"name": "forest", "size": 1},
                {"name": "shadow_wall", "size": 1},
                {"name": "displacement", "size": 1},
            ],
            "frames": [0],
            "variants": ["full"],
            "qualities": ["balanced"],
            "threads": "all",
            "resolutions": [[1024, 1024]],
            "spp": [None],
            "repetitions": 1,
            "timeout_s": 3600,
            "budget_s": 900,
        },
    },
}
