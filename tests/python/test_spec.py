"""Experiment declarations and their expansion into jobs."""

from __future__ import annotations

import importlib.util

import pytest

from razorlab import spec


@pytest.mark.parametrize("nproc, expected", [
    (1, [1]), (2, [1, 2]), (3, [1, 2, 3]), (6, [1, 2, 4, 6]), (8, [1, 2, 4, 8]),
    (12, [1, 2, 4, 8, 12]),
])
def test_scaling_threads_go_up_to_and_include_nproc(nproc, expected):
    assert spec.scaling_threads(nproc) == expected


def test_thread_tokens_resolve_per_machine():
    assert spec.resolve_threads("all", 6) == [6]
    assert spec.resolve_threads((1, 3), 6) == [1, 3]
    with pytest.raises(ValueError):
        spec.resolve_threads("many", 4)


def test_expansion_is_the_full_cross_product(tiny_experiment):
    jobs = spec.expand(tiny_experiment, "quick", nproc=4)
    # 2 scenes x 2 frame specs x 2 variants x 1 quality x 2 threads x 1 resolution x 2 reps
    assert len(jobs) == 2 * 2 * 2 * 1 * 2 * 1 * 2
    configs = {(j["scene"], j["frames"], j["variant"], j["threads"]) for j in jobs}
    assert len(configs) == 16
    assert [j["job_index"] for j in jobs] == list(range(len(jobs)))


def test_repetitions_are_the_outer_loop(tiny_experiment):
    jobs = spec.expand(tiny_experiment, "quick", nproc=4)
    reps = [j["repetition"] for j in jobs]
    assert reps == sorted(reps)
    half = len(jobs) // 2
    assert [j["job_id"] for j in jobs[:half]] == [j["job_id"] for j in jobs[half:]]


def test_job_ids_are_unique_per_repetition(tiny_experiment):
    jobs = spec.expand(tiny_experiment, "quick", nproc=4)
    ids = [(j["job_id"], j["repetition"]) for j in jobs]
    assert len(set(ids)) == len(ids)
    assert all("/" not in j["job_id"] and ":" not in j["job_id"] for j in jobs)


def test_presets_default_missing_axes(tiny_experiment):
    jobs = spec.expand(tiny_experiment, "full", nproc=3)
    assert len(jobs) == 1
    job = jobs[0]
    assert (job["variant"], job["quality"], job["threads"]) == ("full", "balanced", 3)
    assert (job["width"], job["height"], job["frames"]) == (16, 16, "0")


def test_unknown_preset_and_keys_are_errors(tiny_experiment):
    with pytest.raises(KeyError, match="no preset"):
        spec.expand(tiny_experiment, "huge")
    with pytest.raises(ValueError, match="unknown preset keys"):
        spec.parse_experiment({"name": "x", "description": "", "feeds": "",
                               "presets": {"quick": {"scenes": ["a"], "thread": [1]}}})


def _declaration(name: str) -> dict:
    """An experiment file's EXPERIMENT dict as written (before the loader merges anything)."""
    path = spec.EXPERIMENTS_DIR / f"{name}.py"
    loader = importlib.util.spec_from_file_location(f"declared_{name}", path)
    module = importlib.util.module_from_spec(loader)
    loader.loader.exec_module(module)
    return module.EXPERIMENT


def test_a_preset_is_its_overrides_merged_shallowly_over_the_base():
    data = {"name": "m", "description": "", "feeds": "",
            "base": {"scenes": ["courtyard", "forest"], "threads": [1], "repetitions": 3,
                     "extra_args": ["--sample-seed", "1"]},
            "presets": {"quick": {"scenes": ["forest"], "resolutions": [[8, 8]]},
                        "full": {"repetitions": 5},
                        "same": {}}}
    merged = spec.preset_dicts(data)
    # A key the preset names replaces the base's value whole: no list is merged item by item.
    assert merged["quick"] == {"scenes": ["forest"], "threads": [1], "repetitions": 3,
                               "extra_args": ["--sample-seed", "1"], "resolutions": [[8, 8]]}
    assert merged["full"]["repetitions"] == 5 and merged["full"]["scenes"] == ["courtyard", "forest"]
    assert merged["same"] == data["base"]
    assert "resolutions" not in data["base"]  # the merge leaves the declaration as it was
    exp = spec.parse_experiment(data)
    assert [s.name for s in exp.preset("quick").scenes] == ["forest"]
    assert (exp.preset("full").repetitions, exp.preset("full").extra_args) == (5, ("--sample-seed", "1"))
    assert len(spec.expand(exp, "full", nproc=2)) == 2 * 5


