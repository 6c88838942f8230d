"""Razor's direct lighting against an independent physically based renderer (Mitsuba 3).

Each test renders one scene with build/razor and, converted by razorlab.mitsuba_scene, with
Mitsuba 3's `direct` integrator (variant scalar_rgb, box filter, emitters hidden), and compares
the linear radiance images. The noise of each renderer is measured, not guessed: every image is
rendered twice with different seeds, and the spread of the two copies gives the per-pixel
noise that the Razor-Mitsuba difference may show. Bounds are "the difference is what the
measured noise explains, plus a small allowance", with fixed ceilings beside them.

Sample counts (64 x 64 pixels unless said): Razor --spp 256 with the scene's 4 shadow rays per
light (1024 light samples per pixel), Mitsuba spp 1024 (one emitter sample and one BSDF sample
each, combined by MIS). The noise they leave is printed by each test (pytest -s) and is about
0.05% on the image mean.
"""

from __future__ import annotations

import json
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

REPO = Path(__file__).resolve().parents[2]
RAZOR = REPO / "build" / "razor"

mi = pytest.importorskip("mitsuba", reason="Mitsuba 3 is not installed (pip install -r requirements.txt)")
try:
    mi.set_variant("scalar_rgb")
except Exception as e:  # pragma: no cover - depends on the installed wheel
    pytest.skip(f"Mitsuba's scalar_rgb variant is unavailable: {e}", allow_module_level=True)
if not RAZOR.is_file():
    pytest.skip(f"{RAZOR} is missing (cmake -S . -B build -G Ninja && ninja -C build razor)",
                allow_module_level=True)

from razorlab import mitsuba_scene  # noqa: E402  (conftest puts scripts/ on sys.path)

RAZOR_SPP = 256
MITSUBA_SPP = 1024
SIZE = 64


# Rendering -------------------------------------------------------------------------------------

def render_razor(scene: Path, out_dir: Path, *, spp: int, seed: int, width: int = SIZE,
                 height: int = SIZE) -> np.ndarray:
    out_dir.mkdir(parents=True, exist_ok=True)
    image = out_dir / f"razor_{seed}.exr"
    subprocess.run([str(RAZOR), "render", str(scene), "--out", str(image), "--spp", str(spp),
                    "--threads", "2", "--quiet", "--stats", str(out_dir / f"razor_{seed}.json"),
                    "--width", str(width), "--height", str(height), "--sample-seed", str(seed)],
                   check=True, timeout=120)
    return np.array(mi.Bitmap(str(image)), dtype=np.float64)[..., :3]


def render_mitsuba(scene: Path, *, spp: int, seed: int, width: int = SIZE, height: int = SIZE,
                   shading_normals: str = "razor") -> np.ndarray:
    loaded = mi.load_dict(mitsuba_scene.convert(scene, width=width, height=height, spp=spp,
                                                shading_normals=shading_normals))
    return np.array(mi.render(loaded, seed=seed), dtype=np.float64)[..., :3]


def render_pairs(scene: Path, out_dir: Path, **size):
    """Two Razor and two Mitsuba images with independent seeds."""
    razor = [render_razor(scene, out_dir, spp=RAZOR_SPP, seed=s, **size) for s in (1, 2)]
    mitsuba = [render_mitsuba(scene, spp=MITSUBA_SPP, seed=s, **size) for s in (1, 2)]
    return razor, mitsuba


# Measures --------------------------------------------------------------------------------------

def luminance(image: np.ndarray) -> np.ndarray:
    return image.mean(axis=-1)


def downsample(image: np.ndarray, factor: int = 4) -> np.ndarray:
    h, w = image.shape[0] // factor, image.shape[1] // factor
    return image[:h * factor, :w * factor].reshape(h, factor, w, factor, *image.shape[2:]).mean(axis=(1, 3))


def relative_rmse(a: np.ndarray, b: np.ndarray) -> float:
    """RMS over pixels of (a - b) / ((a + b) / 2), over pixels where either is non-zero."""
    scale = (a + b) / 2
    mask = scale > 1e-6 * scale.max()
    return float(np.sqrt(np.mean(((a - b)[mask] / scale[mask]) ** 2)))


