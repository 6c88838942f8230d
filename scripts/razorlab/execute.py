"""Run an experiment's jobs locally or on a Dask cluster and write its tidy CSV.

Both paths call runner.run_job, the same pure function, so rows do not depend on scheduling.
Timing experiments run one job at a time: two renderers on the same cores would measure each
other. The CSV is rewritten after every finished job, so an interrupted long run keeps what
it measured.
"""

from __future__ import annotations

import sys
import time
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterable

import pandas as pd
from tqdm import tqdm

from . import accuracy, analysis, spec
from .machine import source_facts
from .runner import failed_rows, run_job

# The columns a reader looks for first; every other column follows in the order it appeared.
LEADING_COLUMNS = [
    "experiment", "preset", "job_index", "job_id", "repetition", "status", "scene",
    "scene_size", "scene_seed", "frames", "frame", "variant", "quality", "threads", "width",
    "height", "spp", "extra_args",
]
TRAILING_COLUMNS = ["image_png", "image_exr", "stats_json", "command", "error"]

RowsCallback = Callable[[list[dict[str, Any]]], None]


@dataclass
class RunSummary:
    """What happened in a run: counts, failures (job id and first error line), time, CSV."""

    experiment: str
    preset: str
    jobs: int
    failed: list[tuple[str, int, str]] = field(default_factory=list)
    rows: int = 0
    wall_s: float = 0.0
    csv: Path | None = None

    @property
    def ok(self) -> bool:
        """True when every job succeeded."""
        return not self.failed

    def text(self, note: str = "", max_failures: int = 10) -> str:
        """A short human summary, with the failed jobs (the first few) and their errors."""
        lines = [f"{self.experiment} ({self.preset}): {self.jobs - len(self.failed)}/{self.jobs} "
                 f"jobs ok, {self.rows} rows, {self.wall_s:.1f} s{note} -> {self.csv}"]
        for job_id, rep, err in self.failed[:max_failures]:
            lines.append(f"  FAILED {job_id} rep {rep}: {err}")
        if len(self.failed) > max_failures:
            lines.append(f"  ... and {len(self.failed) - max_failures} more failed jobs "
                         f"(status=failed rows in the CSV)")
        return "\n".join(lines)


def error_line(error: Any) -> str:
    """The last non-empty line of a stderr tail: where a renderer puts its message."""
    lines = [line for line in str(error or "").splitlines() if line.strip()]
    return lines[-1].strip() if lines else ""


def _safe_run(job: dict[str, Any], bin_dir: str, out_dir: str) -> list[dict[str, Any]]:
    """run_job, with a harness bug turned into a failed row rather than a lost run."""
    try:
        return run_job(job, bin_dir, out_dir)
    except Exception as err:  # noqa: BLE001 - any error of one job must not end the run
        return failed_rows(job, f"harness error: {type(err).__name__}: {err}")


def _progress(total: int, desc: str, enabled: bool) -> tqdm:
    """The progress bar, on stderr so that stdout stays for summaries."""
    return tqdm(total=total, desc=desc, unit="job", file=sys.stderr, disable=not enabled)


def run_local(jobs: list[dict], bin_dir: Path, out_dir: Path, parallel: int = 1,
              on_rows: RowsCallback | None = None, progress: bool = True) -> list[dict]:
    """Run jobs in this machine, one at a time or `parallel` renderer processes at once."""
    if parallel <= 1:
        results = (_safe_run(job, str(bin_dir), str(out_dir)) for job in jobs)
        return _gather(results, len(jobs), jobs, on_rows, progress)
    # Threads suffice: each job's work is a renderer subprocess, not Python.
    with ThreadPoolExecutor(max_workers=parallel) as pool:
        futures = [pool.submit(_safe_run, j, str(bin_dir), str(out_dir)) for j in jobs]
        results = (fut.result() for fut in as_completed(futures))
        return _gather(results, len(jobs), jobs, on_rows, progress)


def _gather(results: Iterable[list[dict]], total: int, jobs: list[dict],
            on_rows: RowsCallback | None, progress: bool) -> list[dict]:
    """Collect each finished job's rows as they come, with the progress bar and callback."""
    rows: list[dict] = []
    with _progress(total, jobs[0]["experiment"] if jobs else "", progress) as bar:
        for new in results:
            rows += new
            bar.update(1)
            if on_rows:
                on_rows(new)
    return rows


def _dask_client(cluster: Any):
    """A dask.distributed Client for an address string, a cluster object or a Client."""
    from dask.distributed import Client

    if isinstance(cluster, Client):
        return cluster, False
    return Client(cluster), True


def timing_warnings(nthreads: dict[str, int]) -> list[str]:
    """Why a cluster would disturb timing jobs: several task threads or workers per host."""
    warnings = []
    busy = sorted(w for w, n in nthreads.items() if n > 1)
    if busy:
        warnings.append(f"workers {busy} run several tasks at once; start them with "
                        "--nthreads 1 so that timing jobs do not share cores")
    hosts = [w.rsplit(":", 1)[0] for w in nthreads]
    shared = sorted({h for h in hosts if hosts.count(h) > 1})
    if shared:
        warnings.append(f"hosts {shared} carry several workers; run one worker per machine "
                        "for timing experiments")
    return warnings


