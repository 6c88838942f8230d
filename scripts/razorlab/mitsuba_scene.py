"""Razor scene JSON (+ its OBJ files) -> a Mitsuba 3 scene dict, for cross-checking Razor's
direct lighting against an independent physically based renderer.

    import mitsuba as mi
    mi.set_variant("scalar_rgb")
    from razorlab import mitsuba_scene
    scene = mi.load_dict(mitsuba_scene.convert("scenes/plane_under_light/scene.json", spp=64))
    image = mi.render(scene)                # linear radiance, rows top first, like Razor's EXR

What maps onto what (Razor's sources are the reference; see the notes at each function):
  camera     pinhole eye/target/up, vertical fov -> `perspective`, fov_axis "y", look_at
  film       width/height -> `hdrfilm` (RGB float) with a `box` filter: a pixel is the box
             average of its samples over [x, x+1) x [y, y+1), as Razor's
  materials  "diffuse" albedo -> `diffuse` inside `twosided` (Razor shades both sides)
  quad light corner/edge0/edge1/radiance -> `rectangle` + `area` emitter, one-sided, emitting
             on the side of cross(edge0, edge1) (a two-triangle mesh when the edges are not
             perpendicular, which a rectangle cannot express)
  point      position/intensity (W/sr) -> `point`
  meshes     OBJ faces under the node hierarchy (world = parent * local; local = translate *
             rotate(axis, degrees) * scale, or the 3x4 row-major matrix) -> one `mi.Mesh` per
             node in world space; quads and n-gons are fanned from their first vertex, as Razor
             fans them; the shading normals are Razor's (area-weighted vertex normals)
  integrator `direct` with hide_emitters (Razor's lights are invisible to camera rays)

What Razor has and this does not convert raises UnsupportedScene: mirror and schlick materials,
textures, bump maps, displacement, deformations, Catmull-Clark meshes, non-planar quads
(Razor's bilinear patches are curved there), camera keys, depth of field, a non-black
background (ambient occlusion), `hole` tags.

One difference stays, and scenes meant for a comparison must keep it out: Razor's quad lights
are not geometry at all, while a Mitsuba area emitter is a surface. With hide_emitters camera
rays pass through it (checked with Mitsuba 3.9.1: the plane behind a light's back is seen, as
in Razor), but it does block the shadow rays of other lights. Keep quad lights off the paths
from surfaces to other lights.

Mitsuba's `direct` integrator picks one emitter per sample (probability proportional to its
count), so with several lights its noise is higher than Razor's, which samples every light.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["UnsupportedScene", "convert", "load_scene", "node_meshes", "read_obj"]


class UnsupportedScene(ValueError):
    """The Razor scene uses something that has no faithful Mitsuba counterpart here."""


# Reading ---------------------------------------------------------------------------------------

def load_scene(path: str | Path) -> dict[str, Any]:
    """The scene file as a dict, with `_path` (absolute) added."""
    path = Path(path).resolve()
    with open(path, encoding="utf-8") as f:
        scene = json.load(f)
    if not isinstance(scene, dict):
        raise UnsupportedScene(f"{path}: expected a JSON object")
    scene["_path"] = str(path)
    return scene


def _vec3(value, default) -> np.ndarray:
    v = np.asarray(default if value is None else value, dtype=np.float64)
    if v.shape == ():
        v = np.full(3, float(v))
    if v.shape != (3,):
        raise UnsupportedScene(f"expected 3 numbers, got {value!r}")
    return v


def _translate(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def _scale(s) -> np.ndarray:
    return np.diag([s[0], s[1], s[2], 1.0])


def _rotate(degrees: float, axis) -> np.ndarray:
    """Right-handed rotation, the same matrix as Razor's Transform::rotate."""
    a = np.asarray(axis, dtype=np.float64)
    a = a / np.linalg.norm(a)
    r = math.radians(degrees)
    s, c = math.sin(r), math.cos(r)
    x, y, z = a
    m = np.eye(4)
    m[:3, :3] = [
        [x * x + (1 - x * x) * c, x * y * (1 - c) - z * s, x * z * (1 - c) + y * s],
        [x * y * (1 - c) + z * s, y * y + (1 - y * y) * c, y * z * (1 - c) - x * s],
        [x * z * (1 - c) - y * s, y * z * (1 - c) + x * s, z * z + (1 - z * z) * c],
    ]
    return m


