"""Experiment declarations (experiments/<name>.py) and their expansion into jobs.

An experiment file declares data only: a dict named EXPERIMENT with a name, a description, the
paper figure or table it feeds, whether it measures time, and presets ("quick", "full"), each a
cross product of scenes, frames, variants, qualities, threads, resolutions, spp and
repetitions. What the presets share is written once, in "base"; each preset gives only what it
changes (see preset_dicts for the merge). Keeping the declaration as plain data lets anyone add
an experiment by dropping one file, and lets the tests check every experiment without running
anything.
"""

from __future__ import annotations

import importlib.util
import itertools
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parents[2]
EXPERIMENTS_DIR = REPO_ROOT / "experiments"

# Thread tokens, resolved on the machine that expands the jobs (so a bigger machine measures more).
THREADS_ALL = "all"  # one thread count: every usable core
THREADS_SCALING = "scaling"  # 1, 2, 4, ... and the number of usable cores itself

PRESET_NAMES = ("quick", "full")
# What each preset of all experiments together may take on an idle 2-core machine: the sum of
# the experiments' declared budgets stays within it (tests/python/test_spec.py), and
# reproduce.py sets the measured time of a run beside it.
PRESET_BUDGET_S = {"quick": 15 * 60, "full": 4 * 3600}

# The paper's scale, where a preset names a scene's size "paper": Courtyard64 (the paper's
# 605K base patches) and a Forest of the same order: forest --size 48 is 192 trees, 561,892
# base patches, and makes 7.95M micropolygons for a 1024 x 1024 balanced frame (the paper
# shades 7.9M microvertices for its Forest at high quality, section 5.5). Sizes of the other
# generators are fixed by their design (their full scene is size 1).
PAPER_SCENE_SIZES = {"courtyard": 64, "forest": 48, "shadow_wall": 1, "displacement": 1}


def _scene(entry: Any) -> "Scene":
    """One `scenes` entry: a name, or a dict of Scene fields whose size may be "paper"."""
    if not isinstance(entry, dict):
        return Scene(name=str(entry))
    if entry.get("size") == "paper":
        name = entry.get("name")
        if name not in PAPER_SCENE_SIZES:
            raise ValueError(f"scene {name!r} has no paper size (known: {sorted(PAPER_SCENE_SIZES)})")
        entry = {**entry, "size": PAPER_SCENE_SIZES[name]}
    return Scene(**entry)


@dataclass(frozen=True)
class Scene:
    """A scene: a generator name (courtyard, forest, ...) or a scene JSON path, with its knobs."""

    name: str
    size: int | None = None
    seed: int | None = None

    @property
    def label(self) -> str:
        """A short, file-name-safe label: why: job ids and image names are built from it. A
        scene file named scene.json takes its folder's name (scenes/cornell/scene.json: cornell),
        else two such files in one preset would share their job ids and overwrite their images."""
        path = Path(self.name)
        base = (path.parent.name if path.stem == "scene" and path.parent.name else path.stem) \
            if self.name.endswith(".json") else self.name
        parts = [base]
        if self.size is not None:
            parts.append(f"s{self.size}")
        if self.seed is not None:
            parts.append(f"seed{self.seed}")
        return "-".join(parts)


@dataclass(frozen=True)
class Setting:
    """One point of a preset's `settings` axis: renderer arguments under a label, optionally
    run under a cache profiler, optionally overriding job fields (e.g. a smaller frame for the
    profiler). Why an axis of its own: sweeps over knobs that are no axis of the job (the
    micropolygon size, say) stay one experiment, and the label names each point in the CSV."""

    label: str
    args: str = ""
    cache_profile: str | None = None  # None, "cachegrind", "perf" or "auto" (perf where counters work)
    overrides: tuple[tuple[str, Any], ...] = ()
    repetitions: int | None = None  # at most this many repetitions (a profiled run needs one)
    # Only these of the preset's variants run it (None: all). Why: a setting may not fit every
    # renderer, e.g. a converged reference at 0.5-pixel micropolygons, which the pre-tessellating
    # Embree tracer would need tens of GB for and Razor's lazy engine builds only where rays go.
    variants: tuple[str, ...] | None = None


SETTING_OVERRIDABLE = ("width", "height", "spp", "quality", "frames")
CACHE_PROFILES = (None, "cachegrind", "perf", "auto")


