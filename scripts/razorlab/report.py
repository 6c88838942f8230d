"""Write paper_figures/REPORT.md from the result CSVs: figures, our numbers, the paper's.

Every sentence of a conclusion comes from a Comparison computed from the CSV, so the report
changes when the numbers change; nothing in it is written by hand.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import math
import subprocess
import tempfile
from pathlib import Path

import pandas as pd

from . import analysis, paper, spec
from .execute import error_line
from .figures import plot_module, results_csvs

HEADER = "# Razor: our measurements beside the paper's"


def _cell(value: object) -> str:
    """A table cell: integers plainly, other numbers to 3 significant digits, NaN as blank."""
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if isinstance(value, (bool,)):
        return str(value)
    if isinstance(value, (int,)) or (isinstance(value, float) and value.is_integer()
                                     and abs(value) < 1e15):
        return f"{int(value):,}" if abs(value) >= 1e4 else str(int(value))
    if isinstance(value, float):
        return f"{value:.3g}"
    return str(value).replace("|", "\\|")


def markdown_table(df: pd.DataFrame) -> str:
    """A DataFrame as a GitHub markdown table (no extra dependency such as tabulate)."""
    if df.empty:
        return "_(no rows)_"
    head = "| " + " | ".join(str(c) for c in df.columns) + " |"
    rule = "|" + "|".join("---" for _ in df.columns) + "|"
    body = ["| " + " | ".join(_cell(v) for v in row) + " |"
            for row in df.itertuples(index=False)]
    return "\n".join([head, rule, *body])


def comparisons_table(comparisons: list[paper.Comparison]) -> str:
    """Quantity, paper, ours and where it was measured, ratio, verdict and whether the
    conditions were alike."""
    rows = [{"quantity": c.quantity, "paper": c.paper_text(), "ours": paper.fmt(c.ours, c.unit),
             "ours measured at": c.scale or "?", "ratio (ours/paper)": c.ratio_text(),
             "verdict": c.verdict_text(), "like for like": "yes" if c.like_for_like else "no"}
            for c in comparisons]
    return markdown_table(pd.DataFrame(rows))


def with_scale(comparisons: list[paper.Comparison], df: pd.DataFrame) -> list[paper.Comparison]:
    """Every comparison with the scale it was measured at: its own where its experiment knows
    the rows it came from, else the whole CSV's (why: a reader must see 'courtyard size 4,
    256x256, quick' beside a paper number measured at Courtyard64, 1024x1024)."""
    whole = analysis.scale_text(analysis.ok_rows(df))
    return [c if c.scale else dataclasses.replace(c, scale=whole) for c in comparisons]


def busy_machine(df: pd.DataFrame) -> list[str]:
    """A warning when other processes loaded the machine during the jobs: why: a speedup
    measured beside a compile is not the renderer's."""
    load = analysis.other_load(df)
    if load is None or load[0] < analysis.BUSY_CORES:
        return []
    return [f"**The machine was busy**: other processes used a median {load[0]:.2f} cores (at most "
            f"{load[1]:.2f}) while the jobs ran; every timing here, and a speedup most of all, is "
            "disturbed. Rerun on a quiet machine before quoting them."]


def run_facts(df: pd.DataFrame) -> list[str]:
    """Preset, job counts, time spent and the machine, as bullet lines."""
    m = analysis.machine_summary(df)
    status = df["status"] if "status" in df else pd.Series(["ok"] * len(df))
    jobs = df.drop_duplicates(["job_index"]) if "job_index" in df else df
    failed = int((jobs["status"] != "ok").sum()) if "status" in jobs else 0
    wall = df.drop_duplicates(["job_index"])["wall_s"].sum() if "wall_s" in df else math.nan
    dirty = " (with uncommitted changes)" if m["git_dirty"] is True else ""
    lines = [
        f"Preset `{m['preset']}`: {len(jobs) - failed}/{len(jobs)} jobs ok, "
        f"{int((status == 'ok').sum())} frame rows; renderer wall time "
        f"{_cell(wall) + ' s' if _cell(wall) else 'n/a'}.",
        f"Machine: {m['cpu']}, {m['cores']} usable cores ({m['logical_cores']} logical); "
        f"commit `{m['git_commit']}`{dirty}; run {m['run_date']}.",
    ]
    if m["cores"] is not None and m["cores"] < paper.PAPER_CORES:
        lines.append(f"**Fewer cores than the paper**: {m['cores']} here against "
                     f"{paper.PAPER_CORES} ({paper.PAPER_MACHINE}); multi-core numbers are "
                     "compared per core or at equal thread counts, and marked indicative "
                     "otherwise.")
    return lines + busy_machine(df)


