"""Run an experiment's jobs locally or on a Dask cluster and write its tidy CSV.

Both paths call runner.run_job, the same pure function, so rows do not depend on scheduling.
Timing experiments run one job at a time: two renderers on the same cores would measure each
other. The CSV is rewritten after every finished job, so an interrupted long run keeps what
it measured, and a resumed run (resume=True) runs only the jobs the CSV lacks.
"""

from __future__ import annotations

import os
import socket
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
    resumed: int = 0  # jobs an earlier run had finished (resume): not run again

    @property
    def ok(self) -> bool:
        """True when every job succeeded."""
        return not self.failed

    def text(self, note: str = "", max_failures: int = 10) -> str:
        """A short human summary, with the failed jobs (the first few) and their errors."""
        resumed = f" ({self.resumed} finished earlier, kept)" if self.resumed else ""
        lines = [f"{self.experiment} ({self.preset}): {self.jobs - len(self.failed)}/{self.jobs} "
                 f"jobs ok{resumed}, {self.rows} rows, {self.wall_s:.1f} s{note} -> {self.csv}"]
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


def _load_harness_code(scripts_dir: str) -> str:
    """Python run on every worker before a run: this checkout's razorlab, imported afresh.

    Why afresh: a long-lived worker keeps the modules an earlier run imported, and would
    otherwise run that older harness code against this run's jobs. A worker inside this very
    process (an in-process cluster) already runs this code and keeps its modules."""
    here = (socket.gethostname(), os.getpid())
    return ("import os, socket, sys\n"
            f"if (socket.gethostname(), os.getpid()) != {here!r}:\n"
            "    for name in [m for m in sys.modules if m == 'razorlab' or m.startswith('razorlab.')]:\n"
            "        del sys.modules[name]\n"
            f"if {scripts_dir!r} in sys.path: sys.path.remove({scripts_dir!r})\n"
            f"sys.path.insert(0, {scripts_dir!r})\n")


def run_dask(jobs: list[dict], bin_dir: Path, out_dir: Path, cluster: Any,
             on_rows: RowsCallback | None = None, progress: bool = True,
             timing: bool = False) -> list[dict]:
    """Submit the jobs to a Dask cluster: the same run_job on the workers.

    Workers must see the scripts, the binaries and out_dir at the same paths (a shared file
    system); the scheduler needs nothing of the harness. For timing experiments, start workers
    with --nthreads 1 and one worker per machine.
    """
    import functools
    import operator
    import pickle

    from dask.distributed import as_completed as dask_completed

    client, owned = _dask_client(cluster)
    try:
        if timing:
            for warning in timing_warnings(client.nthreads()):
                print(f"warning: {warning}", file=sys.stderr)
        scripts_dir = str(Path(__file__).resolve().parents[1])
        # exec is pickled by name, so this runs on every worker without importing razorlab.
        client.run(exec, _load_harness_code(scripts_dir))
        # The scheduler unpickles every task it is given: one naming razorlab's function would
        # need razorlab where the scheduler runs (a `dask scheduler` started in another folder
        # or on another machine cannot import it). So the job function travels as bytes,
        # unpickled on a worker, and the tasks name only pickle.loads and operator.call.
        job_function = functools.partial(_safe_run, bin_dir=str(bin_dir), out_dir=str(out_dir))
        function = client.submit(pickle.loads, pickle.dumps(job_function), pure=False)
        futures = client.map(operator.call, [function] * len(jobs), jobs, pure=False)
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


# Job fields that do not say what a job runs: its place in this expansion and its time limit.
_NOT_IDENTITY = {"job_index", "timeout_s"}


def _cell(value: Any) -> str:
    """A job field or CSV cell as text, so that a job and its CSV round trip compare equal."""
    if value is None or (isinstance(value, float) and value != value):
        return ""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def _same_job(job: dict[str, Any], row: dict[str, Any]) -> bool:
    """Whether a CSV row was measured by this job (every field that says what it runs agrees)."""
    return all(_cell(job[k]) == _cell(row.get(k)) for k in job if k not in _NOT_IDENTITY)


def earlier_rows(csv: Path) -> list[dict[str, Any]]:
    """The rows of an earlier run's CSV (none when there is no readable CSV)."""
    if not csv.exists():
        return []
    try:
        return pd.read_csv(csv, low_memory=False).to_dict("records")
    except (pd.errors.EmptyDataError, pd.errors.ParserError):
        return []