def parse_setting(data: Any) -> Setting:
    """A setting from {"label", "args", "cache_profile", and overrides of job fields}."""
    if isinstance(data, Setting):
        return data
    if not isinstance(data, dict) or "label" not in data:
        raise ValueError(f"a setting is a dict with a 'label' (and 'args', 'cache_profile', overrides), got {data!r}")
    known = {"label", "args", "cache_profile", "repetitions", "variants", *SETTING_OVERRIDABLE}
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"setting {data['label']!r}: unknown keys {sorted(unknown)} (known: {sorted(known)})")
    profile = data.get("cache_profile")
    if profile not in CACHE_PROFILES:
        raise ValueError(f"setting {data['label']!r}: cache_profile {profile!r} is not one of {CACHE_PROFILES}")
    label = str(data["label"])
    if not label or any(c in label for c in "/: "):
        raise ValueError(f"setting label {label!r} must be non-empty, without '/', ':' or spaces")
    overrides = tuple((k, data[k]) for k in SETTING_OVERRIDABLE if k in data)
    repetitions = data.get("repetitions")
    if repetitions is not None and int(repetitions) < 1:
        raise ValueError(f"setting {label!r}: repetitions must be at least 1")
    variants = data.get("variants")
    if variants is not None:
        variants = tuple(str(v) for v in _as_tuple(variants))
        if not variants:
            raise ValueError(f"setting {label!r}: variants, when given, must name at least one")
    return Setting(label=label, args=str(data.get("args", "")), cache_profile=profile, overrides=overrides,
                   repetitions=None if repetitions is None else int(repetitions), variants=variants)


@dataclass(frozen=True)
class Preset:
    """One preset of an experiment: the axes whose cross product gives the jobs."""

    scenes: tuple[Scene, ...]
    frames: tuple[int | str, ...] = (0,)
    variants: tuple[str, ...] = ("full",)
    qualities: tuple[str, ...] = ("balanced",)
    threads: tuple[int, ...] | str = THREADS_ALL
    resolutions: tuple[tuple[int, int], ...] = ((512, 512),)
    spp: tuple[int | None, ...] = (None,)
    repetitions: int = 1
    extra_args: tuple[str, ...] = ()
    timeout_s: float | None = None
    budget_s: float | None = None  # design budget for the preset's wall time, seconds
    settings: tuple[Setting | None, ...] = (None,)  # the settings axis (None: no extra setting)


@dataclass(frozen=True)
class Experiment:
    """An experiment as declared in its file, validated."""

    name: str
    description: str
    feeds: str
    timing: bool
    presets: dict[str, Preset] = field(default_factory=dict)
    path: Path | None = None
    # Image error against a reference (accuracy experiments): {"setting": label} and optionally
    # {"variant": name}: each image is compared with the image of the reference setting (and
    # variant) of the same scene, frame and resolution; see razorlab/accuracy.py.
    reference: dict[str, str] | None = None
    # Parallel speedup model (razorlab/analysis.py, speedup_model): when True, every row of the
    # CSV gains its configuration's model_* columns (serial fraction, fitted overhead, projected
    # speedups), so that the CSV itself carries the model, labelled as one.
    speedup_model: bool = False

    def preset(self, name: str) -> Preset:
        """The named preset, with a message naming the ones that exist when it is absent."""
        if name not in self.presets:
            raise KeyError(f"experiment {self.name!r} has no preset {name!r} "
                           f"(it has {sorted(self.presets)})")
        return self.presets[name]


def usable_cores() -> int:
    """Cores this process may run on: why: in a container os.cpu_count() may count the host's."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def scaling_threads(nproc: int) -> list[int]:
    """1, 2, 4, ... below nproc, then nproc itself (so 6 cores give 1, 2, 4, 6)."""
    if nproc < 1:
        raise ValueError(f"nproc must be at least 1, got {nproc}")
    counts = []
    t = 1
    while t < nproc:
        counts.append(t)
        t *= 2
    counts.append(nproc)
    return counts


def resolve_threads(threads: tuple[int, ...] | str, nproc: int) -> list[int]:
    """Turn a preset's threads entry (a list or a token) into thread counts for this machine."""
    if threads == THREADS_ALL:
        return [nproc]
    if threads == THREADS_SCALING:
        return scaling_threads(nproc)
    if isinstance(threads, str):
        raise ValueError(f"unknown threads token {threads!r} "
                         f"(use a list, {THREADS_ALL!r} or {THREADS_SCALING!r})")
    return [int(t) for t in threads]


def _as_tuple(value: Any) -> tuple:
    """A scalar or a list as a tuple: why: declarations may write `frames: 0` or `[0, 1]`."""
    if isinstance(value, (list, tuple)):
        return tuple(value)
    return (value,)


