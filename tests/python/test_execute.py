"""Whole experiments through the local path, the CLI and the Dask path: the tidy CSV."""

from __future__ import annotations

import os
import socket
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from razorlab import execute, spec

from conftest import REPO_ROOT

# Columns that differ between two runs of the same jobs (time, place of the run).
VOLATILE = ["wall_s", "started_at", "run_date", "command", "host_name", "host_other_busy_cores"]


def test_csv_has_one_row_per_job_repetition_and_frame(tiny_experiment, fake_bin, tmp_path):
    summary = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path, nproc=2,
                                     progress=False)
    assert summary.ok
    df = pd.read_csv(tmp_path / "tiny.csv")
    jobs = spec.expand(tiny_experiment, "quick", nproc=2)
    frames_per_job = {"0": 1, "1:2": 2}
    assert len(df) == sum(frames_per_job[j["frames"]] for j in jobs) == summary.rows
    assert not df.duplicated(["job_index", "repetition", "frame"]).any()
    assert not df.duplicated(["job_id", "repetition", "frame"]).any()
    for col in execute.LEADING_COLUMNS + ["time_total_s", "rays_total", "switch_lazy_build",
                                          "host_cpu", "git_commit", "run_date", "image_png"]:
        assert col in df.columns, col
    assert list(df.columns[:6]) == ["experiment", "preset", "job_index", "job_id",
                                    "repetition", "status"]
    no_lazy = df[df["variant"] == "no_lazy"]
    assert set(no_lazy["switch_lazy_build"]) == {0}
    assert set(df[df["variant"] == "full"]["switch_lazy_build"]) == {1}


def test_a_failed_job_is_recorded_and_the_run_goes_on(tiny_experiment, fake_bin, tmp_path):
    broken = spec.parse_experiment({
        "name": "broken_mix", "description": "", "feeds": "",
        "presets": {"quick": {"scenes": ["courtyard", "broken", "forest"],
                              "resolutions": [[8, 8]]}}})
    summary = execute.run_experiment(broken, "quick", fake_bin, tmp_path, nproc=1,
                                     progress=False)
    assert not summary.ok
    assert [f[0] for f in summary.failed] == ["broken_f0_full_balanced_t1_8x8"]
    assert "cannot load scene" in summary.text()
    df = pd.read_csv(tmp_path / "broken_mix.csv")
    assert list(df["status"]) == ["ok", "failed", "ok"]
    assert "cannot load scene" in df.loc[1, "error"]


def test_scene_files_are_found_wherever_the_harness_starts(fake_bin, tmp_path, monkeypatch):
    """A scene file named relative to the repository (as effect_cost's are) is found from any
    working folder: a Dask worker started elsewhere runs the job the same way."""
    exp = spec.parse_experiment({
        "name": "scene_file", "description": "", "feeds": "",
        "presets": {"quick": {"scenes": ["scenes/textured/scene.json"], "resolutions": [[8, 8]]}}})
    assert (REPO_ROOT / "scenes/textured/scene.json").exists()
    monkeypatch.chdir(tmp_path)
    summary = execute.run_experiment(exp, "quick", fake_bin, tmp_path / "out", nproc=1, progress=False)
    assert summary.ok, summary.text()


def test_timing_experiments_refuse_parallel_jobs(fake_bin, tmp_path):
    exp = spec.load("parallel_speedup")
    with pytest.raises(ValueError, match="timing experiment"):
        execute.run_experiment(exp, "quick", fake_bin, tmp_path, parallel=2)


def test_parallel_local_runs_give_the_same_rows(tiny_experiment, fake_bin, tmp_path):
    a = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path / "a", nproc=2,
                               progress=False)
    b = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path / "b", nproc=2,
                               parallel=3, progress=False)
    assert a.ok and b.ok
    da = pd.read_csv(a.csv).drop(columns=VOLATILE)
    db = pd.read_csv(b.csv).drop(columns=VOLATILE)
    pd.testing.assert_frame_equal(da, db)


