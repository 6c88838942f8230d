#!/usr/bin/env python3
"""Writes effects/no_<effect>.json: this scene with one effect switched off (render.effects),
for experiments/effect_cost.py. Rerun after editing scene.json."""

import copy
import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
EFFECTS = ["soft_shadows", "ambient_occlusion", "glossy", "textures", "bump"]


def main() -> None:
    base = json.loads((HERE / "scene.json").read_text())
    out = HERE / "effects"
    out.mkdir(exist_ok=True)
    for effect in EFFECTS:
        scene = copy.deepcopy(base)
        scene["name"] = f"textured_no_{effect}"
        scene["comment"] = f"scene.json with {effect} off (written by ../make_effect_variants.py)"
        scene.setdefault("render", {}).setdefault("effects", {})[effect] = False
        for m in scene["materials"].values():
            for key in ("texture", "bump_texture"):
                if key in m:
                    m[key] = "../" + m[key]
        for node in scene["nodes"]:
            if "mesh" in node:
                node["mesh"]["file"] = "../" + node["mesh"]["file"]
        (out / f"no_{effect}.json").write_text(json.dumps(scene, indent=2) + "\n")


if __name__ == "__main__":
    main()
