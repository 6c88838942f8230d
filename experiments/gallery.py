"""Gallery: one image of every generated scene, at Razor's primary design point (balanced).

Feeds a contact sheet like the paper's Figure 6 thumbnails / Figure 11 images, with each
image's render time and base-patch count as its caption (so a reader sees at once what each
scene costs). Not a timing experiment: the jobs may run side by side with --jobs N.

Expected wall time on a 2-core machine (design budget; check the "wall" line reproduce.py
prints and correct it here once the renderer exists):
  quick: 4 scenes at 256x256, small sizes, 1 repetition  -> under 1 minute
  full:  4 scenes at 1024x1024, Courtyard64 and Forest at paper scale (24 s and 108 s with
         2 threads)                                        -> about 3-5 minutes
"""

GENERATED_SCENES = ["courtyard", "forest", "shadow_wall", "displacement"]
# Courtyard's and Forest's sizes are what the presets change (2 and 1 quick, paper scale
# full); the other scenes are the same.
_SCENES_BESIDE_COURTYARD = [
    {"name": "forest", "size": 1},
    {"name": "shadow_wall", "size": 1},
    {"name": "displacement", "size": 1},
]

EXPERIMENT = {
    "name": "gallery",
    "description": "An image of every generated scene at balanced quality.",
    "feeds": "Figure 6 (scenes used for evaluation) and Figure 11 (images produced by Razor)",
    "timing": False,
    "base": {
        "frames": [0],
        "variants": ["full"],
        "qualities": ["balanced"],
        "threads": "all",
        "spp": [None],
        "repetitions": 1,
    },
    "presets": {
        "quick": {
            "scenes": [{"name": "courtyard", "size": 2}, *_SCENES_BESIDE_COURTYARD],
            "resolutions": [[256, 256]],
            "timeout_s": 300,
            "budget_s": 10,
        },
        "full": {
            "scenes": [{"name": "courtyard", "size": "paper"}, {"name": "forest", "size": "paper"},
                       *_SCENES_BESIDE_COURTYARD[1:]],
            "resolutions": [[1024, 1024]],
            "timeout_s": 3600,
            "budget_s": 300,
        },
    },
}