def _pose(key: dict) -> np.ndarray:
    """translate * rotate * scale, as Razor's Keyframe::toTransform composes them."""
    m = _translate(_vec3(key.get("translate"), [0, 0, 0]))
    rotate = key.get("rotate")
    if rotate:
        degrees = float(rotate.get("degrees", 0))
        if degrees != 0:
            m = m @ _rotate(degrees, _vec3(rotate.get("axis"), [0, 1, 0]))
    if "scale" in key:
        m = m @ _scale(_vec3(key["scale"], [1, 1, 1]))
    return m


def _animation_at_zero(keys: list[dict]) -> np.ndarray:
    """Frame 0 of a node animation (Razor's NodeAnimation::at: clamped, linear in the pose)."""
    frames = [float(k["frame"]) for k in keys]
    if 0 <= frames[0]:
        return _pose(keys[0])
    if 0 >= frames[-1]:
        return _pose(keys[-1])
    i = next(i for i in range(1, len(keys)) if frames[i] >= 0)
    a, b = keys[i - 1], keys[i]
    t = (0 - frames[i - 1]) / (frames[i] - frames[i - 1])
    lerp = lambda p, q: (1 - t) * p + t * q  # noqa: E731
    ra, rb = a.get("rotate") or {}, b.get("rotate") or {}
    axis = lerp(_vec3(ra.get("axis"), [0, 1, 0]), _vec3(rb.get("axis"), [0, 1, 0]))
    if not np.linalg.norm(axis) > 0:
        axis = _vec3(rb.get("axis"), [0, 1, 0])
    return _pose({"translate": lerp(_vec3(a.get("translate"), [0, 0, 0]), _vec3(b.get("translate"), [0, 0, 0])),
                  "rotate": {"axis": axis, "degrees": lerp(float(ra.get("degrees", 0)), float(rb.get("degrees", 0)))},
                  "scale": lerp(_vec3(a.get("scale"), [1, 1, 1]), _vec3(b.get("scale"), [1, 1, 1]))})


def _local(node: dict) -> np.ndarray:
    if "matrix" in node:
        values = np.asarray(node["matrix"], dtype=np.float64)
        if values.shape != (12,):
            raise UnsupportedScene(f"node {node.get('name')!r}: 'matrix' needs 12 numbers")
        m = np.eye(4)
        m[:3, :] = values.reshape(3, 4)
        return m
    if "animation" in node:
        return _animation_at_zero(node["animation"])
    if "transform" in node:
        return _pose(node["transform"])
    return np.eye(4)


def read_obj(path: str | Path) -> tuple[np.ndarray, list[list[int]], list[str]]:
    """Positions (N x 3), faces (0-based vertex indices, as written) and tag names of an OBJ."""
    positions: list[list[float]] = []
    faces: list[list[int]] = []
    tags: list[str] = []
    text = Path(path).read_text(encoding="utf-8")
    text = text.replace("\\\r\n", " ").replace("\\\n", " ")  # line continuations
    for line in text.splitlines():
        tokens = line.split("#", 1)[0].split()
        if not tokens:
            continue
        if tokens[0] == "v":
            positions.append([float(t) for t in tokens[1:4]])
        elif tokens[0] == "f":
            face = []
            for corner in tokens[1:]:
                index = int(corner.split("/")[0])
                face.append(index - 1 if index > 0 else len(positions) + index)
            faces.append(face)
        elif tokens[0] == "t":
            tags.append(tokens[1] if len(tokens) > 1 else "")
    return np.asarray(positions, dtype=np.float64).reshape(-1, 3), faces, tags


def _patches(faces: list[list[int]]) -> list[list[int]]:
    """Razor's base patches (Mesh::finalize): a quad stays a quad, other faces fan from their
    first vertex into triangles."""
    patches = []
    for f in faces:
        if len(f) == 4:
            patches.append(list(f))
        else:
            patches.extend([f[0], f[k], f[k + 1]] for k in range(1, len(f) - 1))
    return patches