def test_the_dask_path_gives_the_same_rows_as_the_local_path(tiny_experiment, fake_bin,
                                                              tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    local = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path / "local",
                                   nproc=2, progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=False,
                                  dashboard_address=None) as cluster:
        remote = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path / "dask",
                                        nproc=2, cluster=cluster.scheduler_address,
                                        progress=False)
    assert local.ok and remote.ok
    dl = pd.read_csv(local.csv).drop(columns=VOLATILE)
    dd = pd.read_csv(remote.csv).drop(columns=VOLATILE)
    pd.testing.assert_frame_equal(dl, dd)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_a_cluster_started_elsewhere_runs_the_jobs(tiny_experiment, fake_bin, tmp_path):
    """A `dask scheduler` and `dask worker` started as a user starts them, in another folder
    and without scripts/ on their path: the harness's code travels with the tasks (an
    in-process cluster shares this interpreter's imports and cannot show that)."""
    distributed = pytest.importorskip("dask.distributed")
    dask_cli = Path(sys.executable).with_name("dask")
    if not dask_cli.exists():
        pytest.skip(f"no dask command beside {sys.executable}")
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    common = dict(cwd=elsewhere, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    scheduler = subprocess.Popen([str(dask_cli), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--dashboard-address", ":0"], **common)
    worker = subprocess.Popen([str(dask_cli), "worker", address, "--nthreads", "1", "--nworkers", "2",
                               "--dashboard-address", ":0"], **common)
    try:
        with distributed.Client(address, timeout=60) as client:
            client.wait_for_workers(2, timeout=60)
        local = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path / "local",
                                       nproc=2, progress=False)
        remote = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path / "dask",
                                        nproc=2, cluster=address, progress=False)
    finally:
        for p in (worker, scheduler):
            p.terminate()
            p.wait(timeout=30)
    assert local.ok and remote.ok, remote.failed
    dl = pd.read_csv(local.csv).drop(columns=VOLATILE)
    dd = pd.read_csv(remote.csv).drop(columns=VOLATILE)
    pd.testing.assert_frame_equal(dl, dd)


def _script(name: str, *args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(REPO_ROOT / "scripts" / name), *args],
                          capture_output=True, text=True, timeout=300)


def test_the_command_lines_reproduce_everything(fake_bin, tmp_path, monkeypatch):
    monkeypatch.setenv("RAZORLAB_CACHE_PROFILE", "none")  # no valgrind over the fake binary
    results, figs = tmp_path / "results", tmp_path / "figs"
    dry = _script("run_experiment.py", "parallel_speedup", "--dry-run", "--nproc", "4")
    assert dry.returncode == 0 and "t4_128x128" in dry.stdout
    out = _script("reproduce.py", "--bin-dir", str(fake_bin), "--results", str(results),
                  "--out", str(figs), "--no-progress")
    assert out.returncode == 0, out.stderr
    assert "total:" in out.stdout
    # The plan before the run, and the whole preset's time against its promise after it.
    assert "== plan: preset quick ==" in out.stdout and "estimate: about" in out.stdout
    assert "budget:  within the quick preset's 15 min" in out.stdout
    for name in ("gallery", "parallel_speedup", "accuracy_vs_time"):
        assert (results / f"{name}.csv").exists()
        assert (figs / f"{name}.png").stat().st_size > 0
        assert (figs / f"{name}.pdf").stat().st_size > 0
    text = (figs / "REPORT.md").read_text()
    assert "## parallel_speedup" in text and "## accuracy_vs_time" in text and "thread_scaling" not in text
    assert pd.read_csv(results / "parallel_speedup.csv")["model_speedup_at_8"].notna().all()
    # One experiment rerun: its section is new, every other experiment's stays in the report.
    again = _script("reproduce.py", "--bin-dir", str(fake_bin), "--results", str(results),
                    "--out", str(figs), "--no-progress", "--experiment", "gallery")
    assert again.returncode == 0, again.stderr
    text = (figs / "REPORT.md").read_text()
    assert "## gallery" in text and "## parallel_speedup" in text and "## accuracy_vs_time" in text


def test_the_command_line_exits_nonzero_on_a_missing_binary(tmp_path):
    out = _script("run_experiment.py", "gallery", "--bin-dir", str(tmp_path / "nothing"),
                  "--out", str(tmp_path / "r"), "--no-progress")
    assert out.returncode == 1
    assert "FAILED" in out.stdout and "binary not found" in out.stdout
    bad = _script("run_experiment.py", "no_such_experiment")
    assert bad.returncode == 2 and "known:" in bad.stderr