def mean_abs(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.mean(np.abs(a - b)))


def noise_expected(razor, mitsuba, measure) -> float:
    """The measure that noise alone gives between a Razor and a Mitsuba image: for independent
    noise, measure(R1, R2)^2 = 2 sigma_R^2, so sigma_R^2 + sigma_M^2 is the mean of the two
    squared self-differences. (Exact for RMS measures; a close estimate for the mean absolute
    difference, whose expectation is sqrt(2/pi) times the RMS.)"""
    return math.sqrt((measure(*razor) ** 2 + measure(*mitsuba) ** 2) / 2)


# Scenes ----------------------------------------------------------------------------------------

def write_obj(path: Path, vertices, faces) -> None:
    lines = [f"v {x} {y} {z}" for x, y, z in vertices]
    lines += ["f " + " ".join(str(i + 1) for i in face) for face in faces]
    path.write_text("\n".join(lines) + "\n")


def shifted_plane_under_light(tmp_path: Path, dy: float) -> Path:
    """scenes/plane_under_light moved by (0, dy, 0) as a whole (camera, light and plane)."""
    folder = tmp_path / f"plane_under_light_dy{dy:g}"
    folder.mkdir()
    shutil.copy(REPO / "scenes/plane_under_light/plane.obj", folder / "plane.obj")
    scene = json.loads((REPO / "scenes/plane_under_light/scene.json").read_text())
    for key in ("eye", "target"):
        scene["camera"][key][1] += dy
    scene["lights"][0]["corner"][1] += dy
    scene["nodes"][0]["transform"] = {"translate": [0, dy, 0]}
    (folder / "scene.json").write_text(json.dumps(scene, indent=2))
    return folder / "scene.json"


def lambert_plane_radiance(scene_file: Path, width: int, height: int, sub: int = 4) -> np.ndarray:
    """Closed form for plane_under_light (shifted or not): Lambert's polygon formula for the
    irradiance from the quad light at each of sub x sub points per pixel, times albedo / pi,
    averaged per pixel. The plane is the OBJ's square at the node's height, normal +y."""
    scene = json.loads(scene_file.read_text())
    cam, light = scene["camera"], scene["lights"][0]
    albedo = scene["materials"]["grey"]["albedo"][0]
    height_y = scene["nodes"][0].get("transform", {}).get("translate", [0, 0, 0])[1]
    eye, target, up = (np.array(cam[k], dtype=np.float64) for k in ("eye", "target", "up"))
    forward = (target - eye) / np.linalg.norm(target - eye)
    right = np.cross(forward, up)
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    tan_y = math.tan(math.radians(cam["fov"]) / 2)
    tan_x = tan_y * width / height
    offsets = (np.arange(sub) + 0.5) / sub
    px = (np.arange(width)[:, None] + offsets[None, :]).ravel()
    py = (np.arange(height)[:, None] + offsets[None, :]).ravel()
    sx = (2 * px / width - 1) * tan_x
    sy = (1 - 2 * py / height) * tan_y
    d = forward[None, None, :] + right * sx[None, :, None] + up * sy[:, None, None]
    t = (height_y - eye[1]) / d[..., 1]
    p = eye + t[..., None] * d
    corner, e0, e1 = (np.array(light[k], dtype=np.float64) for k in ("corner", "edge0", "edge1"))
    polygon = [corner, corner + e0, corner + e0 + e1, corner + e1]
    normal = np.array([0.0, 1.0, 0.0])
    total = np.zeros(p.shape[:2])
    for i in range(4):
        a = polygon[i] - p
        b = polygon[(i + 1) % 4] - p
        a /= np.linalg.norm(a, axis=-1, keepdims=True)
        b /= np.linalg.norm(b, axis=-1, keepdims=True)
        c = np.cross(a, b)
        angle = np.arccos(np.clip(np.sum(a * b, axis=-1), -1, 1))
        total += angle * (c @ normal) / np.linalg.norm(c, axis=-1)
    irradiance = light["radiance"][0] * 0.5 * np.abs(total)
    inside = (np.abs(p[..., 0]) <= 5) & (np.abs(p[..., 2]) <= 5) & (t > 0)
    radiance = np.where(inside, albedo / math.pi * irradiance, 0.0)
    return radiance.reshape(height, sub, width, sub).mean(axis=(1, 3))