def test_presets_without_a_base_are_written_out_whole():
    data = {"name": "w", "description": "", "feeds": "", "presets": {"quick": {"scenes": ["a"]}}}
    assert spec.preset_dicts(data) == {"quick": {"scenes": ["a"]}}


@pytest.mark.parametrize("base, presets, message", [
    ({"scenes": ["a"], "thread": [1]}, {"quick": {}}, r"unknown preset keys \['thread'\] in base"),
    ({"scenes": ["a"]}, {"quick": {"sp": 4}}, r"unknown preset keys \['sp'\] in preset 'quick'"),
    (["scenes"], {"quick": {}}, "base must be a dict"),
    ({"scenes": ["a"]}, {"quick": ["threads"]}, "preset 'quick' must be a dict"),
    ({}, {"quick": {"threads": [1]}}, "at least one scene"),
])
def test_a_stray_key_in_base_or_preset_is_refused_naming_where(base, presets, message):
    with pytest.raises(ValueError, match=message):
        spec.parse_experiment({"name": "x", "description": "", "feeds": "", "base": base, "presets": presets})


def test_shipped_experiments_say_what_presets_share_once():
    """Every experiment has a base, and no preset restates a value the base already gives."""
    for name in spec.discover():
        data = _declaration(name)
        assert data.get("base"), name
        for preset, overrides in data["presets"].items():
            repeated = [k for k, v in overrides.items() if k in data["base"] and data["base"][k] == v]
            assert not repeated, f"{name}, preset {preset!r} repeats the base's {repeated}"
        shared = [k for k in set.intersection(*(set(o) for o in data["presets"].values()))
                  if len({repr(o[k]) for o in data["presets"].values()}) == 1]
        assert not shared, f"{name}: every preset gives the same {shared}; say it once in base"


def test_every_shipped_experiment_has_quick_and_full():
    found = spec.discover()
    assert {"gallery", "parallel_speedup", "accuracy_vs_time"} <= set(found)
    assert "thread_scaling" not in found  # parallel_speedup replaced it
    for exp in found.values():
        assert {"quick", "full"} <= set(exp.presets), exp.name
        for preset in ("quick", "full"):
            assert spec.expand(exp, preset, nproc=2), (exp.name, preset)
            assert exp.preset(preset).budget_s is not None, (exp.name, preset)


def test_parallel_speedup_measures_every_power_of_two_and_nproc():
    exp = spec.load("parallel_speedup")
    assert exp.timing and exp.speedup_model
    for nproc in (2, 8, 16):
        threads = sorted({j["threads"] for j in spec.expand(exp, "quick", nproc)})
        assert threads == spec.scaling_threads(nproc)
    quick = spec.expand(exp, "quick", nproc=2)
    assert {(j["scene"], j["scene_size"]) for j in quick} == {("courtyard", 2), ("forest", 1)}
    assert {j["quality"] for j in quick} == {"fast", "balanced", "high"}
    assert {(j["width"], j["height"]) for j in quick} == {(128, 128)}
    full = spec.expand(exp, "full", nproc=2)
    assert {j["quality"] for j in full} == {"fast", "balanced", "high"}
    assert ("courtyard", 64) in {(j["scene"], j["scene_size"]) for j in full}