def failures(df: pd.DataFrame) -> list[str]:
    """One bullet per failed job with its last error line."""
    if "status" not in df:
        return []
    bad = df[df["status"] != "ok"]
    return [f"`{r['job_id']}` rep {r['repetition']}: {error_line(r.get('error'))}"
            for _, r in bad.iterrows()]


def experiment_section(name: str, csv: Path, figures_dir: Path,
                       experiments: dict[str, spec.Experiment]) -> str:
    """The report section of one experiment."""
    df = analysis.load(csv)
    module = plot_module(name)
    exp = experiments.get(name)
    parts = [f"## {name}", ""]
    if exp:
        parts += [exp.description, "", f"Feeds: {exp.feeds}.", ""]
    parts += [f"- {line}" for line in run_facts(df)] + [""]
    figure = figures_dir / f"{name}.png"
    if figure.exists():
        parts += [f"![{name}]({figure.name})", ""]
    ok = analysis.ok_rows(df)
    if not ok.empty:
        parts += ["### Our numbers (medians over repetitions)", "",
                  markdown_table(module.table(df)), ""]
        comps = comparisons_of(name, df)
        parts += ["### Against the paper", ""]
        if comps:
            parts += [comparisons_table(comps), ""] + [f"- {c.sentence()}" for c in comps]
        else:
            parts.append("The paper gives no number that this run can be set beside.")
        notes = getattr(module, "notes", None)
        for line in (notes(df) if notes else []):
            parts.append(f"- {line}")
        parts.append("")
    fails = failures(df)
    if fails:
        parts += [f"### Failed jobs ({len(fails)})", ""] + [f"- {f}" for f in fails] + [""]
    return "\n".join(parts)


def comparisons_of(name: str, df: pd.DataFrame) -> list[paper.Comparison]:
    """Experiment `name`'s comparisons from its rows, each with the scale it was measured at."""
    return with_scale(plot_module(name).compare(df), df)


def experiment_comparisons(csv: Path) -> list[paper.Comparison]:
    """The comparisons of one experiment's CSV (none without an ok row)."""
    df = analysis.load(csv)
    return comparisons_of(csv.stem, df) if not analysis.ok_rows(df).empty else []


def paper_scale_beside(results_dir: Path) -> Path | None:
    """Where the full preset's results sit beside a results folder (<results>/full, as
    `make reproduce-figures FULL=1` writes them), if they are there."""
    full = Path(results_dir) / "full"
    return full if full.is_dir() and results_csvs(full) else None


def _shown(path: Path) -> str:
    """A folder as the report names it: relative to the repository where it lies inside."""
    try:
        return str(Path(path).resolve().relative_to(spec.REPO_ROOT.resolve()))
    except ValueError:
        return str(path)