# 1. plane_under_light --------------------------------------------------------------------------

# The shipped scene has its plane at y = 0, where hit points carry no rounding error to offset:
# it once exposed self-shadowing (fixed by the conservative t bound of intersectTriangle), so it
# stays here beside a copy moved off the coordinate plane.
@pytest.mark.parametrize("dy", [
    pytest.param(0.0, id="as_shipped"),
    pytest.param(-2.0, id="moved_to_y-2"),
])
def test_plane_under_light_matches_mitsuba(tmp_path, dy):
    scene = (REPO / "scenes/plane_under_light/scene.json") if dy == 0 else shifted_plane_under_light(tmp_path, dy)
    razor, mitsuba = render_pairs(scene, tmp_path / "out")
    r, m = luminance(sum(razor) / 2), luminance(sum(mitsuba) / 2)

    # The reference itself: Mitsuba against the closed form (pixel centres of a 4 x 4 grid).
    exact = lambert_plane_radiance(scene, SIZE, SIZE)
    assert abs(m.mean() / exact.mean() - 1) < 0.01, (m.mean(), exact.mean())

    # Noise on the image mean, from the two seeds: well under 0.5% for both renderers.
    mean_noise_r = abs(luminance(razor[0]).mean() - luminance(razor[1]).mean()) / 2 / r.mean()
    mean_noise_m = abs(luminance(mitsuba[0]).mean() - luminance(mitsuba[1]).mean()) / 2 / m.mean()
    assert mean_noise_r < 0.005 and mean_noise_m < 0.005, (mean_noise_r, mean_noise_m)

    mean_error = r.mean() / m.mean() - 1
    # Per-pixel relative RMSE after a 4 x 4 box downsample, and what the noise explains of it
    # (the averages of two seeds have half the variance of one image: hence the / sqrt(2)).
    rel = relative_rmse(downsample(r), downsample(m))
    floor = noise_expected([downsample(luminance(x)) for x in razor],
                           [downsample(luminance(x)) for x in mitsuba], relative_rmse) / math.sqrt(2)
    print(f"\nplane_under_light dy={dy}: mean razor {r.mean():.6f} mitsuba {m.mean():.6f} "
          f"closed form {exact.mean():.6f}; mean error {mean_error:+.4%}; mean noise razor "
          f"{mean_noise_r:.4%} mitsuba {mean_noise_m:.4%}; relative RMSE 4x4 {rel:.4%} "
          f"(noise explains {floor:.4%})")
    assert abs(mean_error) < 0.02
    # 1% allowance for what is not noise (float geometry, Mitsuba's float32 mesh), 1.3 x the
    # noise for the scatter of the noise estimate itself, and a ceiling of 3%.
    assert rel < min(0.03, 1.3 * floor + 0.01), (rel, floor)


# 2. soft shadow of a floating occluder, plus a point light -------------------------------------

