#!/usr/bin/env python3
"""The robustness report (issue 7): run the fuzzers, and merge their counts with those of
`razor verify all` (and of the sanitizer test run, when there is one) into
results/robustness.json and paper_figures/ROBUSTNESS.md. Standard library only.

  scripts/robustness_report.py fuzz --build-dir build-fuzz --seconds 60 --out results/fuzz.json
  scripts/robustness_report.py report --verify results/verify.json --fuzz results/fuzz.json \\
      [--sanitize build-asan/sanitize.xml] --json results/robustness.json --md paper_figures/ROBUSTNESS.md

`fuzz` exits 1 when a target crashed, leaked, hung or ran out of memory (libFuzzer saves the
reproducer under fuzz/crashes/). `report` writes what it is given and exits 0; every number in
the Markdown comes from the JSON it writes beside it.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
import subprocess
import sys
import time
import xml.etree.ElementTree as ElementTree
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
TARGETS = {
    # target: (seed corpus, dictionary)
    "obj_reader": ("fuzz/corpus/obj", "fuzz/obj.dict"),
    "scene_file": ("fuzz/corpus/scene", "fuzz/scene.dict"),
}
STATUS_LINE = re.compile(r"^#(\d+)\s+(INITED|NEW|REDUCE|pulse|DONE|RELOAD)\s+cov: (\d+) ft: (\d+) corp: (\d+)/")
STAT_LINE = re.compile(r"^stat::(\w+):\s+(\d+)")


def parse_fuzz_log(text: str) -> dict:
    """Counts of one libFuzzer run from its output."""
    result = {"execs": 0, "coverage_edges": 0, "features": 0, "corpus_units": 0, "initial_coverage_edges": 0,
              "new_units": 0, "peak_rss_mb": 0, "execs_per_second": 0}
    for line in text.splitlines():
        m = STATUS_LINE.match(line)
        if m:
            result["execs"] = max(result["execs"], int(m.group(1)))
            result["coverage_edges"] = int(m.group(3))
            result["features"] = int(m.group(4))
            result["corpus_units"] = int(m.group(5))
            if m.group(2) == "INITED":
                result["initial_coverage_edges"] = int(m.group(3))
        s = STAT_LINE.match(line)
        if s:
            key = {"number_of_executed_units": "execs", "new_units_added": "new_units", "peak_rss_mb": "peak_rss_mb",
                   "average_exec_per_sec": "execs_per_second"}.get(s.group(1))
            if key:
                result[key] = int(s.group(2))
    findings = [line for line in text.splitlines()
                if line.startswith("==") and ("ERROR" in line or "WARNING" in line)
                or "deadly signal" in line or "Test unit written to" in line
                or "runtime error:" in line or "ALARM: working on the last Unit for" in line
                or "out-of-memory" in line or "uncaught exception" in line.lower()]
    result["findings"] = findings[:20]
    return result


def run_fuzzers(args: argparse.Namespace) -> int:
    build = Path(args.build_dir)
    crashes = REPO / "fuzz" / "crashes"
    crashes.mkdir(parents=True, exist_ok=True)
    out = {"seconds_per_target": args.seconds, "targets": {}}
    failed = False
    for target, (seeds, dictionary) in TARGETS.items():
        binary = build / "fuzz" / f"fuzz_{target}"
        if not binary.exists():
            print(f"robustness: {binary} is missing (build it with `make fuzz`)", file=sys.stderr)
            return 2
        corpus = build / f"corpus-{target}"
        corpus.mkdir(parents=True, exist_ok=True)
        for seed in (REPO / seeds).iterdir():
            if seed.is_file() and not (corpus / seed.name).exists():
                shutil.copy(seed, corpus / seed.name)
        command = [str(binary), str(corpus), f"-dict={REPO / dictionary}", f"-max_total_time={args.seconds}",
                   "-max_len=8192", "-timeout=10", "-rss_limit_mb=2048", "-malloc_limit_mb=2048",
                   "-print_final_stats=1", f"-artifact_prefix={crashes}/{target}-"]
        started = time.monotonic()
        proc = subprocess.run(command, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                              errors="replace", timeout=args.seconds + 600)
        log = build / f"fuzz_{target}.log"
        log.write_text(proc.stdout)
        counts = parse_fuzz_log(proc.stdout)
        counts["wall_seconds"] = round(time.monotonic() - started, 1)
        counts["exit_code"] = proc.returncode
        counts["crashes"] = 0 if proc.returncode == 0 else 1
        counts["log"] = str(log.relative_to(REPO)) if log.is_relative_to(REPO) else str(log)
        counts["reproducers"] = sorted(str(p.relative_to(REPO)) for p in crashes.glob(f"{target}-*"))
        out["targets"][target] = counts
        failed |= proc.returncode != 0
        print(f"fuzz_{target}: {counts['execs']} inputs in {counts['wall_seconds']} s, coverage {counts['coverage_edges']} "
              f"edges ({counts['initial_coverage_edges']} from the seeds), {counts['corpus_units']} corpus units, "
              f"exit {proc.returncode}" + (f"; reproducer(s): {', '.join(counts['reproducers'])}" if proc.returncode else ""))
        for line in counts["findings"]:
            print(f"    {line}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=2) + "\n")
    return 1 if failed else 0


def sanitize_counts(path: Path) -> dict | None:
    """Tests run and failed from ctest's JUnit XML of the sanitizer build."""
    if not path or not path.exists():
        return None
    root = ElementTree.parse(path).getroot()
    suites = [root] if root.tag == "testsuite" else list(root.iter("testsuite"))
    tests = failures = skipped = 0
    failed_names = []
    for suite in suites:
        for case in suite.iter("testcase"):
            tests += 1
            if case.find("failure") is not None or case.find("error") is not None:
                failures += 1
                failed_names.append(case.get("name"))
            elif case.find("skipped") is not None or case.get("status") == "notrun":
                skipped += 1
    return {"tests": tests, "failed": failures, "skipped": skipped, "failed_tests": failed_names[:50], "source": str(path)}