def run_dask(jobs: list[dict], bin_dir: Path, out_dir: Path, cluster: Any,
             on_rows: RowsCallback | None = None, progress: bool = True,
             timing: bool = False) -> list[dict]:
    """Submit the jobs to a Dask cluster: the same run_job on the workers.

    Workers must see the binaries, the scripts and out_dir at the same paths (a shared file
    system): run_job is pickled by reference, so each worker puts scripts/ on its sys.path.
    For timing experiments, start workers with --nthreads 1 and one worker per machine.
    """
    from dask.distributed import as_completed as dask_completed

    client, owned = _dask_client(cluster)
    try:
        if timing:
            for warning in timing_warnings(client.nthreads()):
                print(f"warning: {warning}", file=sys.stderr)
        scripts_dir = str(Path(__file__).resolve().parents[1])
        # exec is pickled by name, so this runs on every worker without importing razorlab.
        client.run(exec, f"import sys\nif {scripts_dir!r} not in sys.path: "
                         f"sys.path.insert(0, {scripts_dir!r})")
        futures = client.map(_safe_run, jobs, bin_dir=str(bin_dir), out_dir=str(out_dir),
                             pure=False)
        results = (fut.result() for fut in dask_completed(futures))
        return _gather(results, len(jobs), jobs, on_rows, progress)
    finally:
        if owned:
            client.close()


def order_columns(columns: Iterable[str]) -> list[str]:
    """Leading identity columns, then measurements as they came, then paths and errors."""
    columns = list(dict.fromkeys(columns))
    lead = [c for c in LEADING_COLUMNS if c in columns]
    trail = [c for c in TRAILING_COLUMNS if c in columns]
    middle = [c for c in columns if c not in lead and c not in trail]
    return lead + middle + trail


def tidy(rows: list[dict[str, Any]], extra: dict[str, Any] | None = None) -> pd.DataFrame:
    """Rows to one DataFrame: one row per (job, repetition, frame), sorted, columns ordered."""
    df = pd.DataFrame([{**r, **(extra or {})} for r in rows])
    if df.empty:
        return df
    df = df.sort_values(["job_index", "frame"], kind="stable", na_position="first")
    return df[order_columns(df.columns)].reset_index(drop=True)


def write_csv(df: pd.DataFrame, path: Path) -> None:
    """Write atomically (temp file, then rename), so a reader never sees half a CSV."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(".csv.tmp")
    df.to_csv(tmp, index=False)
    tmp.replace(path)


def check_parallel(exp: spec.Experiment, parallel: int, force: bool) -> None:
    """Refuse parallel jobs for a timing experiment unless forced (they disturb each other)."""
    if exp.timing and parallel > 1 and not force:
        raise ValueError(f"{exp.name} is a timing experiment: its jobs run one at a time so "
                         f"that they do not disturb each other; --jobs {parallel} would "
                         f"corrupt its timings (use --force-parallel to do it anyway)")


def run_experiment(exp: spec.Experiment, preset: str = "quick", bin_dir: Path = Path("build"),
                   out_dir: Path = Path("results"), parallel: int = 1, cluster: Any = None,
                   nproc: int | None = None, force_parallel: bool = False,
                   progress: bool = True) -> RunSummary:
    """Expand, run and write results/<experiment>.csv; return a summary (never raise on jobs)."""
    check_parallel(exp, parallel, force_parallel)
    jobs = spec.expand(exp, preset, nproc)
    out_dir = Path(out_dir).resolve()
    csv = out_dir / f"{exp.name}.csv"
    facts = source_facts()
    done: list[dict] = []

    def checkpoint(new: list[dict]) -> None:
        done.extend(new)
        write_csv(tidy(done, facts), csv)

    t0 = time.perf_counter()
    if cluster is not None:
        rows = run_dask(jobs, Path(bin_dir).resolve(), out_dir, cluster, checkpoint, progress,
                        timing=exp.timing)
    else:
        rows = run_local(jobs, Path(bin_dir).resolve(), out_dir, parallel, checkpoint, progress)
    df = tidy(rows, facts)
    if exp.reference and not df.empty:
        df = accuracy.add_image_errors(df, out_dir, exp.reference)
    if exp.speedup_model and not df.empty:
        df = analysis.add_speedup_model(df)
    write_csv(df, csv)
    failed = [(r["job_id"], r["repetition"], error_line(r.get("error")))
              for r in rows if r.get("status") != "ok"]
    return RunSummary(experiment=exp.name, preset=preset, jobs=len(jobs), failed=failed,
                      rows=len(df), wall_s=time.perf_counter() - t0, csv=csv)
