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


def _git(args: list[str], cwd: Path) -> str | None:
    """Run a git query, None when git or the repository is missing (e.g. an exported tarball)."""
    try:
        out = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True,
                             timeout=10, check=True)
        return out.stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None


def source_facts(repo: Path = REPO_ROOT) -> dict[str, object]:
    """The commit and whether the tree had uncommitted changes, plus the date of the run."""
    status = _git(["status", "--porcelain", "--untracked-files=no"], repo)
    return {
        "git_commit": _git(["rev-parse", "--short", "HEAD"], repo) or "unknown",
        "git_dirty": None if status is None else bool(status),
        "run_date": _dt.datetime.now().astimezone().isoformat(timespec="seconds"),
    }