def _check_preset_keys(data: Any, where: str) -> None:
    """Refuse a preset part that is no dict or has keys no preset knows: why: a misspelt key
    ("thread") would otherwise be dropped silently and the axis left at its default."""
    if not isinstance(data, dict):
        raise ValueError(f"{where} must be a dict of preset keys, got {data!r}")
    known = set(Preset.__dataclass_fields__)
    unknown = set(data) - known
    if unknown:
        raise ValueError(f"unknown preset keys {sorted(unknown)} in {where} (known: {sorted(known)})")


def preset_dicts(data: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """Each preset of an EXPERIMENT dict as one dict: its overrides merged over "base".

    The merge is shallow, key by key ({**base, **overrides}): a key the preset names replaces the
    base's value whole (a preset's scenes or settings list is not merged item by item with the
    base's), and a key it leaves out is the base's. "base" is optional (without it each preset is
    written out whole, as before). Why base plus overrides: what quick and full share is said
    once, so a change to it cannot reach one preset and miss the other, and what makes full
    paper-sized stands out. Keys of the base and of each preset are checked apart, so an error
    names the part that holds the stray key.
    """
    base = data.get("base", {})
    _check_preset_keys(base, "base")
    presets = data["presets"]
    if not isinstance(presets, dict):
        raise ValueError(f"presets must be a dict of preset name -> overrides, got {presets!r}")
    merged = {}
    for name, overrides in presets.items():
        _check_preset_keys(overrides, f"preset {name!r}")
        merged[name] = {**base, **overrides}
    return merged


def parse_preset(data: dict[str, Any]) -> Preset:
    """Validate one preset dict (base and overrides already merged) into a Preset."""
    _check_preset_keys(data, "the preset")
    if "scenes" not in data or not data["scenes"]:
        raise ValueError("a preset needs at least one scene")
    scenes = tuple(_scene(s) for s in _as_tuple(data["scenes"]))
    threads = data.get("threads", THREADS_ALL)
    if not isinstance(threads, str):
        threads = tuple(int(t) for t in _as_tuple(threads))
    resolutions = tuple((int(r[0]), int(r[1])) for r in data.get("resolutions", [(512, 512)]))
    repetitions = int(data.get("repetitions", 1))
    if repetitions < 1:
        raise ValueError("repetitions must be at least 1")
    return Preset(
        scenes=scenes,
        frames=_as_tuple(data.get("frames", 0)),
        variants=tuple(str(v) for v in _as_tuple(data.get("variants", "full"))),
        qualities=tuple(str(q) for q in _as_tuple(data.get("qualities", "balanced"))),
        threads=threads,
        resolutions=resolutions,
        spp=_as_tuple(data.get("spp", None)),
        repetitions=repetitions,
        extra_args=tuple(str(a) for a in data.get("extra_args", ())),
        timeout_s=data.get("timeout_s"),
        budget_s=data.get("budget_s"),
        settings=tuple(parse_setting(x) for x in data["settings"]) if data.get("settings") else (None,),
    )


def _check_setting_variants(preset: Preset, where: str) -> None:
    """A setting's variants must be among the preset's: why: a typo would silently drop it."""
    for setting in preset.settings:
        stray = set(setting.variants or ()) - set(preset.variants) if setting else set()
        if stray:
            raise ValueError(f"{where}: setting {setting.label!r} names variants {sorted(stray)} "
                             "the preset does not run")


EXPERIMENT_KEYS = {"name", "description", "feeds", "timing", "base", "presets", "reference", "speedup_model"}


def parse_experiment(data: dict[str, Any], path: Path | None = None) -> Experiment:
    """Validate an EXPERIMENT dict into an Experiment (errors name the file)."""
    where = f" in {path}" if path else ""
    for key in ("name", "description", "feeds", "presets"):
        if key not in data:
            raise ValueError(f"experiment{where} lacks {key!r}")
    try:
        presets = {name: parse_preset(p) for name, p in preset_dicts(data).items()}
    except (TypeError, ValueError) as err:
        raise ValueError(f"experiment {data['name']!r}{where}: {err}") from err
    reference = data.get("reference")
    if reference is not None and (not isinstance(reference, dict) or "setting" not in reference
                                  or set(reference) - {"setting", "variant"}):
        raise ValueError(f"experiment {data['name']!r}{where}: reference must be "
                         f"{{'setting': label[, 'variant': name]}}, got {reference!r}")
    unknown = set(data) - EXPERIMENT_KEYS
    if unknown:
        raise ValueError(f"experiment {data['name']!r}{where}: unknown keys {sorted(unknown)} "
                         f"(known: {sorted(EXPERIMENT_KEYS)})")
    for name, preset in presets.items():
        _check_setting_variants(preset, f"experiment {data['name']!r}{where}, preset {name!r}")
    return Experiment(name=data["name"], description=data["description"], feeds=data["feeds"],
                      timing=bool(data.get("timing", False)), presets=presets, path=path,
                      reference=reference, speedup_model=bool(data.get("speedup_model", False)))


def load_experiment_file(path: Path) -> Experiment:
    """Import an experiment file by path and read its EXPERIMENT dict."""
    spec = importlib.util.spec_from_file_location(f"razor_experiment_{path.stem}", path)
    if spec is None or spec.loader is None:
        raise ImportError(f"cannot import {path}")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    if not hasattr(module, "EXPERIMENT"):
        raise ValueError(f"{path} defines no EXPERIMENT dict")
    exp = parse_experiment(module.EXPERIMENT, path)
    if exp.name != path.stem:
        raise ValueError(f"{path}: experiment name {exp.name!r} must match the file name")
    return exp


def discover(experiments_dir: Path = EXPERIMENTS_DIR) -> dict[str, Experiment]:
    """Every experiment file in the folder (files starting with '_' are helpers, skipped)."""
    found = {}
    for path in sorted(Path(experiments_dir).glob("*.py")):
        if path.name.startswith("_"):
            continue
        exp = load_experiment_file(path)
        found[exp.name] = exp
    return found


def load(name: str, experiments_dir: Path = EXPERIMENTS_DIR) -> Experiment:
    """One experiment by name, with the list of known ones when the name is wrong."""
    path = Path(experiments_dir) / f"{name}.py"
    if not path.exists():
        known = ", ".join(sorted(discover(experiments_dir))) or "none"
        raise KeyError(f"no experiment {name!r} in {experiments_dir} (known: {known})")
    return load_experiment_file(path)


def frames_arg(frames: int | str) -> list[str]:
    """Renderer arguments for a frame spec: an int K is --frame K, a string 'A:B' is --frames."""
    if isinstance(frames, str) and ":" in frames:
        return ["--frames", frames]
    return ["--frame", str(int(frames))]


def job_id(scene: Scene, frames: int | str, variant: str, quality: str, threads: int,
           resolution: tuple[int, int], spp: int | None, setting: str | None = None) -> str:
    """A readable, unique, file-name-safe id for one configuration (repetitions share it)."""
    w, h = resolution
    parts = [scene.label, f"f{str(frames).replace(':', '-')}", variant, quality, f"t{threads}",
             f"{w}x{h}"]
    if spp is not None:
        parts.append(f"spp{spp}")
    if setting is not None:
        parts.append(setting)
    return "_".join(parts)


def expand(exp: Experiment, preset_name: str, nproc: int | None = None) -> list[dict[str, Any]]:
    """The jobs of one preset: the full cross product, repetitions as the outer loop.

    Repetitions are outermost so that a drift of the machine (heat, a neighbour's load) is
    spread over every setting instead of biasing the settings that happen to run last.
    A job is a plain dict so that it pickles to a Dask worker and lands in the CSV as is.
    """
    preset = exp.preset(preset_name)
    nproc = usable_cores() if nproc is None else nproc
    threads = resolve_threads(preset.threads, nproc)
    configs = list(itertools.product(preset.scenes, preset.frames, preset.variants,
                                     preset.qualities, threads, preset.resolutions, preset.spp,
                                     preset.settings))
    jobs = []
    for rep in range(preset.repetitions):
        for scene, frames, variant, quality, t, res, spp, setting in configs:
            fields = {"width": res[0], "height": res[1], "spp": spp, "quality": quality, "frames": str(frames)}
            if setting and setting.repetitions is not None and rep >= setting.repetitions:
                continue  # e.g. a profiled setting: one repetition is enough
            if setting and setting.variants is not None and variant not in setting.variants:
                continue  # a setting this renderer cannot run
            fields.update(dict(setting.overrides) if setting else {})
            args = " ".join(a for a in (" ".join(preset.extra_args), setting.args if setting else "") if a)
            jobs.append({
                "experiment": exp.name,
                "preset": preset_name,
                "job_index": len(jobs),
                "job_id": job_id(scene, fields["frames"], variant, fields["quality"], t,
                                 (int(fields["width"]), int(fields["height"])), fields["spp"],
                                 setting.label if setting else None),
                "repetition": rep,
                "scene": scene.name,
                "scene_size": scene.size,
                "scene_seed": scene.seed,
                "frames": str(fields["frames"]),
                "variant": variant,
                "quality": fields["quality"],
                "threads": t,
                "width": int(fields["width"]),
                "height": int(fields["height"]),
                "spp": fields["spp"],
                "setting": setting.label if setting else None,
                "cache_profile": setting.cache_profile if setting else None,
                "extra_args": args,
                "timeout_s": preset.timeout_s,
            })
    return jobs
