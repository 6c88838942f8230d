"""Shared fixtures: the harness on sys.path and a bin folder of fake renderer binaries."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

import pytest

TESTS_DIR = Path(__file__).resolve().parent
REPO_ROOT = TESTS_DIR.parents[1]
sys.path.insert(0, str(REPO_ROOT / "scripts"))

FAKE = TESTS_DIR / "fake_razor.py"


def all_variants() -> tuple[str, ...]:
    """Every variant of the build (variants/*.cmake), so every experiment finds its binaries."""
    return tuple(sorted(p.stem for p in (TESTS_DIR.parent.parent / "variants").glob("*.cmake")))


def make_fake_bin(folder: Path, variants: tuple[str, ...] | None = None) -> Path:
    """razor and razor-<variant> wrappers around fake_razor.py, as CMake would name them."""
    variants = variants or tuple(sorted(set(all_variants()) | {"full", "no_lazy"}))  # the tiny experiment's
    folder.mkdir(parents=True, exist_ok=True)
    for variant in variants:
        name = "razor" if variant == "full" else f"razor-{variant}"
        path = folder / name
        path.write_text(f'#!/bin/sh\nRAZOR_FAKE_VARIANT={variant} exec "{sys.executable}" '
                        f'"{FAKE}" "$@"\n')
        path.chmod(path.stat().st_mode | stat.S_IXUSR | stat.S_IXGRP | stat.S_IXOTH)
    return folder


@pytest.fixture
def fake_bin(tmp_path: Path) -> Path:
    """A bin folder with a fake binary for every variant."""
    return make_fake_bin(tmp_path / "bin")


@pytest.fixture
def tiny_experiment():
    """A small two-variant experiment with multi-frame jobs and repetitions."""
    from razorlab import spec

    return spec.parse_experiment({
        "name": "tiny", "description": "tiny test experiment", "feeds": "nothing",
        "timing": False,
        "presets": {
            "quick": {"scenes": [{"name": "courtyard", "size": 1}, {"name": "forest"}],
                      "frames": [0, "1:2"], "variants": ["full", "no_lazy"],
                      "qualities": ["fast"], "threads": [1, 2], "resolutions": [[8, 8]],
                      "repetitions": 2},
            "full": {"scenes": ["courtyard"], "resolutions": [[16, 16]]},
        }})


@pytest.fixture(autouse=True)
def _no_env_leak(monkeypatch):
    """Tests must not inherit a variant from the environment."""
    monkeypatch.delenv("RAZOR_FAKE_VARIANT", raising=False)
    yield
    os.environ.pop("RAZOR_FAKE_VARIANT", None)
