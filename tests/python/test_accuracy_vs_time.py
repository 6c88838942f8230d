"""accuracy_vs_time against the fake renderer: one scene of the quick preset, once, through the
harness; both renderers' images judged by Razor's reference, the figure, the report's notes."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd
import pytest

from razorlab import analysis, execute, figures, image_error, report, spec
from razorlab.plots import accuracy_vs_time as plots

pytest.importorskip("OpenEXR")
pytest.importorskip("flip_evaluator")


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One quick run on Courtyard alone, one repetition (19 fake jobs)."""
    from conftest import make_fake_bin

    tmp = tmp_path_factory.mktemp("avt")
    exp = spec.load("accuracy_vs_time")
    quick = dataclasses.replace(exp.preset("quick"), scenes=(spec.Scene("courtyard", 2),), repetitions=1)
    exp = dataclasses.replace(exp, presets={"quick": quick})
    summary = execute.run_experiment(exp, "quick", make_fake_bin(tmp / "bin", ("full", "embree")), tmp / "results",
                                     nproc=2, progress=False)
    assert summary.ok, summary.text()
    return tmp / "results", pd.read_csv(summary.csv)


def _image(results, df, variant, setting):
    row = df[(df["variant"] == variant) & (df["setting"] == setting)].iloc[0]
    return row, image_error.read_exr(results / row["image_exr"])


def test_both_renderers_are_judged_by_razors_reference(run):
    results, df = run
    assert df["image_mean_flip"].notna().all() and set(df["variant"]) == {"full", "embree"}
    _, ref = _image(results, df, "full", "reference")
    for variant in ("full", "embree"):
        for setting in ("base", "spp16", "mp16", "reference"):
            row, img = _image(results, df, variant, setting)
            assert row["image_relative_rmse"] == pytest.approx(image_error.relative_rmse(ref, img), rel=1e-6)
    razor_ref, _ = _image(results, df, "full", "reference")
    embree_ref, _ = _image(results, df, "embree", "reference")
    assert razor_ref["image_rmse"] == 0 and embree_ref["image_rmse"] > 0  # the converged gap


def test_more_accuracy_costs_more_time_and_lowers_the_error(run):
    tab = plots.table(run[1]).set_index(["variant", "setting"])
    for variant in ("full", "embree"):
        for coarse, fine in (("spp1", "spp16"), ("shadow1", "shadow16"), ("ao1", "ao16"), ("mp16", "mp1")):
            c, f = tab.loc[(variant, coarse)], tab.loc[(variant, fine)]
            assert f["time_total_s"] > c["time_total_s"], (variant, coarse)
            assert f["image_mean_flip"] < c["image_mean_flip"], (variant, coarse)
    assert tab.loc[("full", "spp16"), "knob"] == "spp" and tab.loc[("full", "spp16"), "value"] == 16
    assert tab.loc[("embree", "base"), "shadow_rays"] == 4


def test_the_pareto_flags_are_the_fronts(run):
    tab = plots.table(run[1])
    for variant, part in tab[tab["setting"] != "reference"].groupby("variant"):
        front = analysis.pareto_front(part, "time_total_s", "image_mean_flip")
        assert set(part[part["pareto"]]["setting"]) == set(front["setting"]), variant
    assert not tab[tab["setting"] == "reference"]["pareto"].any()


def test_figure_and_report_answer_equal_time_and_equal_settings(run, tmp_path):
    results, df = run
    paths = figures.make_figure("accuracy_vs_time", results, tmp_path)
    assert all(p.stat().st_size > 1000 for p in paths)
    text = report.write_report(results, tmp_path, ["accuracy_vs_time"]).read_text()
    tab = plots.table(df).set_index(["variant", "setting"])
    ratio = tab.loc[("full", "base"), "time_total_s"] / tab.loc[("embree", "base"), "time_total_s"]
    assert f"Razor takes {ratio:.2f}x its time" in text
    assert "equal time (within Razor's base frame time" in text and "converged gap" in text
    assert "phase_one_vertices is 0 in every frame" in text
    assert "spp 1->16" in text and "mp 16->1" in text


def test_knob_labels_parse():
    assert plots.knob_of("spp16") == ("spp", 16.0)
    assert plots.knob_of("mp0.5") == ("mp", 0.5)
    assert plots.knob_of("base")[0] == "base" and np.isnan(plots.knob_of("reference")[1])