def git_commit() -> str:
    """The commit the numbers come from (with '+dirty' when the code has changes: the results and
    reports this run rewrites do not count)."""
    try:
        head = subprocess.run(["git", "rev-parse", "--short=12", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!results",
                                ":!paper_figures"], capture_output=True, text=True, check=True).stdout.strip()
        return head + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def merge_sweeps(inputs: list[str]) -> dict:
    """One sweep from several `razor verify sweep` JSONs of the same engine (runs of one shape at a
    time, say, each too long to repeat at every commit), each given as FILE@COMMIT: every row keeps
    the commit whose binary counted it (a sweep JSON does not know its commit)."""
    merged: dict = {"engine": None, "corpus": None, "rows": [], "versions": [], "rays_per_shape_and_placement": None,
                    "not_swept": [], "pass": True}
    for spec in inputs:
        path, sep, commit = spec.rpartition("@")
        if not sep or not path or not commit:
            raise SystemExit(f"merge: '{spec}' is not FILE@COMMIT")
        sweep = json.loads(Path(path).read_text())
        if merged["engine"] not in (None, sweep["engine"]):
            raise SystemExit(f"merge: {path} is engine '{sweep['engine']}', the others '{merged['engine']}'")
        merged["engine"] = sweep["engine"]
        corpus = sweep.get("corpus")
        if merged["rows"] and merged["corpus"] != corpus:
            raise SystemExit(f"merge: {path} swept corpus {corpus!r}, the others {merged['corpus']!r}")
        merged["corpus"] = corpus
        merged["not_swept"] += [n for n in sweep.get("not_swept", []) if n not in merged["not_swept"]]
        rays = sweep.get("rays_per_shape_and_placement")
        if merged["rays_per_shape_and_placement"] not in (None, rays):
            raise SystemExit(f"merge: {path} ran {rays} rays per shape and placement, the others "
                             f"{merged['rays_per_shape_and_placement']}")
        merged["rays_per_shape_and_placement"] = rays
        if sweep.get("version") not in merged["versions"]:
            merged["versions"].append(sweep.get("version"))
        merged["rows"] += [dict(row, commit=commit) for row in sweep["rows"]]
        merged["pass"] = merged["pass"] and bool(sweep.get("pass", True))
    merged["version"] = " / ".join(v for v in merged["versions"] if v)
    return merged


def write_merged(args: argparse.Namespace) -> int:
    merged = merge_sweeps(args.inputs)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(merged, indent=2) + "\n")
    print(f"wrote {args.out}: {len(merged['rows'])} rows")
    return 0