def _razor_normals(positions: np.ndarray, patches: list[list[int]]) -> np.ndarray:
    """Area-weighted vertex normals in object space, as Razor's Mesh::refresh computes them."""
    normals = np.zeros_like(positions)
    for p in patches:
        if len(p) == 4:
            n = np.cross(positions[p[2]] - positions[p[0]], positions[p[3]] - positions[p[1]])
        else:
            n = np.cross(positions[p[1]] - positions[p[0]], positions[p[2]] - positions[p[0]])
        for v in p:
            normals[v] += n
    lengths = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, lengths, out=np.zeros_like(normals), where=lengths > 0)


def _check_planar(positions: np.ndarray, quad: list[int], where: str) -> None:
    p = positions[quad]
    n = np.cross(p[2] - p[0], p[3] - p[1])
    size = max(np.linalg.norm(p[2] - p[0]), np.linalg.norm(p[3] - p[1]))
    if not np.linalg.norm(n) > 0:
        return
    height = abs(np.dot(p[1] - p[0], n / np.linalg.norm(n)))
    if height > 1e-5 * size:
        raise UnsupportedScene(f"{where}: quad {[i + 1 for i in quad]} is not planar (out of plane by "
                               f"{height:g}); Razor's bilinear patch is curved there, two triangles are not")


def node_meshes(scene: dict) -> list[dict]:
    """The scene's meshes in world space: dicts with name, positions (V x 3), normals (V x 3,
    unit, Razor's shading normals), triangles (T x 3) and material (its name)."""
    base = Path(scene["_path"]).parent
    out: list[dict] = []

    def visit(node: dict, parent: np.ndarray, path: str) -> None:
        name = node.get("name", path)
        if "deformation" in node:
            raise UnsupportedScene(f"node {name!r}: deformations are not converted")
        world = parent @ _local(node)
        mesh = node.get("mesh")
        if mesh:
            scheme = mesh.get("scheme", "bilinear")
            if scheme != "bilinear":
                raise UnsupportedScene(f"node {name!r}: scheme {scheme!r} is not converted (only bilinear)")
            file = (base / mesh["file"]).resolve()
            positions, faces, tags = read_obj(file)
            if "hole" in tags:
                raise UnsupportedScene(f"{file}: `t hole` tags are not converted")
            patches = _patches(faces)
            for p in patches:
                if len(p) == 4:
                    _check_planar(positions, p, str(file))
            normals = _razor_normals(positions, patches)
            triangles = []
            for p in patches:
                triangles.append(p[:3])
                if len(p) == 4:
                    triangles.append([p[0], p[2], p[3]])
            linear, offset = world[:3, :3], world[:3, 3]
            world_normals = normals @ np.linalg.inv(linear)  # (M^-T n) per row
            lengths = np.linalg.norm(world_normals, axis=1, keepdims=True)
            world_normals = np.divide(world_normals, lengths, out=np.zeros_like(world_normals), where=lengths > 0)
            if np.linalg.det(linear) < 0:
                # A mirroring transform: keep the winding and the normals consistent.
                triangles = [[t[0], t[2], t[1]] for t in triangles]
            out.append({"name": name, "positions": positions @ linear.T + offset, "normals": world_normals,
                        "triangles": np.asarray(triangles, dtype=np.int64).reshape(-1, 3),
                        "material": mesh.get("material", "default")})
        for i, child in enumerate(node.get("children", [])):
            visit(child, world, f"{path}.children[{i}]")

    for i, node in enumerate(scene.get("nodes", [])):
        visit(node, np.eye(4), f"nodes[{i}]")
    return out


# Converting ------------------------------------------------------------------------------------

def _effects(scene: dict) -> dict[str, bool]:
    """Razor's EffectSet::fromScene for the effects that matter here."""
    on = {"soft_shadows": any(l.get("type") == "quad" for l in scene.get("lights", [])),
          "hard_shadows": any(l.get("type") == "point" for l in scene.get("lights", []))}
    for name, value in (scene.get("render", {}).get("effects") or {}).items():
        if name in on:
            on[name] = on[name] and bool(value)
    return on


