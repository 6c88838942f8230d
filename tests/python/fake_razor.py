#!/usr/bin/env python3
"""A stand-in for the razor binary that obeys its command-line contract.

The harness tests run against this instead of the C++ build: it answers --version, `info`
and `render` as the real binary does, writes a stats JSON with one record per frame and a
tiny PNG/EXR, and fails on request. Its "timings" follow Amdahl's law from a fixed serial
fraction per quality, so speedup figures are predictable without sleeping.

Environment: RAZOR_FAKE_VARIANT (default "full") names the variant it pretends to be.
Scene "broken" makes `render` fail with a message on stderr and exit status 3.

The quality knobs (--spp, --shadow-rays, --ao-rays, --micropolygon-pixels), once any of the
last three is given, set the rays and the time as in the renderer (more rays, finer
micropolygons: more time; an embree* variant traces faster but tessellates everything first).
A render with --sample-seed (what the accuracy experiments pass) writes a real EXR whose error
against a finer, better sampled render falls as the knobs rise (noise ~ 1/sqrt(rays), a
geometric error ~ the micropolygon size, a small offset for an embree* variant); the others
write a placeholder, so that the fake stays quick where no one reads the image.

A frame with --sample-seed records its sampling_error: the relmse that noise is expected to give (known in
closed form here, where the renderer estimates it). --target-error E chooses the fewest even
samples per pixel whose expected relmse is at most E (at least 2, one pass) and records it in
the frame's target_error, as the renderer does.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import struct
import sys
import zlib

VERSION = "0.1.0"
SWITCHES = ["lazy_build", "hierarchical_build", "scan_build", "adaptive_lod", "split_shading"]
SERIAL_FRACTION = {"fast": 0.25, "balanced": 0.08, "high": 0.05, "batch": 0.04}
RAYS_PER_PIXEL = {"fast": 4, "balanced": 18, "high": 72, "batch": 304}
KNOBS = {"fast": (1, 2, 8.0), "balanced": (4, 4, 4.0), "high": (8, 8, 1.41), "batch": (6, 6, 1.41)}  # shadow, ao, mp per quality
GENERATORS = {"courtyard": 9000, "forest": 20000, "shadow_wall": 200, "displacement": 64}


def variant() -> str:
    return os.environ.get("RAZOR_FAKE_VARIANT", "full")


def switches() -> dict[str, bool]:
    """All on for full; a no_<x> variant turns its switch off (as the real variants do)."""
    v = variant()
    off = v[3:] if v.startswith("no_") else None
    return {s: not (off and s.startswith(off)) for s in SWITCHES}


def version_line() -> str:
    sw = " ".join(f"{k}={int(v)}" for k, v in switches().items())
    return f"razor {VERSION} variant={variant()} {sw} simd=avx2 trace_isa=avx2"


def base_patches(scene: str, size: int) -> int:
    return GENERATORS.get(scene, 100) * size


def write_png(path: str, width: int, height: int, seed: int) -> None:
    """A small RGB PNG (at most 64x64) with a gradient, written with zlib only."""
    w, h = min(width, 64), min(height, 64)
    rows = b"".join(b"\x00" + bytes(((x * 4 + seed) % 256, (y * 4) % 256, (seed * 37) % 256)
                                    [c] for x in range(w) for c in range(3)) for y in range(h))

    def chunk(kind: bytes, data: bytes) -> bytes:
        return (struct.pack(">I", len(data)) + kind + data
                + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))

    png = (b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2, 0, 0, 0))
           + chunk(b"IDAT", zlib.compress(rows)) + chunk(b"IEND", b""))
    with open(path, "wb") as f:
        f.write(png)


def frame_list(args: argparse.Namespace) -> list[int]:
    """--frame K or --frames A:B (A to B inclusive)."""
    if args.frames:
        a, b = (int(x) for x in args.frames.split(":"))
        return list(range(a, b + 1))
    return [args.frame]


def knobs(args: argparse.Namespace) -> tuple[int, int, int, float]:
    """spp, shadow rays, AO rays and micropolygon size: the options, else the quality's."""
    shadow, ao, mp = KNOBS[args.quality]
    return (args.spp or {"fast": 1, "balanced": 4, "high": 8, "batch": 16}[args.quality], args.shadow_rays or shadow,
            args.ao_rays or ao, args.micropolygon_pixels or mp)


RELMSE_EPSILON = 0.01