def test_accuracy_vs_time_sweeps_each_knob_alone_for_both_renderers():
    exp = spec.load("accuracy_vs_time")
    assert exp.timing and exp.reference == {"setting": "reference", "variant": "full"}
    for preset in ("quick", "full"):
        jobs = [j for j in spec.expand(exp, preset, nproc=2) if j["repetition"] == 0]
        assert {j["variant"] for j in jobs} == {"full", "embree"}
        base = {j["extra_args"] for j in jobs if j["setting"] == "base"}
        assert base == {"--sample-seed 1 --shadow-rays 4 --ao-rays 4 --micropolygon-pixels 4"}
        knobs = {j["setting"].rstrip("0123456789.") for j in jobs} - {"base", "reference"}
        assert knobs == {"spp", "shadow", "ao", "mp"}
        for j in jobs:  # one knob off the base at a time
            flags = j["extra_args"].split()
            off = [f for f, base_value in (("--shadow-rays", "4"), ("--ao-rays", "4"))
                   if flags[flags.index(f) + 1] != base_value]
            off += ["spp"] * (j["spp"] != 4) + ["mp"] * (flags[flags.index("--micropolygon-pixels") + 1] != "4")
            assert len(off) <= 1 or j["setting"] == "reference", j["job_id"]
        refs = [j for j in jobs if j["setting"] == "reference"]
        assert {j["variant"] for j in refs} >= {"full"} and all("--sample-seed 7" in j["extra_args"] for j in refs)
        assert all(j["spp"] >= 64 and "--micropolygon-pixels 0.5" in j["extra_args"] for j in refs)
    full = spec.expand(exp, "full", nproc=2)
    # The Embree tracer cannot hold 0.5- or 1-pixel micropolygons of a large frame in memory.
    assert not [j for j in full if j["variant"] == "embree" and j["setting"] in ("reference", "mp1")]
    # A knob sweep, not a paper-scale figure: 512x512 keeps the full preset within 4 hours.
    assert {(j["width"], j["height"]) for j in full} == {(512, 512)}


def test_gallery_covers_every_generated_scene():
    exp = spec.load("gallery")
    assert not exp.timing
    for preset, res in (("quick", 256), ("full", 1024)):
        jobs = spec.expand(exp, preset, nproc=2)
        assert {j["scene"] for j in jobs} == {"courtyard", "forest", "shadow_wall",
                                              "displacement"}
        assert {j["quality"] for j in jobs} == {"balanced"}
        assert {(j["width"], j["height"]) for j in jobs} == {(res, res)}
    full = spec.expand(exp, "full", nproc=2)
    assert ("courtyard", 64) in {(j["scene"], j["scene_size"]) for j in full}


@pytest.mark.parametrize("preset", spec.PRESET_NAMES)
def test_the_presets_fit_their_budgets(preset):
    """Quick within 15 minutes, full within 4 hours on an idle 2-core machine (issue 17)."""
    budgets = [exp.preset(preset).budget_s for exp in spec.discover().values()]
    assert all(b is not None and b > 0 for b in budgets)
    assert sum(budgets) <= spec.PRESET_BUDGET_S[preset]


def test_full_presets_render_courtyard_and_forest_at_paper_scale_where_they_time_figures():
    for name in ("batch_comparison", "performance_table", "parallel_speedup", "gallery"):
        scenes = {(s.name, s.size) for s in spec.load(name).preset("full").scenes}
        assert {("courtyard", 64), ("forest", 48)} <= scenes, name


def test_scene_labels_and_frame_arguments():
    assert spec.Scene("courtyard", 64).label == "courtyard-s64"
    assert spec.Scene("scenes/cornell.json", seed=3).label == "cornell-seed3"
    assert spec.Scene("scenes/cornell/scene.json").label == "cornell"  # not "scene": two would collide
    assert spec.Scene("scenes/textured/effects/no_bump.json").label == "no_bump"
    assert spec.frames_arg(4) == ["--frame", "4"]
    assert spec.frames_arg("0:9") == ["--frames", "0:9"]
    assert spec.usable_cores() >= 1


