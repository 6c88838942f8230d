"""parallel_speedup against the fake renderer, whose times follow Amdahl's law with a fixed
serial fraction per quality: the CSV's model columns must find that fraction, no overhead, and
project Amdahl's speedup; the figure and the report label the model as one."""

from __future__ import annotations

import pandas as pd
import pytest

from razorlab import execute, figures, report, spec

from fake_razor import SERIAL_FRACTION


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """The quick preset as on a 4-core machine (threads 1, 2, 4), one repetition, the full variant
    alone (the model's checks below count one variant's curves)."""
    import dataclasses

    from conftest import make_fake_bin

    tmp = tmp_path_factory.mktemp("ps")
    exp = spec.load("parallel_speedup")
    quick = dataclasses.replace(exp.preset("quick"), repetitions=1, variants=("full",))
    exp = dataclasses.replace(exp, presets={"quick": quick})
    summary = execute.run_experiment(exp, "quick", make_fake_bin(tmp / "bin", ("full",)), tmp / "results",
                                     nproc=4, progress=False)
    assert summary.ok, summary.text()
    return tmp / "results", pd.read_csv(summary.csv)


def test_the_csv_carries_the_model_labelled_as_one(run):
    _, df = run
    model = [c for c in df.columns if c.startswith("model_")]
    assert {"model_serial_fraction", "model_overhead_per_thread", "model_speedup", "model_speedup_at_8",
            "model_speedup_at_16", "model_fit_points"} <= set(model)
    assert sorted(df["threads"].unique()) == [1, 2, 4]
    for quality, s in SERIAL_FRACTION.items():
        rows = df[df["quality"] == quality]
        assert rows["model_serial_fraction"].tolist() == pytest.approx([s] * len(rows))
        assert rows["model_overhead_per_thread"].tolist() == pytest.approx([0.0] * len(rows), abs=1e-9)
        assert rows["model_speedup_at_16"].tolist() == pytest.approx([1 / (s + (1 - s) / 16)] * len(rows))
        assert (rows["model_fit_points"] == 2).all()


def test_the_figure_and_the_report_say_model(run, tmp_path):
    results, _ = run
    assert all(p.stat().st_size > 1000 for p in figures.make_figure("parallel_speedup", results, tmp_path))
    text = report.write_report(results, tmp_path, ["parallel_speedup"]).read_text()
    s = SERIAL_FRACTION["balanced"]
    line = [l for l in text.splitlines()
            if l.startswith("| Model-projected speedup on 8 threads, courtyard size 2, 128x128, balanced")]
    assert line and f"| {1 / (s + (1 - s) / 8):.3g}x |" in line[0] and "| projection, not scored" in line[0]
    assert "Model (a projection), forest size 1, 128x128, fast: serial fraction 0.250" in text
    assert "fast speedup" in text and "as the paper reports" in text


def test_the_legend_names_every_model_curve(run, tmp_path, monkeypatch):
    from razorlab.plots.base import FigureContext
    from razorlab.plots import parallel_speedup as plots

    seen = []
    monkeypatch.setattr(plots, "save", lambda fig, ctx: seen.append(fig) or [])
    plots.plot(run[1], FigureContext("parallel_speedup", run[0], tmp_path))
    labels = [t.get_text() for ax in seen[0].axes for t in ax.get_legend().get_texts()]
    assert sum("model (s=0.250, c=0.000)" in l for l in labels) == 2  # fast, on both scenes
    assert sum(l.endswith("measured") for l in labels) == 6 and "paper, 8 cores (balanced/high)" in labels


def test_both_ways_of_sharing_the_tree_are_measured_and_drawn(tmp_path, monkeypatch):
    """The preset compares the shared lazy tree (full) with per-thread trees; each gets its own
    speedup, model and curves."""
    import dataclasses

    from conftest import make_fake_bin
    from razorlab.plots.base import FigureContext
    from razorlab.plots import parallel_speedup as plots

    exp = spec.load("parallel_speedup")
    assert tuple(exp.preset("quick").variants) == ("full", "per_thread_trees")
    quick = dataclasses.replace(exp.preset("quick"), repetitions=1, qualities=("fast",))
    exp = dataclasses.replace(exp, presets={"quick": quick})
    summary = execute.run_experiment(exp, "quick", make_fake_bin(tmp_path / "bin", ("full", "per_thread_trees")),
                                     tmp_path / "results", nproc=2, progress=False)
    assert summary.ok, summary.text()
    df = pd.read_csv(summary.csv)
    assert set(df["variant"]) == {"full", "per_thread_trees"}
    assert df.groupby("variant")["model_serial_fraction"].count().tolist() == [4, 4]  # 2 scenes x 2 thread counts
    seen = []
    monkeypatch.setattr(plots, "save", lambda fig, ctx: seen.append(fig) or [])
    plots.plot(df, FigureContext("parallel_speedup", tmp_path / "results", tmp_path))
    labels = [t.get_text() for ax in seen[0].axes for t in ax.get_legend().get_texts()]
    assert any(l.startswith("per_thread_trees fast") for l in labels) and any(l.startswith("full fast") for l in labels)
    sentences = [l for l in plots.notes(df) if "one shared tree" in l]
    assert len(sentences) == 2 and all("per-thread trees" in l and "2 threads" in l for l in sentences)