def picture(args: argparse.Namespace):
    """The noiseless image (at most 64x64) and its pixel grid."""
    import numpy as np

    w, h = min(args.width, 64), min(args.height, 64)
    y, x = np.mgrid[0:h, 0:w].astype(np.float32) / 64
    return 0.5 + 0.3 * np.sin(6 * x + len(args.scene)) * np.cos(4 * y), x, y


def noise_sigma(spp: int, shadow: int, ao: int) -> float:
    return 0.1 * ((1 + 4 / shadow + 4 / ao) / spp) ** 0.5


def expected_relmse(args: argparse.Namespace, spp: int) -> float:
    """The relmse the noise of write_exr gives on average (ignoring the clamp at 0)."""
    _, shadow, ao, _ = knobs(args)
    pic, _, _ = picture(args)
    return float((noise_sigma(spp, shadow, ao) ** 2 / (pic ** 2 + RELMSE_EPSILON)).mean())


def choose_spp(args: argparse.Namespace) -> int:
    """The fewest even samples per pixel (at least 2) whose expected relmse is at most the target."""
    at_one = expected_relmse(args, 1)
    return max(2, 2 * math.ceil(at_one / args.target_error / 2))


def knob_rays(args: argparse.Namespace, pixels: int) -> tuple[int, int, float, float]:
    """Shadow rays, AO rays, the work factor of the geometry and an eager build's seconds."""
    spp, shadow, ao, mp = knobs(args)
    if args.shadow_rays is None and args.ao_rays is None and args.micropolygon_pixels is None:
        return pixels * RAYS_PER_PIXEL[args.quality], 0, 1.0, 0.0
    eager = variant().startswith("embree")
    build = 2e-7 * pixels / mp ** 2 if eager else 0.0
    return pixels * spp * shadow, pixels * spp * ao, (0.25 if eager else 1.0) * (1 + 2 / mp), build


def frame_record(args: argparse.Namespace, frame: int, size: int) -> dict:
    pixels = args.width * args.height
    rays_camera = pixels * (args.spp or 1)
    rays_shadow, rays_ao, geometry, build = knob_rays(args, pixels)
    total = rays_camera + rays_shadow + rays_ao
    work = total * 1e-6 * (1 + 0.1 * size) * (1 + 0.01 * frame) * geometry
    serial = SERIAL_FRACTION[args.quality]
    t = work * (serial + (1 - serial) / args.threads) + build
    return {
        "frame": frame, "time_total_s": t, "time_build_s": (t - build) * serial + build,
        "time_trace_s": (t - build) * 0.7, "time_shade_s": (t - build) * (0.3 - serial),
        "rays": {"camera": rays_camera, "area_shadow": rays_shadow, "point_shadow": 0,
                 "reflection": 0, "ambient_occlusion": rays_ao},
        "rays_total": total, "rays_per_second": total / t, "phase_one_vertices": 0,
        "base_patches": base_patches(args.scene, size), "grids": 50 * size,
        "micropolygons": 3000 * size * args.threads, "kd_nodes": 90 * size,
        "peak_memory_bytes": 10_000_000 + size, "built_memory_bytes": 1_000_000 + size,
    }


def write_exr(path: str, args: argparse.Namespace) -> None:
    """A small (at most 64x64) linear image: a smooth picture, noise of amplitude ~ 1/sqrt(rays)
    from the sample seed, a geometric error ~ the micropolygon size, an embree* offset."""
    import numpy as np
    import OpenEXR

    spp, shadow, ao, mp = knobs(args)
    pic, x, y = picture(args)
    noise = np.random.default_rng([args.sample_seed, spp, shadow, ao]).normal(0, noise_sigma(spp, shadow, ao), pic.shape)
    geometry = 0.01 * mp * np.sin(40 * x) * np.sin(40 * y)
    offset = 0.002 if variant().startswith("embree") else 0.0
    rgb = np.repeat((pic + noise + geometry + offset)[..., None], 3, axis=2).astype(np.float32)
    with OpenEXR.File({"compression": OpenEXR.ZIP_COMPRESSION, "type": OpenEXR.scanlineimage},
                      {"RGB": np.maximum(rgb, 0)}) as f:
        f.write(path)


