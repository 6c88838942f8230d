"""Run one job: one renderer process, its stats JSON, and the result rows it gives.

`run_job(job, bin_dir, out_dir) -> list[row]` is the single function both the local path and
the Dask path call, so a result never depends on how it was scheduled. It never raises for a
renderer's failure: a failed job becomes one row with status "failed" and the tail of the
renderer's stderr, so a long run keeps going and the CSV shows what broke.
"""

from __future__ import annotations

import datetime as _dt
import functools
import json
import math
import os
import re
import shlex
import shutil
import signal
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Any

from .machine import children_cpu_seconds, cpu_busy_seconds, host_facts, other_busy_cores
from .spec import REPO_ROOT, frames_arg

STDERR_TAIL_CHARS = 2000
VERSION_TIMEOUT_S = 30

# Where a stats key collides with a job parameter (scene, threads, width, ...), the job's value
# keeps the plain name (it is what we asked for) and the renderer's is kept as reported_<key>.
REPORTED_PREFIX = "reported_"


def binary_path(bin_dir: Path, variant: str) -> Path:
    """The binary of a variant: `razor` for full, `razor-<variant>` for every other."""
    return Path(bin_dir) / ("razor" if variant == "full" else f"razor-{variant}")


def parse_version(text: str) -> dict[str, Any]:
    """Parse `razor 0.1.0 variant=full lazy_build=0 ... simd=avx2` into columns.

    The name and version become binary_name/binary_version, variant= becomes binary_variant,
    every other key=value becomes switch_<key> (0/1 as integers, anything else as text).
    """
    tokens = text.strip().split()
    if len(tokens) < 2:
        raise ValueError(f"unexpected --version output: {text!r}")
    cols: dict[str, Any] = {"binary_name": tokens[0], "binary_version": tokens[1]}
    for token in tokens[2:]:
        if "=" not in token:
            raise ValueError(f"unexpected --version token {token!r} in {text!r}")
        key, value = token.split("=", 1)
        if key == "variant":
            cols["binary_variant"] = value
        else:
            cols[f"switch_{key}"] = int(value) if value.lstrip("-").isdigit() else value
    return cols


@functools.lru_cache(maxsize=64)
def _version_cached(path: str, mtime_ns: int) -> dict[str, Any]:
    """--version of a binary, once per build of it (the mtime is part of the cache key)."""
    out = subprocess.run([path, "--version"], capture_output=True, text=True,
                         timeout=VERSION_TIMEOUT_S)
    if out.returncode != 0:
        raise RuntimeError(f"{path} --version exited {out.returncode}: {out.stderr.strip()}")
    return parse_version(out.stdout)


def read_version(binary: Path) -> dict[str, Any]:
    """The columns of a binary's --version (a copy, so callers may change it)."""
    return dict(_version_cached(str(binary), binary.stat().st_mtime_ns))


