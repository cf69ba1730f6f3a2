"""Canonical parts shared by the tests, with their mass properties derived by hand."""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

from fieldassembly import Part
from fieldassembly.io.scenario import example_text

# make test draws the same hypothesis examples on every run, so that a CI result can be reproduced;
# HYPOTHESIS_PROFILE=explore draws new ones (a case it finds belongs in an @example of its test)
settings.register_profile("repro", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "repro"))


@pytest.fixture
def unit_square() -> Part:
    return Part([[0, 0], [1, 0], [1, 1], [0, 1]], name="unit_square")


@pytest.fixture
def triangle() -> Part:
    # right triangle with legs 3 (x) and 2 (y)
    return Part([[0, 0], [3, 0], [0, 2]], name="triangle")


@pytest.fixture
def l_part() -> Part:
    # 3x1 bar along x plus a 1x2 bar on top of its left end
    return Part([[0, 0], [3, 0], [3, 1], [1, 1], [1, 3], [0, 3]], name="L")


@pytest.fixture
def holed_square() -> Part:
    # 4x4 square with a centred 2x2 square hole
    return Part([[0, 0], [4, 0], [4, 4], [0, 4]], holes=[[[1, 1], [3, 1], [3, 3], [1, 3]]], name="holed")


def star_polygon(radii: list[float], phase: float = 0.0) -> np.ndarray:
    """A star-shaped (so simple), generally non-convex polygon with the given vertex radii."""
    n = len(radii)
    angles = phase + 2 * np.pi * np.arange(n) / n
    return np.stack([np.asarray(radii) * np.cos(angles), np.asarray(radii) * np.sin(angles)], axis=-1)


random_star = st.builds(
    lambda radii, phase: star_polygon(radii, phase),
    st.lists(st.floats(0.3, 2.0), min_size=5, max_size=11),
    st.floats(0.0, 2 * np.pi),
)
"""Random simple non-convex polygons (star-shaped about the origin)."""


def open_loop_text(name: str) -> str:
    """A built-in example's scenario text without its ``feedback`` section (the plan runs open loop)."""
    import yaml

    data = yaml.safe_load(example_text(name))
    data.pop("feedback", None)
    return yaml.safe_dump(data, sort_keys=False)


def contact_free_example(folder, name: str):
    """A built-in example written to ``folder/NAME.yaml``, open loop, with ``contact: {enabled: false}`` appended.

    For tests of the Monte Carlo machinery (resume, chunks, signals), which need many fast trials and
    a mix of successes and failures, not the contact engine or the closed loop.
    """
    path = folder / f"{name}.yaml"
    path.write_text(open_loop_text(name) + "contact: {enabled: false}\n")
    return path


def snapshot(root: Path) -> dict:
    """Every entry under root: kind, link target or content hash (links are not followed)."""
    out = {}
    for dirpath, dirnames, filenames in os.walk(root, followlinks=False):
        for name in dirnames + filenames:
            p = Path(dirpath) / name
            rel = p.relative_to(root).as_posix()
            if p.is_symlink():
                out[rel] = ("link", os.readlink(p))
            elif p.is_dir():
                out[rel] = ("dir",)
            elif p.is_fifo():
                out[rel] = ("fifo",)
            else:
                try:
                    out[rel] = ("file", hashlib.sha256(p.read_bytes()).hexdigest())
                except FileNotFoundError:   # a file of a running command that went while the walk passed it
                    continue
    return out


@pytest.fixture
def scratch(tmp_path, monkeypatch):
    """A scratch folder with a user's files in it: the current folder, with the home folder inside."""
    root = tmp_path / "work"
    root.mkdir()
    (root / "thesis.tex").write_text("\\documentclass{article} my thesis\n")
    (root / "notes.txt").write_text("my notes\n")
    (root / "data").mkdir()
    (root / "data" / "measurements.csv").write_text("t,x\n0,1\n")
    (root / "link_to_data").symlink_to(root / "data")
    (root / "results").mkdir()
    (root / "results" / "summary.json").write_text('{"mine": true}\n')
    (root / "results" / "histograms.png").write_bytes(b"\x89PNG user figure")
    (root / "out").mkdir()
    (root / "out" / "keep.txt").write_text("a user's file in ./out\n")
    (root / "home").mkdir()
    (root / "home" / ".bashrc").write_text("# a user's settings\n")
    monkeypatch.chdir(root)
    monkeypatch.setenv("HOME", str(root / "home"))
    # matplotlib's font cache is the library's, not the command's: it goes beside the user's folder, so that a
    # worker that first imports matplotlib in this test leaves the user's home as it was
    monkeypatch.setenv("MPLCONFIGDIR", str(tmp_path / "matplotlib"))
    return root