def render(args: argparse.Namespace) -> int:
    if args.scene == "broken":
        print(f"razor: error: cannot load scene '{args.scene}': no such generator or file",
              file=sys.stderr)
        return 3
    if args.scene.endswith(".json") and not os.path.exists(args.scene):  # as the renderer: from its cwd
        print(f"razor: error: {args.scene}: cannot open the scene file (it does not exist)", file=sys.stderr)
        return 3
    size = args.size or 1
    if args.metric is not None and args.target_error is None:
        print(f"razor: error: --metric {args.metric}: give it with --target-error", file=sys.stderr)
        return 1
    if args.target_error is not None:
        if args.spp is not None:
            print("razor: error: --spp and --target-error: the target chooses the samples per pixel", file=sys.stderr)
            return 1
        args.spp = choose_spp(args)
    frames = [frame_record(args, f, size) for f in frame_list(args)]
    # The closed form needs numpy, which the fake imports only where an image is made.
    for record in frames if args.sample_seed is not None or args.target_error is not None else []:
        spp = knobs(args)[0]
        relmse = expected_relmse(args, spp)
        record["spp"] = spp
        record["sampling_error"] = {"available": True, "relmse": relmse, "samples_a": spp // 2,
                                    "samples_b": spp - spp // 2}
        if args.target_error is not None:
            _, shadow, ao, _ = knobs(args)
            record["target_error"] = {"metric": "relmse", "target": args.target_error, "reached": True, "spp": spp,
                                      "shadow_rays": shadow, "ao_rays": ao,
                                      "passes": [{"spp": spp, "pass_spp": spp, "shadow_rays": shadow, "ao_rays": ao,
                                                  "seconds": record["time_total_s"], "estimated_relmse": relmse,
                                                  "pass_relmse": relmse}]}
    stats = {
        "razor_version": VERSION, "variant": variant(), "switches": switches(),
        "scene": args.scene, "scene_size": size, "seed": args.seed or 1, "threads": args.threads,
        "quality": args.quality, "width": args.width, "height": args.height,
        "spp": None if args.target_error is not None else (args.spp or 4), "machine": {"cpu": "Fake CPU", "logical_cores": os.cpu_count()},
        "shadow_rays": knobs(args)[1], "ao_rays": knobs(args)[2], "micropolygon_pixels": knobs(args)[3],
        "frames": frames,
    }
    if args.sample_seed is not None:
        write_exr(args.out, args)
    else:
        with open(args.out, "wb") as f:
            f.write(b"fake exr\n")
    if args.png:
        write_png(args.png, args.width, args.height, len(args.scene))
    if args.stats:
        with open(args.stats, "w") as f:
            json.dump(stats, f)
    if not args.quiet:
        print(f"rendered {len(frames)} frames", file=sys.stderr)
    return 0


def main(argv: list[str]) -> int:
    if argv[:1] == ["--version"]:
        print(version_line())
        return 0
    p = argparse.ArgumentParser(prog="razor")
    sub = p.add_subparsers(dest="command", required=True)
    r = sub.add_parser("render")
    r.add_argument("scene")
    r.add_argument("--out", required=True)
    r.add_argument("--png")
    r.add_argument("--threads", type=int, default=1)
    r.add_argument("--quality", default="balanced", choices=sorted(SERIAL_FRACTION))
    g = r.add_mutually_exclusive_group()
    g.add_argument("--frame", type=int, default=0)
    g.add_argument("--frames")
    r.add_argument("--spp", type=int)
    r.add_argument("--width", type=int, default=512)
    r.add_argument("--height", type=int, default=512)
    r.add_argument("--size", type=int)
    r.add_argument("--seed", type=int)
    r.add_argument("--stats")
    r.add_argument("--quiet", action="store_true")
    r.add_argument("--sample-seed", type=int)
    r.add_argument("--micropolygon-pixels", type=float)
    r.add_argument("--geometric-error-probes", type=int)
    r.add_argument("--shadow-rays", type=int)
    r.add_argument("--ao-rays", type=int)
    r.add_argument("--crop")
    r.add_argument("--repeat-trace", action="store_true")
    r.add_argument("--target-error", type=float)
    r.add_argument("--metric", choices=["relmse"])
    i = sub.add_parser("info")
    i.add_argument("scene")
    i.add_argument("--size", type=int, default=1)
    args = p.parse_args(argv)
    if args.command == "info":
        info = {"scene": args.scene, "base_patches": base_patches(args.scene, args.size)}
        print(json.dumps(info))
        return 0
    return render(args)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
