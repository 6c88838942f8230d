#!/usr/bin/env python3
"""Per-ray-type traversal work from a `razor-counters render --stats` JSON, as a Markdown table.

Each frame's `traversal` object (razor/core/traversal_counts.h) holds, per ray type, the rays,
the packets they were traced in, and for every traversal step its `steps` (what ran: a packet
step serves all its active lanes at once) and `lanes` (the rays it served: what single rays would
count). The table sums the frames and gives per ray:
  *_per_ray   lanes / rays: the work each ray needs, however it was traced
  steps/ray   steps / rays: the work that ran (below lanes/ray where packets shared it)
  lanes/step  lanes / steps: the mean active lanes of a step (kD, lattice nodes, triangles)
  windows/box windows / boxes passed: windows (segments) tested per patch or grid box entered

Usage: scripts/traversal_table.py STATS.json [--frame N]
"""
import argparse
import json
import sys

STEPS = ["kd_interior", "kd_leaves", "boxes_tested", "boxes_passed", "windows", "lattice_nodes", "triangles", "blends"]


def summed(frames):
    total = {}
    for frame in frames:
        for ray_type, counts in frame.get("traversal", {}).items():
            t = total.setdefault(ray_type, {"rays": 0, "packets": 0, **{s: {"steps": 0, "lanes": 0} for s in STEPS}})
            t["rays"] += counts["rays"]
            t["packets"] += counts["packets"]
            for s in STEPS:
                t[s]["steps"] += counts[s]["steps"]
                t[s]["lanes"] += counts[s]["lanes"]
    return total


def ratio(a, b):
    return a / b if b else 0.0


def rows(total):
    for ray_type, t in total.items():
        rays = t["rays"]
        if rays == 0:
            continue
        kd = {k: t["kd_interior"][k] + t["kd_leaves"][k] for k in ("steps", "lanes")}
        yield {
            "ray type": ray_type,
            "rays": rays,
            "packets": t["packets"],
            "kd nodes/ray": ratio(kd["lanes"], rays),
            "kd leaves/ray": ratio(t["kd_leaves"]["lanes"], rays),
            "kd steps/ray": ratio(kd["steps"], rays),
            "kd lanes/step": ratio(kd["lanes"], kd["steps"]),
            "boxes tested/ray": ratio(t["boxes_tested"]["lanes"], rays),
            "boxes passed/ray": ratio(t["boxes_passed"]["lanes"], rays),
            "windows/box": ratio(t["windows"]["lanes"], t["boxes_passed"]["lanes"]),
            "lattice nodes/ray": ratio(t["lattice_nodes"]["lanes"], rays),
            "lattice lanes/step": ratio(t["lattice_nodes"]["lanes"], t["lattice_nodes"]["steps"]),
            "triangles/ray": ratio(t["triangles"]["lanes"], rays),
            "triangle lanes/step": ratio(t["triangles"]["lanes"], t["triangles"]["steps"]),
            "blends/ray": ratio(t["blends"]["lanes"], rays),
        }


def markdown(table):
    table = list(table)
    if not table:
        return "no traversal counts (render with razor-counters)\n"
    keys = list(table[0])
    fmt = lambda v: f"{v:.3g}" if isinstance(v, float) else str(v)
    lines = ["| " + " | ".join(keys) + " |", "|" + "---|" * len(keys)]
    lines += ["| " + " | ".join(fmt(r[k]) for k in keys) + " |" for r in table]
    return "\n".join(lines) + "\n"


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("stats")
    parser.add_argument("--frame", type=int, help="one frame only (default: every frame, summed)")
    args = parser.parse_args()
    with open(args.stats) as f:
        frames = json.load(f)["frames"]
    if args.frame is not None:
        frames = [f for f in frames if f["frame"] == args.frame]
    sys.stdout.write(markdown(rows(summed(frames))))


if __name__ == "__main__":
    main()