def side_by_side_section(results_dir: Path, beside_dir: Path) -> str:
    """Every verdict of this report beside the same quantity's in another preset's results
    (quick beside paper scale), matched by quantity, one table per experiment: why: a reader
    sees at once which conclusions hold at the paper's scale and which only on toy scenes."""
    here, there = results_csvs(results_dir), results_csvs(beside_dir)
    mine_name, their_name = _shown(results_dir), _shown(beside_dir)
    parts = [f"## Beside `{their_name}`", "",
             f"Each verdict of `{mine_name}` next to the same quantity's in `{their_name}` "
             f"(that preset's own report: its REPORT.md). A quantity measured on one side only "
             "keeps the other side blank: its name carries a scale that differs between presets.", ""]
    for name in sorted(set(here) | set(there)):
        mine = experiment_comparisons(here[name]) if name in here else []
        theirs = experiment_comparisons(there[name]) if name in there else []
        if not mine and not theirs:
            continue
        by_quantity: dict[str, dict[str, paper.Comparison]] = {}
        for side, comps in (("here", mine), ("there", theirs)):
            for c in comps:
                by_quantity.setdefault(c.quantity, {})[side] = c
        rows = []
        for quantity, sides in by_quantity.items():
            row = {"quantity": quantity, "paper": next(iter(sides.values())).paper_text()}
            for side, label in (("here", mine_name), ("there", their_name)):
                c = sides.get(side)
                row[f"{label}: ours"] = paper.fmt(c.ours, c.unit) if c else ""
                row[f"{label}: at"] = (c.scale or "?") if c else ""
                row[f"{label}: verdict"] = c.verdict_text() if c else ""
            rows.append(row)
        parts += [f"### {name}", "", markdown_table(pd.DataFrame(rows)), ""]
    return "\n".join(parts)


@dataclasses.dataclass
class EarlierRun:
    """One earlier version of an experiment's CSV, as git holds it."""
    label: str                      # the engine commit its rows name, and their date
    comparisons: list[paper.Comparison]
    problem: str = ""               # why this report's code could not read it, if it could not


def _git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True,
                          check=True, timeout=60).stdout


def _run_label(df: pd.DataFrame, results_commit: str) -> str:
    """A run named by what produced it: its rows' engine commit (and dirtiness), date and CPU."""
    commit = results_commit[:7]
    if "git_commit" in df and df["git_commit"].notna().any():
        commit = str(df["git_commit"].dropna().mode().iloc[0])[:7]
        if "git_dirty" in df and df["git_dirty"].astype(str).str.lower().eq("true").any():
            commit += "+dirty"
    facts = []
    if "run_date" in df and df["run_date"].notna().any():
        facts.append(str(df["run_date"].dropna().max())[:10])
    if "host_cpu" in df and df["host_cpu"].notna().any():  # runs on other machines differ by it
        facts.append(", ".join(sorted(str(c) for c in df["host_cpu"].dropna().unique())))
    return f"{commit} ({'; '.join(facts)})" if facts else commit


def earlier_runs(csv: Path, runs: int) -> tuple[list[EarlierRun], str]:
    """Up to `runs` earlier versions of `csv` that git holds (newest first, each different from
    the file as it is now), with their comparisons; or none and why. Why git: every committed
    run of the harness is already a version of its CSV there, so no second record is kept."""
    csv = Path(csv).resolve()
    try:
        top = Path(_git(csv.parent, "rev-parse", "--show-toplevel").strip())
        rel = csv.relative_to(top).as_posix()
        log = _git(top, "log", "--format=%H", "--", rel).split()
        now = _git(top, "hash-object", str(csv)).strip()
    except (OSError, subprocess.SubprocessError, ValueError) as err:
        return [], f"its folder is not in a git repository ({type(err).__name__})"
    if not log:
        return [], f"git holds no committed version of `{rel}`"
    found: list[EarlierRun] = []
    seen = {now}
    with tempfile.TemporaryDirectory() as tmp:
        for commit in log:
            if len(found) == runs:
                break
            blob = _git(top, "rev-parse", f"{commit}:{rel}").strip()
            if blob in seen:
                continue
            seen.add(blob)
            old = Path(tmp) / commit / csv.name
            old.parent.mkdir()
            old.write_bytes(subprocess.run(["git", "-C", str(top), "cat-file", "blob", blob],
                                           capture_output=True, check=True, timeout=60).stdout)
            df = pd.read_csv(old, low_memory=False)
            try:
                found.append(EarlierRun(_run_label(df, commit), experiment_comparisons(old)))
            except Exception as err:  # noqa: BLE001 - an old schema this code no longer reads
                found.append(EarlierRun(_run_label(df, commit), [],
                                        f"{type(err).__name__}: {err}"))
    return found, "" if found else "no committed version differs from the file as it is"


