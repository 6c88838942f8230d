#!/usr/bin/env python3
"""A stand-in for the razor binary that obeys its command-line contract.

The harness tests run against this instead of the C++ build: it answers --version, `info`
and `render` as the real binary does, writes a stats JSON with one record per frame and a
tiny PNG/EXR, and fails on request. Its "timings" follow Amdahl's law from a fixed serial
fraction per quality, so speedup figures are predictable without sleeping.

Environment: RAZOR_FAKE_VARIANT (default "full") names the variant it pretends to be.
Scene "broken" makes `render` fail with a message on stderr and exit status 3.
"""

from __future__ import annotations

import argparse
import json
import os
import struct
import sys
import zlib

VERSION = "0.1.0"
SWITCHES = ["lazy_build", "hierarchical_build", "scan_build", "adaptive_lod", "split_shading"]
SERIAL_FRACTION = {"fast": 0.25, "balanced": 0.08, "high": 0.05}
RAYS_PER_PIXEL = {"fast": 4, "balanced": 18, "high": 72}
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
    return f"razor {VERSION} variant={variant()} {sw} simd=avx2"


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


def frame_record(args: argparse.Namespace, frame: int, size: int) -> dict:
    pixels = args.width * args.height
    rays_camera = pixels * (args.spp or 1)
    rays_shadow = pixels * RAYS_PER_PIXEL[args.quality]
    total = rays_camera + rays_shadow
    work = total * 1e-6 * (1 + 0.1 * size) * (1 + 0.01 * frame)
    serial = SERIAL_FRACTION[args.quality]
    t = work * (serial + (1 - serial) / args.threads)
    return {
        "frame": frame, "time_total_s": t, "time_build_s": t * serial, "time_trace_s": t * 0.7,
        "time_shade_s": t * (0.3 - serial),
        "rays": {"camera": rays_camera, "area_shadow": rays_shadow, "point_shadow": 0,
                 "reflection": 0, "ambient_occlusion": 0},
        "rays_total": total, "rays_per_second": total / t,
        "base_patches": base_patches(args.scene, size), "grids": 50 * size,
        "micropolygons": 3000 * size * args.threads, "kd_nodes": 90 * size,
        "peak_memory_bytes": 10_000_000 + size, "built_memory_bytes": 1_000_000 + size,
    }


def render(args: argparse.Namespace) -> int:
    if args.scene == "broken":
        print(f"razor: error: cannot load scene '{args.scene}': no such generator or file",
              file=sys.stderr)
        return 3
    size = args.size or 1
    frames = [frame_record(args, f, size) for f in frame_list(args)]
    stats = {
        "razor_version": VERSION, "variant": variant(), "switches": switches(),
        "scene": args.scene, "scene_size": size, "seed": args.seed or 1, "threads": args.threads,
        "quality": args.quality, "width": args.width, "height": args.height,
        "spp": args.spp or 4, "machine": {"cpu": "Fake CPU", "logical_cores": os.cpu_count()},
        "frames": frames,
    }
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