def test_cluster_layouts_that_disturb_timings_are_named():
    assert execute.timing_warnings({"tcp://a:1": 1, "tcp://b:1": 1}) == []
    warnings = execute.timing_warnings({"tcp://a:1": 2, "tcp://a:2": 1})
    assert len(warnings) == 2 and "--nthreads 1" in warnings[0]


def test_a_resumed_run_keeps_finished_jobs_and_runs_the_rest(tiny_experiment, fake_bin, tmp_path):
    first = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path, nproc=2,
                                   progress=False)
    assert first.ok and first.resumed == 0
    full = pd.read_csv(first.csv)
    # An interrupted run: the CSV lost its last jobs, and one job failed.
    jobs = spec.expand(tiny_experiment, "quick", nproc=2)
    cut = full[full["job_index"] < len(jobs) - 3].copy()
    failed_id = cut["job_id"].iloc[0]
    cut.loc[(cut["job_id"] == failed_id) & (cut["repetition"] == 0), "status"] = "failed"
    cut.to_csv(first.csv, index=False)

    plan = execute.estimate(tiny_experiment, "quick", tmp_path, resume=True, nproc=2)
    assert (plan.jobs, plan.finished) == (len(jobs), len(jobs) - 3 - 1)
    # The tiny experiment declares no budget, and the jobs left have no ok measurement.
    assert plan.seconds == 0

    again = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path, nproc=2,
                                   progress=False, resume=True)
    assert again.ok and again.resumed == len(jobs) - 4
    assert "finished earlier" in again.text()
    df = pd.read_csv(again.csv)
    assert len(df) == len(full)
    assert not df.duplicated(["job_id", "repetition", "frame"]).any()
    assert set(df["status"]) == {"ok"}
    pd.testing.assert_frame_equal(df.drop(columns=VOLATILE), full.drop(columns=VOLATILE))


def test_resume_reruns_jobs_whose_settings_changed(tiny_experiment, fake_bin, tmp_path):
    first = execute.run_experiment(tiny_experiment, "quick", fake_bin, tmp_path, nproc=2,
                                   progress=False)
    df = pd.read_csv(first.csv)
    df["extra_args"] = "--shadow-rays 9"  # measured with other settings than the jobs ask for
    df.to_csv(first.csv, index=False)
    plan = execute.estimate(tiny_experiment, "quick", tmp_path, resume=True, nproc=2)
    assert plan.finished == 0
    # Without resume nothing counts as finished, and every measured wall time is the estimate.
    fresh = execute.estimate(tiny_experiment, "quick", tmp_path, resume=False, nproc=2)
    assert fresh.finished == 0
    assert fresh.seconds == pytest.approx(df.drop_duplicates(["job_id", "repetition"])["wall_s"].sum())


def test_a_row_is_dirty_for_changed_source_not_for_the_harness_outputs(tmp_path):
    """Every run rewrites results/ and paper_figures/ (tracked): that is not a dirty source."""
    from razorlab.machine import source_facts

    env = {"GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@t", "GIT_COMMITTER_NAME": "t",
           "GIT_COMMITTER_EMAIL": "t@t", "PATH": os.environ.get("PATH", "/usr/bin:/bin")}
    git = lambda *a: subprocess.run(["git", "-C", str(tmp_path), *a], check=True, env=env,
                                    capture_output=True)
    git("init", "-q")
    for name in ("razor/engine.cpp", "results/gallery.csv", "results/full/gallery.csv",
                 "paper_figures/REPORT.md"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("v1\n")
    git("add", "-A")
    git("commit", "-q", "-m", "one")
    assert source_facts(tmp_path)["git_dirty"] is False
    for name in ("results/gallery.csv", "results/full/gallery.csv", "paper_figures/REPORT.md"):
        (tmp_path / name).write_text("v2\n")
    assert source_facts(tmp_path)["git_dirty"] is False
    (tmp_path / "razor/engine.cpp").write_text("v2\n")
    assert source_facts(tmp_path)["git_dirty"] is True