def _with_verdict(c: paper.Comparison) -> str:
    return f"{paper.fmt(c.ours, c.unit)} ({c.verdict_text()})"


def history_section(results_dir: Path, runs: int = 3, names: list[str] | None = None) -> str:
    """Each verdict of this report beside the same quantity in the last `runs` committed runs
    of the same preset (earlier_runs): why: a reader sees which numbers moved with the code
    and which are steady, and a regression shows as a verdict that changed."""
    parts = ["## Beside earlier runs", "",
             f"Each quantity as this report measures it, then as the last {runs} committed versions "
             "of the same CSV measured it (newest first; each run named by the engine commit its rows "
             "record, the date and the CPU: runs on other machines are not a regression). A blank cell: that run did not measure that quantity at that scale.",
             ""]
    for name, csv in results_csvs(results_dir).items():
        if names and name not in names:
            continue
        mine = experiment_comparisons(csv)
        if not mine:
            continue
        earlier, why = earlier_runs(csv, runs)
        parts += [f"### {name}", ""]
        if not earlier:
            parts += [f"No earlier run: {why}.", ""]
            continue
        now_label = f"now: {_run_label(analysis.load(csv), 'working')}"
        labels = [now_label] + [f"{r.label}" for r in earlier]
        # Two runs of the same engine commit keep apart by position.
        labels = [f"{lab} [{i}]" if labels.count(lab) > 1 else lab for i, lab in enumerate(labels)]
        rows = []
        for c in mine:
            row = {"quantity": c.quantity, "paper": c.paper_text(), labels[0]: _with_verdict(c)}
            for label, run in zip(labels[1:], earlier):
                match = [o for o in run.comparisons if o.quantity == c.quantity]
                # An old run's image errors need its images, which git does not keep: blank.
                known = match and not (isinstance(match[0].ours, float) and math.isnan(match[0].ours))
                row[label] = _with_verdict(match[0]) if known else ""
            rows.append(row)
        parts += [markdown_table(pd.DataFrame(rows)), ""]
        parts += [f"The run {label} could not be read by this report's code: {r.problem}." for label, r
                  in zip(labels[1:], earlier) if r.problem]
        parts += [""] if any(r.problem for r in earlier) else []
    return "\n".join(parts)


def build_report(results_dir: Path, figures_dir: Path, names: list[str] | None = None,
                 experiments_dir: Path = spec.EXPERIMENTS_DIR, beside: Path | None = None,
                 history_runs: int = 3) -> str:
    """The whole report as markdown text; `beside`: another preset's results folder whose
    verdicts are set next to this one's (side_by_side_section); `history_runs`: how many
    earlier committed runs each verdict is set beside (history_section; 0: none)."""
    csvs = results_csvs(results_dir)
    names = names or sorted(csvs)
    try:
        experiments = spec.discover(experiments_dir)
    except (ImportError, ValueError):
        experiments = {}
    now = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
    parts = [HEADER, "",
             f"Generated by `scripts/report.py` from `{results_dir}/*.csv` on {now}; "
             "regenerate it rather than editing it.",
             f"The paper's numbers were measured on a {paper.PAPER_MACHINE}. A verdict is "
             f"'reproduce' within {paper.TOLERANCE:.0%} of a paper value (or inside a paper "
             "range), 'beat' or 'miss' outside it, and 'indicative' where the conditions "
             "differ. A model's projection is labelled 'projection' and a measurement that cannot "
             "be what it claims (a parallel efficiency above 1) 'noise': neither is scored. "
             "Every row names the scale ours was measured at (scene, size, resolution, preset).", ""]
    for name in names:
        if name not in csvs:
            parts += [f"## {name}", "", f"No results: `{results_dir}/{name}.csv` is missing.", ""]
            continue
        parts.append(experiment_section(name, csvs[name], figures_dir, experiments))
    if beside is not None and results_csvs(beside):
        parts.append(side_by_side_section(Path(results_dir), Path(beside)))
    if history_runs > 0:
        parts.append(history_section(Path(results_dir), history_runs, names))
    parts.append(robustness_section(Path(results_dir) / "robustness.json"))
    return "\n".join(parts).rstrip() + "\n"