def _materials(scene: dict) -> dict[str, dict]:
    materials = {}
    for name, m in (scene.get("materials") or {}).items():
        kind = m.get("type", "diffuse")
        if kind != "diffuse":
            raise UnsupportedScene(f"material {name!r}: type {kind!r} is not converted (only diffuse)")
        for key in ("texture", "bump_texture"):
            if key in m:
                raise UnsupportedScene(f"material {name!r}: {key!r} is not converted")
        displacement = m.get("displacement")
        if displacement and displacement.get("kind", "none") != "none":
            raise UnsupportedScene(f"material {name!r}: displacement is not converted")
        materials[name] = {"type": "twosided", "bsdf": {
            "type": "diffuse", "reflectance": {"type": "rgb", "value": _vec3(m.get("albedo"), 0.5).tolist()}}}
    materials.setdefault("default", {"type": "twosided", "bsdf": {
        "type": "diffuse", "reflectance": {"type": "rgb", "value": [0.5, 0.5, 0.5]}}})
    return materials


def _camera(scene: dict, width: int, height: int, spp: int, sampler: str) -> dict:
    import mitsuba as mi

    if scene.get("camera_keys"):
        raise UnsupportedScene("camera keys (an animated camera) are not converted")
    c = scene.get("camera") or {}
    if float(c.get("aperture", 0)) > 0:
        raise UnsupportedScene("depth of field (camera aperture > 0) is not converted")
    eye = _vec3(c.get("eye"), [0, 0, 5])
    target = _vec3(c.get("target"), [0, 0, 0])
    up = _vec3(c.get("up"), [0, 1, 0])
    # Mitsuba's look_at puts camera +x at cross(up, forward), i.e. on the image's left, and
    # image x increases toward -x: the image's right is cross(forward, up), as Razor's.
    to_world = mi.ScalarTransform4f().look_at(origin=eye.tolist(), target=target.tolist(), up=up.tolist())
    return {
        "type": "perspective",
        "fov": float(c.get("fov", 45)),
        "fov_axis": "y",
        "near_clip": 1e-4,
        "far_clip": 1e7,
        "to_world": to_world,
        "film": {"type": "hdrfilm", "width": int(width), "height": int(height),
                 "pixel_format": "rgb", "component_format": "float32", "rfilter": {"type": "box"}},
        "sampler": {"type": sampler, "sample_count": int(spp)},
    }


def _quad_light(light: dict, index: int) -> dict:
    import mitsuba as mi

    corner = _vec3(light.get("corner"), [0, 0, 0])
    e0 = _vec3(light.get("edge0"), [1, 0, 0])
    e1 = _vec3(light.get("edge1"), [0, 0, 1])
    radiance = _vec3(light.get("radiance"), [1, 1, 1])
    cross = np.cross(e0, e1)
    area = np.linalg.norm(cross)
    if not area > 0:
        raise UnsupportedScene(f"lights[{index}]: edges span no area")
    normal = cross / area
    emitter = {"type": "area", "radiance": {"type": "rgb", "value": radiance.tolist()}}
    cosine = abs(np.dot(e0, e1)) / (np.linalg.norm(e0) * np.linalg.norm(e1))
    if cosine < 1e-6:
        m = np.eye(4)
        m[:3, 0], m[:3, 1], m[:3, 2] = e0 / 2, e1 / 2, normal
        m[:3, 3] = corner + (e0 + e1) / 2
        return {"type": "rectangle", "to_world": mi.ScalarTransform4f(m.tolist()), "emitter": emitter}
    # A parallelogram: two triangles wound so that their normal is cross(edge0, edge1).
    positions = np.array([corner, corner + e0, corner + e0 + e1, corner + e1])
    return {"type": "_mesh", "positions": positions, "triangles": np.array([[0, 1, 2], [0, 2, 3]]),
            "emitter": emitter}