def write_shadow_scene(folder: Path) -> Path:
    """A floor at y = -0.25, a 0.8 x 0.8 quad light at y = 2.5 facing down, a 0.6 x 0.6 square
    occluder at y = 1.5 (rotated 30 degrees about y, through a parent and a child node, wound
    facing down) and a point light at y = 2.2 (below the quad light, so Mitsuba's emitter
    surface does not block it). The camera sits under the occluder looking down, so every pixel
    sees the floor: the quad light's soft shadow and the point light's hard shadow."""
    folder.mkdir(parents=True, exist_ok=True)
    write_obj(folder / "floor.obj", [(-4, 0, -4), (-4, 0, 4), (4, 0, 4), (4, 0, -4)], [(0, 1, 2, 3)])
    # Counter-clockwise seen from below: normal -y (two-sided shading must not care).
    write_obj(folder / "square.obj", [(-0.5, 0, -0.5), (0.5, 0, -0.5), (0.5, 0, 0.5), (-0.5, 0, 0.5)],
              [(0, 1, 2, 3)])
    scene = {
        "name": "occluder_shadow",
        "camera": {"eye": [0, 1.3, 0], "target": [0, -0.25, 0], "up": [0, 0, -1], "fov": 100},
        "film": {"width": SIZE, "height": SIZE, "spp": 16},
        "render": {"quality": "balanced", "shadow_rays": 4},
        "materials": {"floor": {"type": "diffuse", "albedo": [0.7, 0.6, 0.5]},
                      "occluder": {"type": "diffuse", "albedo": [0.3, 0.3, 0.3]}},
        "lights": [
            {"type": "quad", "corner": [-0.4, 2.5, -0.4], "edge0": [0.8, 0, 0], "edge1": [0, 0, 0.8],
             "radiance": [20, 20, 20]},
            {"type": "point", "position": [-0.2, 2.2, 0.1], "intensity": [5, 5, 5]},
        ],
        "nodes": [
            {"name": "floor", "transform": {"translate": [0, -0.25, 0]},
             "mesh": {"file": "floor.obj", "material": "floor"}},
            {"name": "rig", "transform": {"translate": [0.2, 1.5, -0.1]}, "children": [
                {"name": "occluder", "transform": {"rotate": {"axis": [0, 1, 0], "degrees": 30}, "scale": 0.6},
                 "mesh": {"file": "square.obj", "material": "occluder"}}]},
        ],
    }
    (folder / "scene.json").write_text(json.dumps(scene, indent=2))
    return folder / "scene.json"


def test_occluder_soft_shadow_matches_mitsuba(tmp_path):
    scene = write_shadow_scene(tmp_path / "shadow")
    razor, mitsuba = render_pairs(scene, tmp_path / "out")
    r, m = sum(razor) / 2, sum(mitsuba) / 2

    # The same scene without the occluder (Mitsuba): the shadow factor per pixel.
    open_scene = json.loads(scene.read_text())
    open_scene["nodes"] = open_scene["nodes"][:1]
    (scene.parent / "open.json").write_text(json.dumps(open_scene))
    unoccluded = luminance(render_mitsuba(scene.parent / "open.json", spp=256, seed=3))
    shadow_r, shadow_m = luminance(r) / unoccluded, luminance(m) / unoccluded
    penumbra_r = int(np.sum((shadow_r > 0.2) & (shadow_r < 0.8)))
    penumbra_m = int(np.sum((shadow_m > 0.2) & (shadow_m < 0.8)))

    mad = mean_abs(r, m) / m.mean()
    floor = noise_expected([x for x in razor], [x for x in mitsuba], mean_abs) / math.sqrt(2) / m.mean()
    mean_error = r.mean() / m.mean() - 1
    print(f"\noccluder: mean razor {r.mean():.6f} mitsuba {m.mean():.6f} ({mean_error:+.4%}); "
          f"mean |razor - mitsuba| / mean {mad:.4%} (noise explains {floor:.4%}); shadow factor "
          f"min razor {shadow_r.min():.3f} mitsuba {shadow_m.min():.3f}; penumbra pixels (0.2..0.8) "
          f"razor {penumbra_r} mitsuba {penumbra_m}; relative RMSE 4x4 "
          f"{relative_rmse(downsample(luminance(r)), downsample(luminance(m))):.4%}")

    # The shadow is there, and soft: an umbra of the quad light (only the point light's share
    # left) and a band of partial shadow some pixels wide, in both images.
    assert shadow_m.min() < 0.5 and shadow_r.min() < 0.5
    assert penumbra_m >= 100 and abs(penumbra_r - penumbra_m) <= 0.1 * penumbra_m + 10
    assert abs(mean_error) < 0.02
    assert mad < min(0.05, 1.3 * floor + 0.01), (mad, floor)


# 3. camera orientation: one small quad off-centre ----------------------------------------------