ROBUSTNESS_TOTALS = [("rays", "rays tried"), ("misses", "misses"), ("double_hits", "double hits"),
                     ("nan_pixels", "NaN pixels"), ("verify_crashes", "crashes in the hard cases"),
                     ("cases", "hard cases"), ("cases_failed", "hard cases failed"),
                     ("inputs_fuzzed", "inputs fuzzed"), ("fuzz_crashes", "fuzzer crashes"),
                     ("sanitizer_tests", "tests under ASan + UBSan"), ("sanitizer_failures", "sanitizer failures")]


def robustness_section(path: Path) -> str:
    """The counts of `make robustness` (results/robustness.json), or how to get them."""
    parts = ["## Robustness", ""]
    if not path.exists():
        return "\n".join(parts + [f"No `{path.name}` in the results: run `make robustness` (hard cases, "
                                  "fuzzing, and the sanitizer run when `make test-sanitize` has run).", ""])
    import json

    data = json.loads(path.read_text())
    totals = data.get("totals", {})
    verify = data.get("verify")
    if verify is None and "sweeps" in data:
        hard = "hard cases not run for it (`razor verify all`)"
    else:
        verify = verify or {}
        engine = verify.get("engine", "an engine it does not name (a report from before issue 14: regenerate it)")
        hard = f"hard cases through engine `{engine}` ({verify.get('version', 'version unknown')})"
    parts += [f"From `{path.name}` at commit `{data.get('commit', 'unknown')}`, {hard}; details: ROBUSTNESS.md.", "",
              "| what | count |", "|---|---:|"]
    parts += [f"| {label} | {totals[key]:,} |" for key, label in ROBUSTNESS_TOTALS if key in totals]
    for sweep in data.get("sweeps", []):
        corpus = bool(sweep.get("corpus"))
        label = f"engine `{sweep['engine']}`" + (" with the corpus cages" if corpus else "")
        per = sweep.get("rays_per_shape_and_placement")
        label += f", {per:,} rays per shape" if isinstance(per, int) else ""
        # Each sweep's own totals (scripts/robustness_report.py); reports from before kept them
        # in the flat totals under sweep_<engine>[_with_corpus]_<what>.
        own = sweep.get("totals")
        if own is None:
            key = f"sweep_{sweep['engine']}" + ("_with_corpus" if corpus else "")
            own = {k[len(key) + 1:]: v for k, v in totals.items() if k.startswith(key + "_")}
        for what in ("rays", "misses", "double_hits", "winding_errors", "wrong_closest", "seen_at_two_levels"):
            if what in own:
                parts.append(f"| watertightness sweep, {label}: {what.replace('_', ' ')} | {own[what]:,} |")
    return "\n".join(parts + [""])


def write_report(results_dir: Path, figures_dir: Path, names: list[str] | None = None,
                 experiments_dir: Path = spec.EXPERIMENTS_DIR, beside: Path | None = None,
                 history_runs: int = 3) -> Path:
    """Write REPORT.md into the figures folder and return its path."""
    figures_dir.mkdir(parents=True, exist_ok=True)
    path = figures_dir / "REPORT.md"
    path.write_text(build_report(results_dir, figures_dir, names, experiments_dir, beside, history_runs))
    return path