def finished_jobs(jobs: list[dict], rows: list[dict[str, Any]]) -> dict[int, list[dict]]:
    """The jobs (by job_index) that an earlier run finished: rows of the same job and
    repetition, every one ok. Their rows keep their own commit and date columns."""
    by_key: dict[tuple[str, str], list[dict]] = {}
    for row in rows:
        by_key.setdefault((_cell(row.get("job_id")), _cell(row.get("repetition"))), []).append(row)
    done = {}
    for job in jobs:
        mine = by_key.get((_cell(job["job_id"]), _cell(job["repetition"])), [])
        if mine and all(r.get("status") == "ok" and _same_job(job, r) for r in mine):
            done[job["job_index"]] = [{**r, "job_index": job["job_index"]} for r in mine]
    return done


@dataclass
class Estimate:
    """What a run of one experiment's preset has left to do, before it starts."""

    experiment: str
    jobs: int
    finished: int
    seconds: float

    def text(self) -> str:
        done = f", {self.finished} finished earlier" if self.finished else ""
        return (f"{self.experiment:20s} {self.jobs - self.finished:4d} of {self.jobs:<4d} jobs to run"
                f"{done}: about {self.seconds:7.0f} s")


def estimate(exp: spec.Experiment, preset: str, out_dir: Path, resume: bool,
             nproc: int | None = None) -> Estimate:
    """The jobs left and their expected time: each job's wall time in an earlier run where one
    measured it, else its share of the preset's declared budget."""
    jobs = spec.expand(exp, preset, nproc)
    rows = earlier_rows(Path(out_dir) / f"{exp.name}.csv")
    done = finished_jobs(jobs, rows) if resume else {}
    measured: dict[tuple[str, str], float] = {}
    for row in rows:
        wall = row.get("wall_s")
        if isinstance(wall, (int, float)) and wall == wall and row.get("status") == "ok":
            # A job's rows (one per frame) all carry the job's wall time.
            measured[(_cell(row.get("job_id")), _cell(row.get("repetition")))] = float(wall)
    budget = exp.preset(preset).budget_s
    share = budget / len(jobs) if budget and jobs else 0.0
    seconds = sum(measured.get((_cell(j["job_id"]), _cell(j["repetition"])), share)
                  for j in jobs if j["job_index"] not in done)
    return Estimate(exp.name, len(jobs), len(done), seconds)


def check_parallel(exp: spec.Experiment, parallel: int, force: bool) -> None:
    """Refuse parallel jobs for a timing experiment unless forced (they disturb each other)."""
    if exp.timing and parallel > 1 and not force:
        raise ValueError(f"{exp.name} is a timing experiment: its jobs run one at a time so "
                         f"that they do not disturb each other; --jobs {parallel} would "
                         f"corrupt its timings (use --force-parallel to do it anyway)")


def run_experiment(exp: spec.Experiment, preset: str = "quick", bin_dir: Path = Path("build"),
                   out_dir: Path = Path("results"), parallel: int = 1, cluster: Any = None,
                   nproc: int | None = None, force_parallel: bool = False,
                   progress: bool = True, resume: bool = False) -> RunSummary:
    """Expand, run and write results/<experiment>.csv; return a summary (never raise on jobs).

    resume: jobs that the CSV already holds as finished (every row of the job and repetition
    ok, measured with the same settings) are not run again; their rows stay as they were, each
    naming the commit and date that produced it. Every other job runs.
    """
    check_parallel(exp, parallel, force_parallel)
    jobs = spec.expand(exp, preset, nproc)
    out_dir = Path(out_dir).resolve()
    csv = out_dir / f"{exp.name}.csv"
    facts = source_facts()
    finished = finished_jobs(jobs, earlier_rows(csv)) if resume else {}
    kept = [row for index in sorted(finished) for row in finished[index]]
    pending = [job for job in jobs if job["job_index"] not in finished]
    done: list[dict] = []

    def checkpoint(new: list[dict]) -> None:
        done.extend({**r, **facts} for r in new)
        write_csv(tidy(kept + done), csv)

    t0 = time.perf_counter()
    if not pending:
        rows = []
    elif cluster is not None:
        rows = run_dask(pending, Path(bin_dir).resolve(), out_dir, cluster, checkpoint, progress,
                        timing=exp.timing)
    else:
        rows = run_local(pending, Path(bin_dir).resolve(), out_dir, parallel, checkpoint, progress)
    df = tidy(kept + [{**r, **facts} for r in rows])
    if exp.reference and not df.empty:
        measured_earlier = frozenset(str(r["job_id"]) for rows_of_job in finished.values() for r in rows_of_job)
        df = accuracy.add_image_errors(df, out_dir, exp.reference, measured_earlier)
    if exp.speedup_model and not df.empty:
        df = analysis.add_speedup_model(df)
    write_csv(df, csv)
    failed = [(r["job_id"], r["repetition"], error_line(r.get("error")))
              for r in rows if r.get("status") != "ok"]
    return RunSummary(experiment=exp.name, preset=preset, jobs=len(jobs), failed=failed,
                      rows=len(df), wall_s=time.perf_counter() - t0, csv=csv,
                      resumed=len(finished))
