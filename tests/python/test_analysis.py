"""Reductions with known answers: Pareto fronts and the parallel speedup model."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from razorlab import analysis

from synthetic import parallel_speedup_csv


def test_the_pareto_front_keeps_only_points_nothing_beats_on_both():
    pts = pd.DataFrame({"label": list("abcdefg"),
                        "t": [1.0, 2.0, 2.0, 3.0, 4.0, 5.0, float("nan")],
                        "err": [0.5, 0.3, 0.4, 0.35, 0.1, 0.1, 0.0]})
    front = analysis.pareto_front(pts, "t", "err")
    # c loses to b (same time, more error), d to b, f to e (slower, same error), g has no time.
    assert front["label"].tolist() == ["a", "b", "e"]
    assert front["t"].is_monotonic_increasing and front["err"].is_monotonic_decreasing
    assert analysis.pareto_front(pts.iloc[0:0], "t", "err").empty


def test_best_within_a_time_budget():
    pts = pd.DataFrame({"label": ["a", "b", "e"], "t": [1.0, 2.0, 4.0], "err": [0.5, 0.3, 0.1]})
    assert analysis.best_within(pts, "t", "err", 3.0)["label"] == "b"
    assert analysis.best_within(pts, "t", "err", 4.0)["label"] == "e"
    assert analysis.best_within(pts, "t", "err", 0.5) is None


def _model_curve(s: float, c: float, threads: list[int]) -> dict[int, float]:
    return {p: 1 / (s + (1 - s) / p + c * (p - 1)) for p in threads}


def test_the_speedup_model_recovers_a_known_serial_fraction_and_overhead(tmp_path):
    s, c = 0.03, 0.01
    csv = parallel_speedup_csv(tmp_path / "p.csv", {"fast": _model_curve(s, c, [1, 2, 4, 8])}, serial=s)
    model = analysis.speedup_model(analysis.load(csv)).set_index("threads")
    assert model[f"{analysis.MODEL_PREFIX}serial_fraction"].tolist() == pytest.approx([s] * 4)
    assert model["model_overhead_per_thread"].tolist() == pytest.approx([c] * 4)
    assert model.loc[1, "model_fit_points"] == 3 and model.loc[1, "model_fit_rms_speedup"] == pytest.approx(0, abs=1e-9)
    assert model.loc[4, "model_speedup"] == pytest.approx(model.loc[4, "speedup"])
    assert model.loc[1, "model_speedup_at_16"] == pytest.approx(1 / (s + (1 - s) / 16 + 15 * c))
    assert model.loc[1, "model_peak_threads"] == pytest.approx(math.sqrt((1 - s) / c))


def test_a_curve_better_than_the_serial_share_allows_gets_no_negative_overhead(tmp_path):
    # Measured 2-thread speedup 1.99 with a 10% share outside the tile render: Amdahl allows
    # 1.82, so the least-squares c is negative; clamped, the model is Amdahl's.
    csv = parallel_speedup_csv(tmp_path / "p.csv", {"balanced": {1: 1.0, 2: 1.99}}, serial=0.1)
    model = analysis.speedup_model(analysis.load(csv))
    assert (model["model_overhead_per_thread"] == 0).all()
    assert model["model_speedup_at_8"].iloc[0] == pytest.approx(1 / (0.1 + 0.9 / 8))
    assert math.isinf(model["model_peak_threads"].iloc[0])


def test_without_a_multi_thread_run_the_model_projects_nothing(tmp_path):
    csv = parallel_speedup_csv(tmp_path / "p.csv", {"high": {1: 1.0}})
    model = analysis.speedup_model(analysis.load(csv))
    assert model["model_overhead_per_thread"].isna().all() and model["model_speedup_at_8"].isna().all()


def test_the_model_lands_on_every_ok_row_of_the_csv(tmp_path):
    csv = parallel_speedup_csv(tmp_path / "p.csv", {"fast": {1: 1.0, 2: 1.5}, "high": {1: 1.0, 2: 1.9}})
    df = analysis.load(csv)
    df.loc[len(df)] = {**df.iloc[0].to_dict(), "status": "failed", "job_index": 99}
    out = analysis.add_speedup_model(df)
    ok, failed = out[out["status"] == "ok"], out[out["status"] == "failed"]
    assert ok["model_speedup_at_8"].notna().all() and failed["model_speedup_at_8"].isna().all()
    by_quality = ok.groupby("quality")["model_overhead_per_thread"].nunique()
    assert (by_quality == 1).all()  # one model per configuration, on all of its rows
    fast = ok[ok["quality"] == "fast"].iloc[0]
    assert fast["model_overhead_per_thread"] == pytest.approx(1 / 1.5 - 0.02 - 0.98 / 2)


def test_the_amdahl_bound_rests_on_the_serial_fraction_alone(tmp_path):
    s = 0.05
    slow = parallel_speedup_csv(tmp_path / "slow.csv", {"high": {1: 1.0, 2: 1.2}}, serial=s)
    fast = parallel_speedup_csv(tmp_path / "fast.csv", {"high": {1: 1.0, 2: 1.9}}, serial=s)
    bounds = [analysis.speedup_model(analysis.load(csv))["model_amdahl_bound_at_8"].iloc[0] for csv in (slow, fast)]
    assert bounds == pytest.approx([1 / (s + (1 - s) / 8)] * 2)  # the 2-thread timing does not move it


def test_speedups_rest_on_the_repetitions_run_on_a_quiet_machine(tmp_path):
    csv = parallel_speedup_csv(tmp_path / "p.csv", {"balanced": {1: 1.0, 2: 1.8}}, busy=0.0)
    df = analysis.load(csv)
    disturbed = (df["repetition"] < 2) & (df["threads"] == 2)  # two of three 2-thread runs beside a compile
    df.loc[disturbed, "time_total_s"] *= 1.8
    df.loc[disturbed, "host_other_busy_cores"] = 1.0
    assert analysis.speedup(df).set_index("threads").loc[2, "speedup"] < 1.1  # the plain median is fooled
    model = analysis.speedup_model(df).set_index("threads")
    # the quiet 2-thread run (repetition 2, noise +2%) over the median of the quiet 1-thread runs
    assert model.loc[2, "speedup"] == pytest.approx(1.8 / 1.02) and model.loc[2, "n"] == 1
    assert model.loc[1, "n"] == 3  # a configuration keeps all of its quiet runs
    everyone_busy = df.assign(host_other_busy_cores=1.0)
    assert len(analysis.prefer_quiet(everyone_busy)) == len(df)  # no quiet run: all are kept
