"""README's layout section names only what exists: why: it is where a newcomer starts, and a
folder that moved or a file that was renamed would send them nowhere without anyone noticing."""

from __future__ import annotations

import re
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]


def layout_section() -> str:
    """The README from '## Layout' to the next section."""
    text = (REPO_ROOT / "README.md").read_text()
    start = text.index("## Layout\n")
    end = text.find("\n## ", start + 1)
    return text[start:] if end < 0 else text[start:end]


def listed_folders(section: str) -> list[str]:
    """The paths that start a line of the layout's code block ('a, b/' names two)."""
    block = section.split("```")[1]
    heads = [line.split("  ")[0] for line in block.splitlines() if line and not line.startswith(" ")]
    return [p.strip() for head in heads for p in head.split(",")]


def named_files(section: str) -> list[str]:
    """Every `path/with/slashes.ext` the paper table names (a bare `.cpp` is the file before's twin)."""
    table = "\n".join(line for line in section.split("```")[2].splitlines() if line.startswith("|"))
    files = []
    for cell in re.findall(r"`([^`]+)`", table):
        if "/" in cell and "<" not in cell:
            files.append(cell)
        elif cell == ".cpp" and files:
            files.append(files[-1].removesuffix(".h") + ".cpp")
    return files


def test_every_folder_of_the_layout_exists():
    folders = listed_folders(layout_section())
    assert {"razor/verify/", "fuzz/", "scripts/razorlab/", ".ci/run"} <= set(folders)
    missing = [f for f in folders if not (REPO_ROOT / f).exists()]
    assert not missing, f"README layout names what does not exist: {missing}"


def test_every_razor_folder_is_in_the_layout():
    folders = set(listed_folders(layout_section()))
    unlisted = [f"razor/{d.name}/" for d in sorted((REPO_ROOT / "razor").iterdir())
                if d.is_dir() and f"razor/{d.name}/" not in folders]
    assert not unlisted, f"README layout lacks {unlisted}"


def test_every_file_the_paper_table_names_exists():
    files = named_files(layout_section())
    assert "razor/shade/phase_one.h" in files and "razor/accel/lazy_kdtree.cpp" in files
    missing = [f for f in files if not (REPO_ROOT / f).exists()]
    assert not missing, f"README's paper table names files that do not exist: {missing}"
