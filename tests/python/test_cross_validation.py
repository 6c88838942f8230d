"""Cross-validation of the two visibility engines (issue 6): Razor (build/razor, the
multiresolution engine) and the Embree tracer (build/razor-embree, Razor's shading on Embree 3
with Razor's uniform pre-tessellation) must make the same image of the same scene.

What "the same" means here, measured rather than guessed: both renderers share the camera,
sampler, lights and BRDFs, so with the same sample seed their noise is largely common and what
is left is the geometry (Razor's per-ray geomorphed levels against one uniform tessellation at
the primary-ray rate). Each scene is rendered by Razor with two seeds and by Embree with the
first; the bounds are
  relative RMSE(Razor seed 1, Embree seed 1)    <= BOUND_SAME_SEED (0.05)
  relative RMSE(Razor seed 2, Embree seed 1)    <= 1.25 x relative RMSE(Razor seed 1, seed 2) + 0.01
i.e. the two engines differ by less than Razor differs from itself with another seed (the noise
at these settings), and the mean HDR-FLIP of the pair is below BOUND_FLIP (0.05).

Generated scenes (courtyard, forest, shadow_wall, displacement) at 48 x 48, balanced quality,
16 spp; meshes of ../shared/corpus/meshes under one quad light. The Embree subdivision-surface
variant (razor-embree_subdiv) is checked on the Catmull-Clark scenes with looser bounds (its
limit surface is Embree's tessellation of it, not Razor's). The binaries come from
$RAZOR_BIN_DIR (default build/); tests skip when they are missing. pytest -s prints the numbers.
"""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
BIN = Path(os.environ.get("RAZOR_BIN_DIR", REPO / "build")).resolve()
RAZOR, EMBREE, EMBREE_SUBDIV = BIN / "razor", BIN / "razor-embree", BIN / "razor-embree_subdiv"
CORPUS = Path(os.environ.get("RAZOR_CORPUS", REPO.parent / "shared" / "corpus" / "meshes"))

if not (RAZOR.is_file() and EMBREE.is_file()):
    pytest.skip(f"{RAZOR} or {EMBREE} is missing (build the embree variant; RAZOR_BIN_DIR=...)",
                allow_module_level=True)
pytest.importorskip("OpenEXR", reason="OpenEXR is not installed (pip install -r requirements.txt)")

from razorlab import image_error  # noqa: E402  (conftest puts scripts/ on sys.path)

SIZE, SPP = 48, 16
BOUND_SAME_SEED = 0.05
BOUND_FLIP = 0.05
GENERATED = ["courtyard", "forest", "shadow_wall", "displacement"]
CORPUS_MESHES = ["suzanne.obj", "teapot.obj", "fandisk.obj"]


def render(binary: Path, scene: str, out: Path, seed: int, *extra: str) -> np.ndarray:
    image = out / f"{binary.name}_{Path(scene).stem}_{seed}.exr"
    subprocess.run([str(binary), "render", scene, "--size", "1", "--width", str(SIZE), "--height", str(SIZE),
                    "--spp", str(SPP), "--quality", "balanced", "--threads", "2", "--sample-seed", str(seed),
                    "--out", str(image), "--quiet", *extra], check=True, timeout=120, cwd=out)
    return image_error.read_exr(image)


def check_pair(name: str, razor: list[np.ndarray], embree: np.ndarray, same_seed_bound: float = BOUND_SAME_SEED,
               flip_bound: float = BOUND_FLIP) -> None:
    noise = image_error.relative_rmse(razor[0], razor[1])
    same = image_error.relative_rmse(razor[0], embree)
    other = image_error.relative_rmse(razor[1], embree)
    flip = image_error.mean_flip(razor[0], embree)
    print(f"\n{name}: relative RMSE Razor/Embree {same:.4f} (same seed), {other:.4f} (other seed); "
          f"Razor noise between seeds {noise:.4f}; mean FLIP {flip:.4f}")
    assert same <= same_seed_bound, f"{name}: relative RMSE {same:.4f} > {same_seed_bound}"
    assert other <= 1.25 * noise + 0.01, f"{name}: {other:.4f} is more than the noise {noise:.4f} explains"
    assert flip <= flip_bound, f"{name}: mean FLIP {flip:.4f} > {flip_bound}"