def write_orientation_scene(folder: Path, *, flip_light: bool = False) -> Path:
    """A lone 0.5 x 0.5 square (wound facing down, placed by a 3x4 matrix: 25 degrees about y
    and a move to the left, back and up), lit by a big quad light above it, seen obliquely by a
    camera on a 96 x 64 film. Only the square is lit; everything else is background (black).
    flip_light swaps the light's edges, so that it emits upward, away from the square."""
    folder.mkdir(parents=True, exist_ok=True)
    write_obj(folder / "square.obj", [(-0.25, 0, -0.25), (0.25, 0, -0.25), (0.25, 0, 0.25), (-0.25, 0, 0.25)],
              [(0, 1, 2, 3)])
    c, s = math.cos(math.radians(25)), math.sin(math.radians(25))
    matrix = [c, 0, s, -0.9,
              0, 1, 0, 0.2,
              -s, 0, c, -0.4]
    e0, e1 = [3, 0, 0], [0, 0, 3]
    scene = {
        "name": "orientation",
        "camera": {"eye": [0.8, 3, 3.2], "target": [0, 0, 0], "up": [0, 1, 0], "fov": 40},
        "film": {"width": 96, "height": 64},
        "render": {"shadow_rays": 4},
        "materials": {"white": {"type": "diffuse", "albedo": [0.8, 0.8, 0.8]}},
        "lights": [{"type": "quad", "corner": [-1.5, 2, -1.5], "edge0": e1 if flip_light else e0,
                    "edge1": e0 if flip_light else e1, "radiance": [5, 5, 5]}],
        "nodes": [{"name": "square", "matrix": matrix, "mesh": {"file": "square.obj", "material": "white"}}],
    }
    (folder / "scene.json").write_text(json.dumps(scene, indent=2))
    return folder / "scene.json"


def centroid(image: np.ndarray) -> np.ndarray:
    ys, xs = np.mgrid[:image.shape[0], :image.shape[1]]
    return np.array([np.sum(xs * image), np.sum(ys * image)]) / np.sum(image) + 0.5


def test_camera_orientation_matches_mitsuba(tmp_path):
    size = {"width": 96, "height": 64}
    scene = write_orientation_scene(tmp_path / "orientation")
    r = luminance(render_razor(scene, tmp_path / "out", spp=64, seed=1, **size))
    m = luminance(render_mitsuba(scene, spp=256, seed=1, **size))
    cr, cm = centroid(r), centroid(m)
    lit_r, lit_m = r > 0.5 * r.max(), m > 0.5 * m.max()
    print(f"\norientation: centroid razor {cr.round(3)} mitsuba {cm.round(3)} (film 96 x 64); lit "
          f"pixels razor {lit_r.sum()} mitsuba {lit_m.sum()}, in one only {np.sum(lit_r ^ lit_m)}; "
          f"means razor {r.mean():.6f} mitsuba {m.mean():.6f}")
    # Off-centre in both axes, so that a mirrored or upside-down image could not pass.
    assert abs(cm[0] - 48) > 10 and abs(cm[1] - 32) > 5
    assert np.all(np.abs(cr - cm) < 0.25), (cr, cm)
    assert lit_m.sum() >= 30
    # Only pixels on the square's outline may fall on different sides of the threshold.
    assert np.sum(lit_r ^ lit_m) <= 0.1 * lit_m.sum(), (np.sum(lit_r ^ lit_m), lit_m.sum())
    assert abs(r.mean() / m.mean() - 1) < 0.03

    # The light is one-sided in both: with its edges swapped it emits upward and nothing is lit.
    flipped = write_orientation_scene(tmp_path / "flipped", flip_light=True)
    assert render_razor(flipped, tmp_path / "out_flipped", spp=4, seed=1, **size).max() == 0
    assert render_mitsuba(flipped, spp=16, seed=1, **size).max() == 0


# 4. a box under rotated, sheared and mirrored node transforms ------------------------------------

# Issue 14: Transform::normal turned the normals of rotated meshes the wrong way (a rotated box
# was 4% darker than Mitsuba, a wall rotated 40 degrees about y black). Each transform here is
# a scene node's; the converter maps normals by its own M^-T (numpy), independently of Razor.
def _rotation(degrees: float, axis) -> np.ndarray:
    return mitsuba_scene._rotate(degrees, axis)[:3, :3]


