"""One job against the fake renderer: rows, columns, switches, failures."""

from __future__ import annotations

import json

import pytest

from razorlab import runner, spec

VERSION = ("razor 0.1.0 variant=full lazy_build=0 hierarchical_build=0 scan_build=0 "
           "adaptive_lod=0 split_shading=0 simd=avx2 trace_isa=avx2")


def test_switches_are_parsed_from_the_version_line():
    cols = runner.parse_version(VERSION)
    assert cols["binary_name"] == "razor"
    assert cols["binary_version"] == "0.1.0"
    assert cols["binary_variant"] == "full"
    assert cols["switch_lazy_build"] == 0
    assert cols["switch_split_shading"] == 0
    assert cols["switch_simd"] == "avx2"
    assert cols["switch_trace_isa"] == "avx2"  # the ISA the rays were traced with, every row
    assert set(c for c in cols if c.startswith("switch_")) == {
        "switch_lazy_build", "switch_hierarchical_build", "switch_scan_build",
        "switch_adaptive_lod", "switch_split_shading", "switch_simd", "switch_trace_isa"}


@pytest.mark.parametrize("bad", ["", "razor", "razor 0.1 lazy_build"])
def test_a_malformed_version_line_is_an_error(bad):
    with pytest.raises(ValueError):
        runner.parse_version(bad)


def test_flatten_joins_nested_keys():
    flat = runner.flatten({"rays": {"camera": 1, "shadow": {"area": 2}}, "t": 3, "l": [1, 2]})
    assert flat == {"rays_camera": 1, "rays_shadow_area": 2, "t": 3, "l": "[1, 2]"}


def _job(tiny_experiment, **changes):
    job = spec.expand(tiny_experiment, "quick", nproc=2)[0]
    job.update(changes)
    return job


def test_a_job_gives_one_row_per_frame(tiny_experiment, fake_bin, tmp_path):
    job = _job(tiny_experiment, frames="1:3")
    rows = runner.run_job(job, fake_bin, tmp_path / "results")
    assert [r["frame"] for r in rows] == [1, 2, 3]
    row = rows[0]
    assert row["status"] == "ok"
    for col in ("time_total_s", "rays_camera", "rays_area_shadow", "rays_total",
                "base_patches", "micropolygons", "peak_memory_bytes", "machine_cpu",
                "switch_lazy_build", "binary_variant", "host_cpu", "host_logical_cores",
                "wall_s", "command", "image_png", "image_exr", "stats_json", "host_other_busy_cores"):
        assert col in row, col
    # The job's value keeps its name; the renderer's own report of it is kept beside it.
    assert row["threads"] == job["threads"] and row["reported_threads"] == job["threads"]
    assert (tmp_path / "results" / row["image_png"]).stat().st_size > 0
    raw = json.loads((tmp_path / "results" / row["stats_json"]).read_text())
    assert len(raw["frames"]) == 3


def test_the_command_follows_the_contract(tiny_experiment, fake_bin, tmp_path):
    job = _job(tiny_experiment, spp=8, scene_seed=5)
    cmd = runner.render_command(job, fake_bin / "razor", tmp_path / "a.exr",
                                tmp_path / "a.png", tmp_path / "s.json")
    assert cmd[1:3] == ["render", "courtyard"]
    for flag, value in (("--threads", "1"), ("--quality", "fast"), ("--frame", "0"),
                        ("--width", "8"), ("--height", "8"), ("--spp", "8"), ("--size", "1"),
                        ("--seed", "5")):
        assert cmd[cmd.index(flag) + 1] == value
    assert "--stats" in cmd and "--quiet" in cmd and "--png" in cmd


def test_later_repetitions_do_not_keep_images(tiny_experiment, fake_bin, tmp_path):
    job = _job(tiny_experiment, repetition=1)
    rows = runner.run_job(job, fake_bin, tmp_path)
    assert rows[0]["status"] == "ok" and rows[0]["image_png"] is None


def test_a_failing_render_is_recorded_not_raised(tiny_experiment, fake_bin, tmp_path):
    rows = runner.run_job(_job(tiny_experiment, scene="broken"), fake_bin, tmp_path)
    assert len(rows) == 1
    assert rows[0]["status"] == "failed"
    assert rows[0]["returncode"] == 3
    assert "cannot load scene 'broken'" in rows[0]["error"]


def test_a_missing_binary_is_recorded_as_failed(tiny_experiment, fake_bin, tmp_path):
    rows = runner.run_job(_job(tiny_experiment, variant="no_such_variant"), fake_bin, tmp_path)
    assert rows[0]["status"] == "failed"
    assert "razor-no_such_variant" in rows[0]["error"]