@pytest.mark.parametrize("scene", GENERATED)
def test_generated_scene_same_image(scene: str, tmp_path: Path) -> None:
    razor = [render(RAZOR, scene, tmp_path, seed) for seed in (1, 2)]
    embree = render(EMBREE, scene, tmp_path, 1)
    check_pair(scene, razor, embree)


@pytest.mark.skipif(not EMBREE_SUBDIV.is_file(), reason="razor-embree_subdiv is not built")
@pytest.mark.parametrize("scene", ["forest", "displacement"])
def test_embree_subdivision_surfaces_close(scene: str, tmp_path: Path) -> None:
    razor = [render(RAZOR, scene, tmp_path, seed) for seed in (1, 2)]
    embree = render(EMBREE_SUBDIV, scene, tmp_path, 1)
    noise = image_error.relative_rmse(razor[0], razor[1])
    same = image_error.relative_rmse(razor[0], embree)
    flip = image_error.mean_flip(razor[0], embree)
    print(f"\n{scene} (Embree subdivision): relative RMSE {same:.4f}, noise {noise:.4f}, mean FLIP {flip:.4f}")
    assert same <= 0.15 and flip <= 0.10


def mesh_scene(obj: Path, out: Path, scheme: str = "bilinear") -> str:
    """A scene JSON framing one corpus mesh under a quad light, on a ground quad."""
    vs = np.array([[float(x) for x in line.split()[1:4]] for line in obj.read_text().splitlines()
                   if line.startswith("v ")])
    lo, hi = vs.min(axis=0), vs.max(axis=0)
    centre, radius = (lo + hi) / 2, float(np.linalg.norm(hi - lo)) / 2
    ground = out / "ground.obj"
    g = 4 * radius
    y = float(lo[1])
    ground.write_text(f"v {-g} {y} {-g}\nv {g} {y} {-g}\nv {g} {y} {g}\nv {-g} {y} {g}\nf 1 4 3 2\n")
    scene = {
        "name": obj.stem,
        "camera": {"eye": (centre + np.array([0.6, 0.5, 2.4]) * radius).tolist(), "target": centre.tolist(),
                   "up": [0, 1, 0], "fov": 40},
        "film": {"width": SIZE, "height": SIZE},
        "render": {"quality": "balanced", "effects": {"soft_shadows": True}},
        "materials": {"white": {"type": "diffuse", "albedo": [0.7, 0.7, 0.7]},
                      "grey": {"type": "diffuse", "albedo": [0.4, 0.4, 0.4]}},
        "lights": [{"type": "quad", "corner": (centre + np.array([-0.5, 2.5, -0.5]) * radius).tolist(),
                    "edge0": [radius, 0, 0], "edge1": [0, 0, radius], "radiance": [20, 20, 20]}],
        "nodes": [{"name": "mesh", "mesh": {"file": str(obj), "scheme": scheme, "material": "white"}},
                  {"name": "ground", "mesh": {"file": str(ground), "material": "grey"}}],
    }
    path = out / f"{obj.stem}.json"
    path.write_text(json.dumps(scene))
    return str(path)


@pytest.mark.skipif(not CORPUS.is_dir(), reason=f"{CORPUS} is absent")
@pytest.mark.parametrize("mesh", CORPUS_MESHES)
def test_corpus_mesh_same_image(mesh: str, tmp_path: Path) -> None:
    obj = CORPUS / mesh
    if not obj.is_file():
        pytest.skip(f"{obj} is absent")
    scene = mesh_scene(obj, tmp_path)
    razor = [render(RAZOR, scene, tmp_path, seed) for seed in (1, 2)]
    embree = render(EMBREE, scene, tmp_path, 1)
    check_pair(mesh, razor, embree)