def write_report(args: argparse.Namespace) -> int:
    verify = json.loads(Path(args.verify).read_text()) if args.verify and Path(args.verify).exists() else None
    sweeps = [json.loads(Path(p).read_text()) for p in (args.sweep or []) if Path(p).exists()]
    fuzz = json.loads(Path(args.fuzz).read_text()) if args.fuzz and Path(args.fuzz).exists() else None
    sanitize = sanitize_counts(Path(args.sanitize)) if args.sanitize else None
    merged = {"commit": args.commit or git_commit(), "verify": verify, "sweeps": sweeps, "fuzz": fuzz, "sanitize": sanitize}
    totals = {}
    if verify:
        t = verify["totals"]
        totals.update({"rays": t["rays"], "misses": t["misses"], "double_hits": t["double_hits"],
                       "winding_errors": t["winding_errors"], "nan_pixels": t["nan_pixels"],
                       "verify_crashes": t["crashes"], "cases": t["cases"], "cases_failed": t["cases_failed"],
                       "cases_skipped": t["cases_skipped"]})
    for sw in sweeps:
        # Each sweep keeps its own totals (two sweeps of one engine at different ray counts, say).
        rows = sw["rows"]
        counted = [r[k] for r in rows if not r.get("refused") for k in ("single_rays", "packets")]
        sw["totals"] = {
            "rays": sum(c["rays"] for c in counted),
            "misses": sum(c["misses"] for c in counted),
            "double_hits": sum(c["double_hits"] for c in counted),
            "winding_errors": sum(c["winding_errors"] for c in counted),
            "wrong_closest": sum(c["wrong_closest"] + c["occluded_misses"] for c in counted),
            "seen_at_two_levels": sum(r.get("seen_at_two_levels", 0) for r in rows if not r.get("refused")),
        }
    if fuzz:
        totals["inputs_fuzzed"] = sum(v["execs"] for v in fuzz["targets"].values())
        totals["fuzz_crashes"] = sum(v["crashes"] for v in fuzz["targets"].values())
    if sanitize:
        totals["sanitizer_tests"] = sanitize["tests"]
        totals["sanitizer_failures"] = sanitize["failed"]
    merged["totals"] = totals
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(merged, indent=2) + "\n")
    Path(args.md).parent.mkdir(parents=True, exist_ok=True)
    Path(args.md).write_text(markdown(merged, Path(args.json)))
    print(f"wrote {args.json} and {args.md}")
    return 0