_SHEAR = np.array([[1, 0.5, -0.3], [0, 1, 0.4], [0, 0, 1]])
BOX_PLACEMENTS = {
    # transform: translate * rotate * scale, the scene file's pose
    "rotated": {"transform": {"rotate": {"axis": [1, 2, -0.5], "degrees": 40}}},
    "rotated_y40_scaled": {"transform": {"rotate": {"axis": [0, 1, 0], "degrees": 40}, "scale": [1.3, 0.7, 1]}},
    # matrix: a shear between two rotations (3x4, row by row)
    "sheared": {"matrix": np.hstack([_rotation(25, [0.3, 1, 0.2]) @ _SHEAR @ _rotation(-35, [1, 0, 1]),
                                     np.zeros((3, 1))]).ravel().tolist()},
    # a mirror (determinant < 0): winding flips, normals must follow
    "mirrored": {"transform": {"rotate": {"axis": [0.2, 1, 0.3], "degrees": -30}, "scale": [-1, 1, 1]}},
    "mirrored_sheared": {"matrix": np.hstack([np.diag([1, -1, 1]) @ _SHEAR @ _rotation(50, [1, 1, 0]),
                                              np.zeros((3, 1))]).ravel().tolist()},
}


def write_box_scene(folder: Path, placement: dict) -> Path:
    """A unit box (six quads wound outward) placed by `placement` on a node, over a floor, lit by
    a quad light above and a point light beside it; the camera sees three of its faces, each at
    its own angle to each light, so a normal turned the wrong way changes their radiance."""
    folder.mkdir(parents=True, exist_ok=True)
    corners = [(x, y, z) for z in (-0.5, 0.5) for y in (-0.5, 0.5) for x in (-0.5, 0.5)]
    faces = [(0, 2, 3, 1), (4, 5, 7, 6), (0, 1, 5, 4), (2, 6, 7, 3), (0, 4, 6, 2), (1, 3, 7, 5)]
    write_obj(folder / "box.obj", corners, faces)
    write_obj(folder / "floor.obj", [(-6, 0, -6), (-6, 0, 6), (6, 0, 6), (6, 0, -6)], [(0, 1, 2, 3)])
    scene = {
        "name": "transformed_box",
        "camera": {"eye": [2.4, 1.9, 2.9], "target": [0, -0.1, 0], "up": [0, 1, 0], "fov": 38},
        "film": {"width": SIZE, "height": SIZE},
        "render": {"quality": "balanced", "shadow_rays": 4},
        "materials": {"box": {"type": "diffuse", "albedo": [0.8, 0.7, 0.6]},
                      "floor": {"type": "diffuse", "albedo": [0.4, 0.4, 0.4]}},
        "lights": [
            {"type": "quad", "corner": [-1.5, 3.5, -0.5], "edge0": [1, 0, 0], "edge1": [0, 0, 1],
             "radiance": [12, 12, 12]},
            {"type": "point", "position": [2.5, 1.2, -0.8], "intensity": [6, 6, 6]},
        ],
        "nodes": [
            {"name": "floor", "transform": {"translate": [0, -1.2, 0]}, "mesh": {"file": "floor.obj", "material": "floor"}},
            {"name": "box", **placement, "mesh": {"file": "box.obj", "material": "box"}},
        ],
    }
    (folder / "scene.json").write_text(json.dumps(scene, indent=2))
    return folder / "scene.json"