def test_settings_axis_labels_args_overrides_and_repetitions():
    exp = spec.parse_experiment({
        "name": "sweep", "description": "d", "feeds": "f", "timing": True,
        "presets": {"quick": {
            "scenes": ["courtyard"], "threads": [1], "resolutions": [[64, 64]], "repetitions": 3,
            "extra_args": ["--sample-seed", "1"],
            "settings": [
                {"label": "mp8", "args": "--micropolygon-pixels 8"},
                {"label": "profiled", "cache_profile": "cachegrind", "width": 16, "height": 16, "repetitions": 1},
            ]}}})
    jobs = spec.expand(exp, "quick", nproc=2)
    mp8 = [j for j in jobs if j["setting"] == "mp8"]
    profiled = [j for j in jobs if j["setting"] == "profiled"]
    assert len(mp8) == 3 and len(profiled) == 1
    assert mp8[0]["extra_args"] == "--sample-seed 1 --micropolygon-pixels 8"
    assert mp8[0]["job_id"].endswith("_mp8") and mp8[0]["cache_profile"] is None
    assert (profiled[0]["width"], profiled[0]["height"], profiled[0]["cache_profile"]) == (16, 16, "cachegrind")
    assert len({(j["job_id"], j["repetition"]) for j in jobs}) == len(jobs)


def test_a_setting_may_run_on_some_variants_only():
    exp = spec.parse_experiment({
        "name": "v", "description": "d", "feeds": "f",
        "presets": {"quick": {"scenes": ["forest"], "variants": ["full", "embree"], "threads": [1], "repetitions": 2,
                              "settings": [{"label": "both"},
                                           {"label": "razor", "variants": ["full"], "repetitions": 1}]}}})
    jobs = spec.expand(exp, "quick", nproc=2)
    assert sorted((j["setting"], j["variant"], j["repetition"]) for j in jobs) == sorted(
        [("both", v, r) for v in ("full", "embree") for r in (0, 1)] + [("razor", "full", 0)])
    with pytest.raises(ValueError, match="does not run"):
        spec.parse_experiment({"name": "v", "description": "", "feeds": "", "presets": {"quick": {
            "scenes": ["forest"], "settings": [{"label": "a", "variants": ["embree"]}]}}})


def test_unknown_experiment_keys_are_errors():
    with pytest.raises(ValueError, match="unknown keys"):
        spec.parse_experiment({"name": "x", "description": "", "feeds": "", "speedup_modle": True,
                               "presets": {"quick": {"scenes": ["a"]}}})


@pytest.mark.parametrize("bad, message", [
    ({"args": "x"}, "label"),
    ({"label": "a", "variants": []}, "at least one"),
    ({"label": "a b"}, "without"),
    ({"label": "a", "cache_profile": "vtune"}, "cache_profile"),
    ({"label": "a", "colour": 1}, "unknown keys"),
    ({"label": "a", "repetitions": 0}, "at least 1"),
])
def test_bad_settings_are_refused_with_a_reason(bad, message):
    with pytest.raises(ValueError, match=message):
        spec.parse_setting(bad)


def test_paper_size_names_the_paper_scale_scene():
    exp = spec.parse_experiment({
        "name": "scale", "description": "", "feeds": "",
        "presets": {"quick": {"scenes": [{"name": "forest", "size": "paper"},
                                         {"name": "courtyard", "size": "paper", "seed": 2}]},
                    "full": {"scenes": ["courtyard"]}}})
    scenes = exp.preset("quick").scenes
    assert [(s.name, s.size, s.seed) for s in scenes] == [("forest", 48, None), ("courtyard", 64, 2)]
    with pytest.raises(ValueError, match="no paper size"):
        spec.parse_experiment({"name": "bad", "description": "", "feeds": "",
                               "presets": {"quick": {"scenes": [{"name": "cornell", "size": "paper"}]},
                                           "full": {"scenes": ["courtyard"]}}})