def markdown(m: dict, json_path: Path) -> str:
    lines = ["# Robustness report", "",
             f"Generated by `scripts/robustness_report.py report` (which `make robustness` runs) from "
             f"`{json_path.name}`, the counts made by the binaries of commit `{m.get('commit', 'unknown')}` "
             f"(every number below is in it; each table "
             "names the rays per shape it ran with). Every count comes from the binary's own engine, named with its variant "
             "beside each table.", ""]
    t = m["totals"]
    lines += ["## Totals", "", "| what | count |", "|---|---:|"]
    names = [("rays", "rays tried in the hard cases"), ("misses", "misses in the hard cases"),
             ("double_hits", "double hits in the hard cases"), ("winding_errors", "winding errors in the hard cases"),
             ("nan_pixels", "NaN pixels"), ("verify_crashes", "crashes in the hard cases"),
             ("cases", "hard cases"), ("cases_failed", "hard cases failed"), ("cases_skipped", "hard cases skipped"),
             ("inputs_fuzzed", "inputs fuzzed"), ("fuzz_crashes", "fuzz crashes"),
             ("sanitizer_tests", "tests under ASan + UBSan"), ("sanitizer_failures", "tests failed under ASan + UBSan")]
    for key, label in names:
        if key in t:
            lines.append(f"| {label} | {t[key]} |")
    # Each sweep's own totals (single rays and packets together), beside the hard cases'.
    for sw in m.get("sweeps", []):
        what = (f"sweep `{sw['engine']}`{' with corpus' if sw.get('corpus') else ''}, "
                f"{sw.get('rays_per_shape_and_placement', '?')} rays per shape and placement")
        for key, label in [("rays", "rays"), ("misses", "misses"), ("double_hits", "double hits"),
                           ("winding_errors", "winding errors"), ("wrong_closest", "wrong closest or occluded misses")]:
            if key in sw.get("totals", {}):
                lines.append(f"| {what}: {label} | {sw['totals'][key]} |")
    for sw in m.get("sweeps", []):
        corpus = f", corpus `{sw['corpus']}`" if sw.get("corpus") else ""
        per_row = any("commit" in r for r in sw["rows"])
        lines += ["", f"## Watertightness sweep: engine `{sw['engine']}`{corpus}, {sw.get('rays_per_shape_and_placement', '?')} "
                  f"rays (`razor verify sweep`)", "",
                  f"{sw.get('version', '')}; {sw.get('rays_per_shape_and_placement', '?')} rays per shape and placement "
                  "(lines from outside, rays from inside along them and from each bundle's chord), every level pair "
                  "from 0 to the finest affordable (at most 256 cells per patch side), the same rays again in packets; "
                  "far: offset 1.5e5 along (1, 1, 1); all rotated 23 degrees about (1, 2, 3). *Two levels*: rays that "
                  "met one crossing at both levels of a window overlap (the blend of one level pair just before the "
                  "boundary and the next pair's just after it), counted as one crossing; the closest hit takes the "
                  "nearer, so a render never sees both (razor/verify/engine_probe.h). *Wrong closest* counts "
                  "occluded misses too (an any-hit query that found nothing where a crossing is)."
                  + (" Each row names the commit whose binary counted it." if per_row else ""), "",
                  "| shape | scheme | placement | levels | rays | misses | double hits | winding errors | wrong closest "
                  "| packet rays | packet misses | packet double hits | packet winding | packet wrong | inside rays not placed "
                  "| two levels |" + (" commit |" if per_row else ""),
                  "|---|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|" + ("---|" if per_row else "")]
        for r in sw["rows"]:
            if r.get("refused"):
                lines.append(f"| {r['shape']} | {r['scheme']} | {r['placement']} | not verified: {r['refused']} "
                             "| | | | | | | | | | | | |" + (f" {r.get('commit', '')} |" if per_row else ""))
                continue
            single, packets = r["single_rays"], r["packets"]
            lines.append(f"| {r['shape']} | {r['scheme']} | {r['placement']} | 0..{r['max_level']} | {single['rays']} | "
                         f"{single['misses']} | {single['double_hits']} | {single['winding_errors']} | "
                         f"{single['wrong_closest'] + single['occluded_misses']} | {packets['rays']} | {packets['misses']} | "
                         f"{packets['double_hits']} | {packets['winding_errors']} | "
                         f"{packets['wrong_closest'] + packets['occluded_misses']} | {r['inside_not_placed']} | "
                         f"{r.get('seen_at_two_levels', 0)} |" + (f" {r.get('commit', '')} |" if per_row else ""))
        if sw["engine"].startswith("embree"):
            counted = [r[k] for r in sw["rows"] if not r.get("refused") for k in ("single_rays", "packets")]
            doubles = sum(c["double_hits"] for c in counted)
            wrong = sum(c["wrong_closest"] + c["occluded_misses"] for c in counted)
            if doubles:
                lines += ["", f"Embree reports both triangles of a shared edge or vertex to a filter function "
                          f"(RenderKit/embree#188, a known property of its robust mode): the {doubles} double hits here "
                          "are lines aimed exactly at micro-edges and micro-vertices. They show only when every "
                          "crossing is enumerated; its closest and any hits are judged separately "
                          f"(wrong closest or occluded misses: {wrong})."]
        if sw.get("not_swept"):
            lines += ["", "Not swept (not closed):", ""] + [f"- {n}" for n in sw["not_swept"]]
    v = m.get("verify")
    if v:
        lines += ["", "## Hard cases (`razor verify all`)", "",
                  f"{v.get('version', '')}; {v.get('rays_per_experiment', '?')} rays per experiment; corpus: "
                  f"`{v.get('corpus') or 'none'}`.", "",
                  "| case | status | rays | misses | double hits | winding errors | occluded misses | wrong closest | NaN pixels | crashes |",
                  "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
        for c in v["cases"]:
            lines.append(f"| {c['name']} | {c['status']} | {c['rays']} | {c['misses']} | {c['double_hits']} | "
                         f"{c['winding_errors']} | {c['occluded_misses']} | {c['wrong_closest']} | {c['nan_pixels']} | {c['crashes']} |")
        notes = [(c["name"], n) for c in v["cases"] for n in c.get("notes", [])]
        if notes:
            lines += ["", "Notes:", ""]
            lines += [f"- **{name}**: {note}" for name, note in notes]
        measured = []
        for c in v["cases"]:
            d = c.get("details", {})
            if c["name"] == "temporal_stability" and "lod_popping_mean_abs_change_relative_to_mean" in d:
                measured.append(f"- LOD popping (frame 1 seen with frame 0's tessellation vs its own): mean "
                                f"{d['lod_popping_mean_abs_change_relative_to_mean']:.4%} of the image mean, "
                                f"{d['lod_popping_pixels_changed_over_1pct_of_mean']} of {d['pixels']} pixels over 1%; "
                                f"bound {d['lod_popping_bound']:.0%}. Consecutive frames (motion and popping): mean "
                                f"{d['consecutive_frames_mean_abs_change_relative_to_mean']:.2%}.")
            if c["name"] == "nan_inf_rays" and "slowdown" in d:
                measured.append(f"- NaN/Inf ray batch: {d['slowdown']:.1f}x the time of as many ordinary rays "
                                f"({d['queries']} queries; Embree's bound is 2.5x).")
            if c["name"].startswith("shadow_acne") and "occlusion_rays_blocked" in d:
                measured.append(f"- {c['name']}: {d['occlusion_rays_blocked']} of {d['occlusion_rays']} occlusion rays "
                                f"blocked by the convex sphere itself, {d['self_shadowed_pixels']} self-shadowed pixels "
                                f"({d['lit_pixels']} lit).")
        if measured:
            lines += ["", "Measured:", ""] + measured
    f = m.get("fuzz")
    if f:
        lines += ["", f"## Fuzzing (libFuzzer, ASan + UBSan, {f['seconds_per_target']} s per target)", "",
                  "| target | inputs | inputs/s | coverage (edges) | from seeds | corpus units | peak RSS MB | crashes |",
                  "|---|---:|---:|---:|---:|---:|---:|---:|"]
        for name, c in f["targets"].items():
            lines.append(f"| fuzz_{name} | {c['execs']} | {c['execs_per_second']} | {c['coverage_edges']} | "
                         f"{c['initial_coverage_edges']} | {c['corpus_units']} | {c['peak_rss_mb']} | {c['crashes']} |")
        for name, c in f["targets"].items():
            for r in c.get("reproducers", []):
                lines.append(f"- fuzz_{name} reproducer: `{r}`")
            for line in c.get("findings", []):
                lines.append(f"- fuzz_{name}: `{line.strip()}`")
    s = m.get("sanitize")
    if s:
        lines += ["", "## Test suite under AddressSanitizer + UndefinedBehaviorSanitizer (`make test-sanitize`)", "",
                  f"{s['tests']} tests, {s['failed']} failed, {s['skipped']} skipped."]
        for name in s["failed_tests"]:
            lines.append(f"- failed: `{name}`")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    sub = p.add_subparsers(dest="command", required=True)
    fz = sub.add_parser("fuzz", help="run each fuzz target for a bounded time")
    fz.add_argument("--build-dir", default="build-fuzz")
    fz.add_argument("--seconds", type=int, default=60)
    fz.add_argument("--out", default="results/fuzz.json")
    rp = sub.add_parser("report", help="merge the counts into JSON and Markdown")
    rp.add_argument("--verify", default="results/verify.json")
    rp.add_argument("--sweep", action="append", help="a `razor verify sweep` JSON (repeatable: one per engine)")
    rp.add_argument("--fuzz", default="results/fuzz.json")
    rp.add_argument("--sanitize", default="build-asan/sanitize.xml")
    rp.add_argument("--json", default="results/robustness.json")
    rp.add_argument("--md", default="paper_figures/ROBUSTNESS.md")
    rp.add_argument("--commit", help="the commit(s) whose binaries made the counts, when not this checkout's HEAD "
                                     "(`make robustness` builds and runs at HEAD, the default)")
    mg = sub.add_parser("merge", help="merge sweeps of one engine, each FILE@COMMIT, into one sweep JSON")
    mg.add_argument("inputs", nargs="+", help="a `razor verify sweep` JSON and the commit whose binary made it")
    mg.add_argument("--out", required=True)
    args = p.parse_args(argv)
    return {"fuzz": run_fuzzers, "report": write_report, "merge": write_merged}[args.command](args)


if __name__ == "__main__":
    sys.exit(main())