def _shell_razor(tmp_path, body: str):
    """A bin folder whose razor answers --version and otherwise runs the shell line `body`."""
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "razor").write_text('#!/bin/sh\n[ "$1" = --version ] && { echo "razor 0.1.0 '
                                   f'variant=full"; exit 0; }}\n{body}\n')
    (bin_dir / "razor").chmod(0o755)
    return bin_dir


def test_a_timeout_is_recorded_as_failed(tiny_experiment, tmp_path):
    slow = _shell_razor(tmp_path, "sleep 5")
    rows = runner.run_job(_job(tiny_experiment, timeout_s=0.5), slow, tmp_path / "r")
    assert rows[0]["status"] == "failed" and "timeout" in rows[0]["error"]


# --- settings axis and cache profiles ------------------------------------------------------

CACHEGRIND_STDERR = """==1== I   refs:      1,203,090,955
==1== D   refs:        433,286,624  (335,302,781 rd   + 97,983,843 wr)
==1== D1  misses:       59,678,043  ( 58,901,940 rd   +    776,103 wr)
==1== LLd misses:        1,219,249  (    762,855 rd   +    456,394 wr)
==1== LL misses:         1,237,111  (    780,717 rd   +    456,394 wr)
"""


def test_cachegrind_summary_is_parsed():
    from razorlab.runner import parse_cachegrind

    got = parse_cachegrind(CACHEGRIND_STDERR)
    assert got["cache_data_refs"] == 433_286_624
    assert got["cache_l1d_misses"] == 59_678_043
    assert got["cache_ll_misses"] == 1_219_249
    assert got["cache_ll_miss_rate"] == pytest.approx(1_219_249 / 433_286_624)
    with pytest.raises(ValueError, match="no cachegrind summary"):
        parse_cachegrind("razor: error: something else")


def test_perf_csv_is_parsed():
    from razorlab.runner import parse_perf

    text = "1000,,L1-dcache-loads,100.00,,\n50,,L1-dcache-load-misses,100.00,,\n7,,LLC-load-misses,100.00,,\n"
    got = parse_perf(text)
    assert (got["cache_data_refs"], got["cache_l1d_misses"], got["cache_ll_misses"]) == (1000, 50, 7)
    with pytest.raises(ValueError):
        parse_perf("<not supported>,,L1-dcache-loads,,,\n")


def test_profiled_command_wraps_only_when_asked(tmp_path):
    from razorlab.runner import profiled_command

    cmd = ["razor", "render", "x"]
    assert profiled_command(cmd, None, tmp_path) == cmd
    cg = profiled_command(cmd, "cachegrind", tmp_path)
    assert cg[0] == "valgrind" and cg[-3:] == cmd and "--LL=4194304,16,64" in cg
    assert profiled_command(cmd, "perf", tmp_path)[:2] == ["perf", "stat"]


def test_other_processes_load_is_the_machines_busy_time_less_the_jobs(tmp_path):
    from razorlab import machine

    stat = tmp_path / "stat"
    stat.write_text("cpu  100 20 30 4000 5 1 2 7 0 0\ncpu0 1 2 3 4 5 6 7 8 0 0\n")
    tick = machine.os.sysconf("SC_CLK_TCK")
    assert machine.cpu_busy_seconds(str(stat)) == pytest.approx((100 + 20 + 30 + 1 + 2 + 7) / tick)
    assert machine.cpu_busy_seconds(str(tmp_path / "missing")) is None
    # 10 s of wall time, 25 core-seconds busy of which 14 were the job's own: 1.1 cores of others.
    assert machine.other_busy_cores(100.0, 125.0, 14.0, 10.0) == pytest.approx(1.1)
    assert machine.other_busy_cores(100.0, 105.0, 6.0, 10.0) == 0.0  # never below zero
    assert machine.other_busy_cores(None, 105.0, 6.0, 10.0) is None


def test_a_renderer_killed_by_a_signal_says_so(tiny_experiment, tmp_path):
    killed = _shell_razor(tmp_path, "kill -9 $$")
    rows = runner.run_job(_job(tiny_experiment), killed, tmp_path / "r")
    assert rows[0]["status"] == "failed"
    assert rows[0]["error"].startswith("killed by SIGKILL") and "out of memory" in rows[0]["error"]
    assert runner.exit_reason(3) == "exit 3" and runner.exit_reason(-15) == "killed by SIGTERM"