def flatten(data: dict[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dicts to flat columns: {"rays": {"camera": 1}} -> {"rays_camera": 1}.

    Lists (other than the frames, handled by the caller) are kept as JSON text so that a
    later key of the stats format still lands in the CSV instead of being lost.
    """
    flat: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            flat.update(flatten(value, f"{name}_"))
        elif isinstance(value, list):
            flat[name] = json.dumps(value)
        else:
            flat[name] = value
    return flat


def merge_reported(row: dict[str, Any], reported: dict[str, Any]) -> None:
    """Add renderer-reported columns to a row without overwriting what the job asked for."""
    for key, value in reported.items():
        if key in row:
            row[f"{REPORTED_PREFIX}{key}"] = value
        else:
            row[key] = value


def render_command(job: dict[str, Any], binary: Path, exr: Path, png: Path,
                   stats: Path) -> list[str]:
    """The renderer's command line for a job (the contract of `razor render`)."""
    frames: int | str = job["frames"]
    if isinstance(frames, str) and ":" not in frames:
        frames = int(frames)
    cmd = [str(binary), "render", str(job["scene"]), "--out", str(exr), "--png", str(png),
           "--threads", str(job["threads"]), "--quality", str(job["quality"]),
           *frames_arg(frames), "--width", str(job["width"]), "--height", str(job["height"]),
           "--stats", str(stats), "--quiet"]
    if job.get("spp") is not None:
        cmd += ["--spp", str(job["spp"])]
    if job.get("scene_size") is not None:
        cmd += ["--size", str(job["scene_size"])]
    if job.get("scene_seed") is not None:
        cmd += ["--seed", str(job["scene_seed"])]
    if job.get("extra_args"):
        cmd += shlex.split(job["extra_args"])
    return cmd


# Cache profiling (the adaptive_lod experiment's L2 misses, paper Figure 9). Hardware counters
# through `perf stat` where the machine exposes them; otherwise valgrind's cachegrind, told to
# simulate the paper machine's caches (Xeon X5355: 32 KB 8-way L1d, 4 MB 16-way L2 per core
# pair, 64-byte lines) rather than this host's (a VM may report a last-level cache of hundreds
# of MB, which nothing misses). Cachegrind is 20-100x slower: profiled settings render a reduced
# frame. Columns: cache_tool, cache_data_refs, cache_l1d_misses,
# cache_ll_misses (last level: L2 or L3 as the machine has them), cache_ll_miss_rate.
CACHEGRIND_CACHES = ["--I1=32768,8,64", "--D1=32768,8,64", "--LL=4194304,16,64"]
PERF_EVENTS = "L1-dcache-loads,L1-dcache-load-misses,LLC-loads,LLC-load-misses"
_CACHEGRIND_LINE = re.compile(r"==\d+==\s+(D\s+refs|D1\s+misses|LLd\s+misses|LL\s+misses|I\s+refs):\s+([\d,]+)")


@functools.lru_cache(maxsize=1)
def perf_counters_work() -> bool:
    """Whether `perf stat` can count cache events here (VMs and containers often cannot)."""
    try:
        proc = subprocess.run(["perf", "stat", "-x", ",", "-e", PERF_EVENTS, "true"],
                              capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return False
    return proc.returncode == 0 and "<not supported>" not in proc.stderr and "<not counted>" not in proc.stderr


def resolve_cache_profile(profile: str | None) -> str | None:
    """auto -> perf where the counters work, else cachegrind where valgrind is installed, else
    none. The environment variable RAZORLAB_CACHE_PROFILE (none, perf, cachegrind) overrides
    every setting's choice, e.g. to skip profiling on a machine without either tool."""
    forced = os.environ.get("RAZORLAB_CACHE_PROFILE")
    if forced and profile:
        profile = None if forced == "none" else forced
    if profile == "auto":
        if perf_counters_work():
            return "perf"
        return "cachegrind" if shutil.which("valgrind") else None
    return profile


def profiled_command(cmd: list[str], profile: str | None, scratch: Path) -> list[str]:
    """The render command under the cache profiler (unchanged without one)."""
    if profile == "cachegrind":
        return ["valgrind", "--tool=cachegrind", "--cache-sim=yes", *CACHEGRIND_CACHES,
                f"--cachegrind-out-file={scratch / 'cachegrind.out'}", *cmd]
    if profile == "perf":
        return ["perf", "stat", "-x", ",", "-e", PERF_EVENTS, "-o", str(scratch / "perf.csv"), *cmd]
    return cmd


def parse_cachegrind(stderr: str) -> dict[str, Any]:
    """The data-cache summary cachegrind prints at exit."""
    found: dict[str, int] = {}
    for m in _CACHEGRIND_LINE.finditer(stderr):
        found[" ".join(m.group(1).split())] = int(m.group(2).replace(",", ""))
    if "D refs" not in found:
        raise ValueError("no cachegrind summary in the output (is valgrind installed?)")
    refs, ll = found["D refs"], found.get("LLd misses", found.get("LL misses", 0))
    return {"cache_tool": "cachegrind", "cache_data_refs": refs, "cache_l1d_misses": found.get("D1 misses", 0),
            "cache_ll_misses": ll, "cache_ll_miss_rate": ll / refs if refs else math.nan}


def parse_perf(text: str) -> dict[str, Any]:
    """perf stat -x, output: value,unit,event,..."""
    counts: dict[str, int] = {}
    for line in text.splitlines():
        fields = line.split(",")
        if len(fields) >= 3 and fields[0].strip().isdigit():
            counts[fields[2].strip()] = int(fields[0])
    if "L1-dcache-loads" not in counts:
        raise ValueError(f"no cache counts in perf's output: {text[-300:]!r}")
    refs, ll = counts["L1-dcache-loads"], counts.get("LLC-load-misses", 0)
    return {"cache_tool": "perf", "cache_data_refs": refs, "cache_l1d_misses": counts.get("L1-dcache-load-misses", 0),
            "cache_ll_misses": ll, "cache_ll_miss_rate": ll / refs if refs else math.nan}


def _first_frame(frames: Any) -> int | None:
    """The first frame of a spec, for the frame column of a failed job's row."""
    try:
        return int(str(frames).split(":")[0])
    except ValueError:
        return None


def exit_reason(returncode: int) -> str:
    """A renderer's exit status in words: a signal by name, SIGKILL with its usual cause."""
    if returncode >= 0:
        return f"exit {returncode}"
    try:
        name = signal.Signals(-returncode).name
    except ValueError:
        name = f"signal {-returncode}"
    why = " (the kernel's OOM killer, most likely: the renderer ran out of memory)" if -returncode == signal.SIGKILL else ""
    return f"killed by {name}{why}"


def failed_rows(job: dict[str, Any], error: str, **extra: Any) -> list[dict[str, Any]]:
    """The single row that records a failed job (why: a failure is a result, not a gap)."""
    row = {**job, "status": "failed", "frame": _first_frame(job.get("frames")),
           "error": error[-STDERR_TAIL_CHARS:], **host_facts(), **extra}
    return [row]


def _image_paths(job: dict[str, Any], out_dir: Path, scratch: Path) -> tuple[Path, Path, bool]:
    """Where the images go: the first repetition keeps them, later ones write to scratch.

    Repetitions render the same image; keeping one per configuration saves gigabytes at
    1024x1024 and avoids two parallel repetitions writing the same file.
    """
    if job.get("repetition", 0) == 0:
        folder = out_dir / "images" / job["experiment"]
        folder.mkdir(parents=True, exist_ok=True)
        return folder / f"{job['job_id']}.exr", folder / f"{job['job_id']}.png", True
    return scratch / "image.exr", scratch / "image.png", False


def stats_rows(job: dict[str, Any], stats: dict[str, Any], base: dict[str, Any]) -> list[dict]:
    """One row per frame record of a stats JSON, with the job, the binary and the host."""
    top = flatten({k: v for k, v in stats.items() if k != "frames"})
    rows = []
    for record in stats.get("frames", []):
        row = {**job, "status": "ok", "frame": record.get("frame"), **base}
        merge_reported(row, top)
        merge_reported(row, flatten({k: v for k, v in record.items() if k != "frame"}))
        rows.append(row)
    return rows


def run_job(job: dict[str, Any], bin_dir: str | Path, out_dir: str | Path) -> list[dict]:
    """Run one job and return its rows: one per rendered frame, or one failed row.

    bin_dir and out_dir must be valid paths where this runs (on a Dask cluster: a shared
    file system). Images land in out_dir/images/<experiment>/, the raw stats JSON in
    out_dir/raw/<experiment>/ for provenance.
    """
    bin_dir, out_dir = Path(bin_dir).resolve(), Path(out_dir).resolve()
    binary = binary_path(bin_dir, job["variant"])
    if not binary.exists():
        return failed_rows(job, f"binary not found: {binary}")
    try:
        version = read_version(binary)
    except (OSError, RuntimeError, ValueError, subprocess.SubprocessError) as err:
        return failed_rows(job, f"--version failed: {err}")

    with tempfile.TemporaryDirectory(prefix="razor-job-") as tmp:
        scratch = Path(tmp)
        exr, png, kept = _image_paths(job, out_dir, scratch)
        stats_file = scratch / "stats.json"
        profile = resolve_cache_profile(job.get("cache_profile"))
        cmd = profiled_command(render_command(job, binary, exr, png, stats_file), profile, scratch)
        started = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
        base = {**version, **host_facts(), "started_at": started, "command": shlex.join(cmd)}
        busy0, own0 = cpu_busy_seconds(), children_cpu_seconds()
        t0 = time.perf_counter()
        try:
            # Scene files and arguments are named relative to the repository, wherever the
            # harness (or a Dask worker) was started.
            proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT,
                                  timeout=job.get("timeout_s") or None)
        except subprocess.TimeoutExpired as err:
            tail = (err.stderr or b"")
            tail = tail.decode(errors="replace") if isinstance(tail, bytes) else tail
            return failed_rows(job, f"timeout after {job.get('timeout_s')} s\n{tail}", **base)
        except OSError as err:
            return failed_rows(job, f"could not start the renderer: {err}", **base)
        base["wall_s"] = time.perf_counter() - t0
        # Other processes' load during the job: a timing taken beside a compile is disturbed.
        base["host_other_busy_cores"] = other_busy_cores(busy0, cpu_busy_seconds(),
                                                         children_cpu_seconds() - own0, base["wall_s"])
        base["returncode"] = proc.returncode
        if proc.returncode != 0:
            return failed_rows(job, proc.stderr or exit_reason(proc.returncode), **base)
        try:
            stats = json.loads(stats_file.read_text())
        except (OSError, json.JSONDecodeError) as err:
            return failed_rows(job, f"no readable stats JSON: {err}\n{proc.stderr}", **base)
        if not stats.get("frames"):
            return failed_rows(job, f"stats JSON has no frame records\n{proc.stderr}", **base)
        if profile:
            try:
                base.update(parse_cachegrind(proc.stderr) if profile == "cachegrind"
                            else parse_perf((scratch / "perf.csv").read_text()))
            except (OSError, ValueError) as err:
                return failed_rows(job, f"cache profile ({profile}): {err}", **base)

        raw_dir = out_dir / "raw" / job["experiment"]
        raw_dir.mkdir(parents=True, exist_ok=True)
        raw = raw_dir / f"{job['job_id']}_r{job.get('repetition', 0)}.json"
        shutil.copyfile(stats_file, raw)
        base["stats_json"] = str(raw.relative_to(out_dir))
        base["image_exr"] = str(exr.relative_to(out_dir)) if kept and exr.exists() else None
        base["image_png"] = str(png.relative_to(out_dir)) if kept and png.exists() else None
        return stats_rows(job, stats, base)