@pytest.mark.parametrize("placement", list(BOX_PLACEMENTS), ids=list(BOX_PLACEMENTS))
def test_transformed_box_matches_mitsuba(tmp_path, placement):
    scene = write_box_scene(tmp_path / placement, BOX_PLACEMENTS[placement])
    # Razor shades a flat quad with its own surface normal: Mitsuba gets the face normals.
    razor = [render_razor(scene, tmp_path / "out", spp=64, seed=s) for s in (1, 2)]
    mitsuba = [render_mitsuba(scene, spp=256, seed=s, shading_normals="flat") for s in (1, 2)]
    r, m = luminance(sum(razor) / 2), luminance(sum(mitsuba) / 2)
    # The box's own pixels: where the box is in front (Mitsuba's render without the floor).
    open_scene = json.loads(scene.read_text())
    open_scene["nodes"] = open_scene["nodes"][1:]
    (scene.parent / "box_only.json").write_text(json.dumps(open_scene))
    box = luminance(render_mitsuba(scene.parent / "box_only.json", spp=16, seed=3, shading_normals="flat")) > 0
    assert box.sum() > 300, box.sum()
    box_error = r[box].mean() / m[box].mean() - 1
    mean_error = r.mean() / m.mean() - 1
    # Per 4 x 4 block wholly on the box (its faces, each at its own angle to the lights): the
    # relative RMSE, and what the measured noise explains of it.
    blocks = downsample(box.astype(np.float64)) == 1
    assert blocks.sum() >= 15, blocks.sum()

    def on_box(a, b):
        return relative_rmse(downsample(a)[blocks], downsample(b)[blocks])

    rel = on_box(r, m)
    floor = noise_expected([luminance(x) for x in razor], [luminance(x) for x in mitsuba], on_box) / math.sqrt(2)
    print(f"\nbox {placement}: mean razor {r.mean():.6f} mitsuba {m.mean():.6f} ({mean_error:+.4%}); box "
          f"pixels ({box.sum()}) razor {r[box].mean():.6f} mitsuba {m[box].mean():.6f} ({box_error:+.4%}); "
          f"relative RMSE of {blocks.sum()} 4x4 blocks on the box {rel:.4%} (noise explains {floor:.4%})")
    assert abs(box_error) < 0.015, box_error
    assert abs(mean_error) < 0.015, mean_error
    # 1% allowance beside the noise (float geometry), a ceiling of 4%.
    assert rel < min(0.04, 1.3 * floor + 0.01), (rel, floor)


# The converter's refusals ----------------------------------------------------------------------

def test_converter_rejects_what_it_cannot_convert(tmp_path):
    with pytest.raises(mitsuba_scene.UnsupportedScene, match="mirror"):
        mitsuba_scene.convert(REPO / "scenes/cornell/scene.json")
    scene = json.loads(write_orientation_scene(tmp_path / "o").read_text())
    scene["nodes"][0]["mesh"]["scheme"] = "catmull-clark"
    path = tmp_path / "o" / "cc.json"
    path.write_text(json.dumps(scene))
    with pytest.raises(mitsuba_scene.UnsupportedScene, match="catmull-clark"):
        mitsuba_scene.convert(path)
    write_obj(tmp_path / "o" / "bent.obj", [(0, 0, 0), (1, 0, 0), (1, 0.3, 1), (0, 0, 1)], [(0, 1, 2, 3)])
    scene["nodes"][0]["mesh"] = {"file": "bent.obj", "material": "white"}
    path.write_text(json.dumps(scene))
    with pytest.raises(mitsuba_scene.UnsupportedScene, match="not planar"):
        mitsuba_scene.convert(path)


def test_converter_transforms_compose_like_razor(tmp_path):
    """translate * rotate * scale per node, parent * child down the tree."""
    scene_file = write_shadow_scene(tmp_path / "s")
    meshes = mitsuba_scene.node_meshes(mitsuba_scene.load_scene(scene_file))
    occluder = next(m for m in meshes if m["name"] == "occluder")
    c, s = math.cos(math.radians(30)), math.sin(math.radians(30))
    # Object corner (0.5, 0, 0.5): scaled by 0.6, rotated 30 degrees about +y (x' = c x + s z,
    # z' = -s x + c z), moved by (0.2, 1.5, -0.1).
    expected = np.array([0.2 + 0.3 * (c + s), 1.5, -0.1 + 0.3 * (c - s)])
    assert np.allclose(occluder["positions"][2], expected, atol=1e-9)
    assert np.allclose(occluder["normals"], [0, -1, 0])
