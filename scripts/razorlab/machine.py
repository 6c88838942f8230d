"""Facts about the machine and the source tree, recorded in every result row.

A number without the machine and the commit that produced it cannot be compared later, so
every row carries them. Host facts are gathered where the job runs (a Dask worker may be
another machine); the commit is gathered where the jobs are submitted.
"""

from __future__ import annotations

import datetime as _dt
import functools
import os
import platform
import subprocess
from pathlib import Path

from .spec import REPO_ROOT, usable_cores


@functools.lru_cache(maxsize=1)
def cpu_model(cpuinfo: str = "/proc/cpuinfo") -> str:
    """The CPU's model name from /proc/cpuinfo (or platform's guess where there is none)."""
    try:
        for line in Path(cpuinfo).read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def host_facts() -> dict[str, object]:
    """The running machine: CPU model, logical and usable cores, host name."""
    return {
        "host_cpu": cpu_model(),
        "host_logical_cores": os.cpu_count() or 1,
        "host_usable_cores": usable_cores(),
        "host_name": platform.node(),
    }


def cpu_busy_seconds(stat: str = "/proc/stat") -> float | None:
    """Seconds all cores together have been busy since boot (user, nice, system, irq, softirq
    and steal time), or None without /proc/stat. Why: the machine's busy time during a job,
    less the job's own CPU time, is what other processes (or the hypervisor) took from it."""
    try:
        fields = Path(stat).read_text().splitlines()[0].split()
    except (OSError, IndexError):
        return None
    if not fields or fields[0] != "cpu" or len(fields) < 9:
        return None
    user, nice, system, _idle, _iowait, irq, softirq, steal = (int(x) for x in fields[1:9])
    return (user + nice + system + irq + softirq + steal) / os.sysconf("SC_CLK_TCK")


def children_cpu_seconds() -> float:
    """CPU seconds of this process's finished children (a job's renderer, once waited for)."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def other_busy_cores(busy_before: float | None, busy_after: float | None, own_cpu_s: float,
                     wall_s: float) -> float | None:
    """How many cores' worth of work other processes did during a job (0: a quiet machine).
    Meaningful for jobs run one at a time, as timing experiments run."""
    if busy_before is None or busy_after is None or wall_s <= 0:
        return None
    return max(busy_after - busy_before - own_cpu_s, 0.0) / wall_s


def _git(args: list[str], cwd: Path) -> str | None:
    """Run a git query, None when git or the repository is missing (e.g. an exported tarball)."""
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                             timeout=10, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


# The harness's own outputs: tracked, and rewritten by every run, so never a sign that the
# source a row was measured with differs from its commit.
OUTPUT_DIRS = ("results", "paper_figures")


def source_facts(repo: Path = REPO_ROOT) -> dict[str, object]:
    """The commit and whether its source had uncommitted changes (the harness's outputs aside),
    plus the date of the run."""
    status = _git(["status", "--porcelain", "--untracked-files=no", "--", ".",
                   *(f":(exclude){d}" for d in OUTPUT_DIRS)], repo)
    return {
        "git_commit": _git(["rev-parse", "--short", "HEAD"], repo) or "unknown",
        "git_dirty": None if status is None else bool(status),
        "run_date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
    }