def _mesh_object(name: str, positions: np.ndarray, normals: np.ndarray | None, triangles: np.ndarray,
                 bsdf, emitter=None):
    import mitsuba as mi

    props = mi.Properties()
    props["bsdf"] = bsdf
    if emitter is not None:
        props["emitter"] = emitter
    mesh = mi.Mesh(name, vertex_count=len(positions), face_count=len(triangles),
                   has_vertex_normals=normals is not None, props=props)
    params = mi.traverse(mesh)
    params["vertex_positions"] = positions.astype(np.float32).ravel().tolist()
    if normals is not None:
        params["vertex_normals"] = normals.astype(np.float32).ravel().tolist()
    params["faces"] = triangles.astype(np.uint32).ravel().tolist()
    params.update()
    return mesh


def convert(scene: str | Path | dict, *, width: int | None = None, height: int | None = None,
            spp: int | None = None, sampler: str = "independent", shading_normals: str = "razor",
            emitter_samples: int | None = None, bsdf_samples: int | None = None) -> dict:
    """A Mitsuba 3 scene dict (for mi.load_dict) of the Razor scene at frame 0.

    width/height/spp override the scene's film (as Razor's --width/--height/--spp do);
    shading_normals "razor" gives the meshes Razor's interpolated vertex normals, "flat" the
    face normals; emitter_samples/bsdf_samples go to Mitsuba's `direct` integrator (its
    defaults, one each with MIS, when None). The variant must be set before the call
    (mi.set_variant("scalar_rgb"))."""
    import mitsuba as mi

    if not isinstance(scene, dict):
        scene = load_scene(scene)
    render = scene.get("render") or {}
    if any(float(b) > 0 for b in render.get("background", [0, 0, 0])):
        raise UnsupportedScene("a non-black background (ambient occlusion from a sky) is not converted")
    film = scene.get("film") or {}
    width = int(width or film.get("width", 512))
    height = int(height or film.get("height", 512))
    spp = int(spp or film.get("spp", 0) or {"fast": 1, "balanced": 4, "high": 8}[render.get("quality", "balanced")])
    if shading_normals not in ("razor", "flat"):
        raise ValueError("shading_normals must be 'razor' or 'flat'")

    integrator: dict[str, Any] = {"type": "direct", "hide_emitters": True}
    if emitter_samples is not None:
        integrator["emitter_samples"] = int(emitter_samples)
    if bsdf_samples is not None:
        integrator["bsdf_samples"] = int(bsdf_samples)
    out: dict[str, Any] = {"type": "scene", "integrator": integrator,
                           "sensor": _camera(scene, width, height, spp, sampler)}

    effects = _effects(scene)
    for i, light in enumerate(scene.get("lights") or []):
        kind = light.get("type")
        if kind == "quad":
            if not effects["soft_shadows"]:
                continue
            converted = _quad_light(light, i)
            if converted["type"] == "_mesh":
                converted = _mesh_object(f"light_{i}", converted["positions"], None, converted["triangles"],
                                         mi.load_dict({"type": "diffuse"}), mi.load_dict(converted["emitter"]))
            out[f"light_{i}"] = converted
        elif kind == "point":
            if not effects["hard_shadows"]:
                continue
            out[f"light_{i}"] = {"type": "point", "position": _vec3(light.get("position"), [0, 0, 0]).tolist(),
                                 "intensity": {"type": "rgb", "value": _vec3(light.get("intensity"), [1, 1, 1]).tolist()}}
        else:
            raise UnsupportedScene(f"lights[{i}]: unknown type {kind!r}")

    materials = _materials(scene)
    bsdfs = {name: mi.load_dict(m) for name, m in materials.items()}
    for i, mesh in enumerate(node_meshes(scene)):
        if mesh["material"] not in bsdfs:
            raise UnsupportedScene(f"node {mesh['name']!r}: unknown material {mesh['material']!r}")
        normals = mesh["normals"] if shading_normals == "razor" else None
        out[f"mesh_{i}"] = _mesh_object(f"mesh_{i}_{mesh['name']}", mesh["positions"], normals,
                                        mesh["triangles"], bsdfs[mesh["material"]])
    return out

