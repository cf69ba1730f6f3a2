"""Safe output writing, module by module: claims, the atomic output folder, manifests and partials.

``tests/test_hostile_input.py`` drives the same rules through the command line (a run into a
user's folder, ``--overwrite``, a stale partial left by a killed run); these tests call
:mod:`fieldassembly.io.outputs` directly, one rule each.
"""

from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from fieldassembly.errors import OutputError
from fieldassembly.io.outputs import (
    MANIFEST,
    PARTIAL_MARKER,
    OutputClaim,
    as_claim,
    claim_output_directory,
    new_file_path,
    output_directory,
    record_outputs,
    remove_stale_partials,
    write_json_atomic,
    write_text_atomic,
)


@pytest.fixture
def here(tmp_path, monkeypatch):
    """A working folder (the current folder), with a home folder elsewhere."""
    root = tmp_path / "work"
    root.mkdir()
    home = tmp_path / "home"
    home.mkdir()
    monkeypatch.chdir(root)
    monkeypatch.setenv("HOME", str(home))
    return root


def snapshot(folder: Path) -> dict:
    """Every entry below ``folder``: file contents, link targets, folders."""
    out = {}
    for path in sorted(folder.rglob("*")):
        rel = path.relative_to(folder).as_posix()
        if path.is_symlink():
            out[rel] = ("link", os.readlink(path))
        elif path.is_dir():
            out[rel] = ("dir",)
        else:
            out[rel] = ("file", path.read_bytes())
    return out


def write_outputs(folder: Path, command: str, files: dict) -> None:
    """Leave ``files`` in ``folder`` as ``command``'s earlier outputs, through the module itself."""
    with output_directory(claim_output_directory(folder, command, overwrite=True)) as tmp:
        for rel, text in files.items():
            (tmp / rel).parent.mkdir(parents=True, exist_ok=True)
            (tmp / rel).write_text(text, encoding="utf-8")


# ----------------------------------------------------------------------------------------------
# Claims
# ----------------------------------------------------------------------------------------------


def test_a_new_or_empty_folder_may_be_claimed(here):
    claim = claim_output_directory(here / "out", "run")
    assert claim == OutputClaim(here / "out", "run", ())
    assert not (here / "out").exists()  # claiming touches nothing
    (here / "empty").mkdir()
    assert claim_output_directory(here / "empty", "run").previous == ()


def test_a_folder_with_a_users_file_is_refused_even_with_overwrite(here):
    (here / "out").mkdir()
    (here / "out" / "notes.txt").write_text("mine\n")
    for overwrite in (False, True):
        with pytest.raises(OutputError, match=r"holds files this tool did not write \(for example 'notes.txt'\)"):
            claim_output_directory(here / "out", "run", overwrite=overwrite)


def test_earlier_outputs_of_the_same_command_need_overwrite(here):
    write_outputs(here / "out", "run", {"report.json": "{}", "figs/a.png": "png"})
    with pytest.raises(OutputError, match="holds earlier outputs of 'fieldassembly run'; add --overwrite"):
        claim_output_directory(here / "out", "run")
    claim = claim_output_directory(here / "out", "run", overwrite=True)
    # the subfolder holding only our files is ours too; the manifest lists files only
    assert claim.previous == ("figs/a.png", "report.json")


def test_montecarlo_outputs_point_to_resume(here):
    write_outputs(here / "mc", "montecarlo", {"results.sqlite": "db"})
    with pytest.raises(OutputError, match="add --resume to continue it or --overwrite to replace it"):
        claim_output_directory(here / "mc", "montecarlo")
    assert claim_output_directory(here / "mc", "montecarlo", resume=True).previous == ("results.sqlite",)


def test_another_commands_outputs_are_not_ours_to_replace(here):
    write_outputs(here / "out", "run", {"report.json": "{}"})
    with pytest.raises(OutputError, match="holds the outputs of 'fieldassembly run', not of 'preimage'"):
        claim_output_directory(here / "out", "preimage", overwrite=True)


def test_our_outputs_plus_a_users_file_are_refused(here):
    write_outputs(here / "out", "run", {"report.json": "{}"})
    (here / "out" / "mine.txt").write_text("mine\n")
    with pytest.raises(OutputError, match="for example 'mine.txt'"):
        claim_output_directory(here / "out", "run", overwrite=True)


@pytest.mark.parametrize("manifest", [
    "not json",
    json.dumps({"tool": "other", "command": "run", "files": []}),
    json.dumps({"tool": "fieldassembly", "command": "run", "files": [1]}),
], ids=["not JSON", "another tool", "not a list of names"])
def test_a_manifest_that_is_not_ours_makes_the_folder_foreign(here, manifest):
    (here / "out").mkdir()
    (here / "out" / MANIFEST).write_text(manifest)
    with pytest.raises(OutputError, match="holds files this tool did not write"):
        claim_output_directory(here / "out", "run", overwrite=True)


def test_resume_needs_an_earlier_run(here):
    with pytest.raises(OutputError, match="there is no earlier run to resume there"):
        claim_output_directory(here / "mc", "montecarlo", resume=True)
    (here / "mc").mkdir()
    with pytest.raises(OutputError, match="there is no earlier run to resume there"):
        claim_output_directory(here / "mc", "montecarlo", resume=True)


@pytest.mark.parametrize("target, words", [
    ("link", "is a symbolic link"),
    ("file.txt", "is a file, not a folder"),
    (".", "is the current folder or one of its parents"),
    ("..", "is the current folder or one of its parents"),
    ("{home}", "is the home folder or one of its parents"),
    ("/", "is the filesystem root"),
])
def test_special_paths_are_always_refused(here, target, words):
    (here / "data").mkdir()
    (here / "link").symlink_to(here / "data")
    (here / "file.txt").write_text("mine\n")
    path = os.environ["HOME"] if target == "{home}" else target
    for overwrite in (False, True):
        with pytest.raises(OutputError, match=words):
            claim_output_directory(path, "run", overwrite=overwrite)


def test_as_claim_keeps_a_claim_for_its_own_command(here):
    claim = claim_output_directory(here / "out", "run")
    assert as_claim(claim, "run") is claim
    with pytest.raises(OutputError, match="claimed for 'run', not for 'preimage'"):
        as_claim(claim, "preimage")
    assert as_claim(here / "new", "preimage") == OutputClaim(here / "new", "preimage", ())


# ----------------------------------------------------------------------------------------------
# The output folder: all or nothing
# ----------------------------------------------------------------------------------------------


def test_outputs_appear_with_their_manifest_when_the_block_succeeds(here):
    with output_directory(claim_output_directory(here / "a" / "b" / "out", "run")) as tmp:
        assert tmp.parent == here / "a" / "b" and tmp.name.startswith(f".out.partial-{os.getpid()}-")
        (tmp / "report.json").write_text("{}")
        (tmp / "figs").mkdir()
        (tmp / "figs" / "a.png").write_text("png")
        assert not (here / "a" / "b" / "out").exists()  # nothing is in place before the block ends
    out = here / "a" / "b" / "out"
    manifest = json.loads((out / MANIFEST).read_text())
    assert manifest == {"tool": "fieldassembly", "command": "run", "files": ["figs/a.png", "report.json"]}
    assert sorted(p.name for p in out.iterdir()) == sorted([MANIFEST, "figs", "report.json"])
    assert not list((here / "a" / "b").glob(".out.partial-*"))


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_an_error_in_the_block_leaves_a_new_folder_uncreated(here, error):
    with pytest.raises(error):
        with output_directory(claim_output_directory(here / "a" / "b" / "out", "run")) as tmp:
            (tmp / "report.json").write_text("{}")
            raise error()
    # the folders created for it are gone too, and so is the partial folder
    assert list(here.iterdir()) == []


@pytest.mark.parametrize("error", [RuntimeError, KeyboardInterrupt])
def test_an_error_in_the_block_leaves_earlier_outputs_exactly_as_they_were(here, error):
    write_outputs(here / "out", "run", {"report.json": '{"old": true}', "old.png": "png"})
    before = snapshot(here)
    with pytest.raises(error):
        with output_directory(claim_output_directory(here / "out", "run", overwrite=True)) as tmp:
            (tmp / "report.json").write_text('{"new": true}')
            raise error()
    assert snapshot(here) == before


def test_overwrite_replaces_rewritten_files_and_removes_stale_ones(here):
    write_outputs(here / "out", "run", {"report.json": '{"old": true}', "figs/old.png": "png", "keep.gif": "gif"})
    with output_directory(claim_output_directory(here / "out", "run", overwrite=True)) as tmp:
        (tmp / "report.json").write_text('{"new": true}')
        (tmp / "new.png").write_text("png")
    out = here / "out"
    assert (out / "report.json").read_text() == '{"new": true}'
    # what the command did not write again is removed, its emptied subfolder too
    assert not (out / "keep.gif").exists() and not (out / "figs").exists()
    assert json.loads((out / MANIFEST).read_text())["files"] == ["new.png", "report.json"]


def test_a_link_among_our_outputs_is_replaced_not_written_through(here):
    write_outputs(here / "out", "run", {"report.json": "{}"})
    (here / "precious.txt").write_text("mine\n")
    (here / "out" / "report.json").unlink()
    (here / "out" / "report.json").symlink_to(here / "precious.txt")
    with output_directory(claim_output_directory(here / "out", "run", overwrite=True)) as tmp:
        (tmp / "report.json").write_text('{"new": true}')
    assert (here / "precious.txt").read_text() == "mine\n"
    assert not (here / "out" / "report.json").is_symlink()


@pytest.mark.parametrize("rewrite", [False, True], ids=["stale file removed", "file rewritten"])
def test_a_link_replacing_one_of_our_subfolders_is_not_followed(here, rewrite):
    write_outputs(here / "out", "run", {"report.json": "{}", "figs/a.png": "ours"})
    (here / "precious").mkdir()
    (here / "precious" / "a.png").write_text("a user's figure\n")
    (here / "out" / "figs" / "a.png").unlink()
    (here / "out" / "figs").rmdir()
    (here / "out" / "figs").symlink_to(here / "precious")
    try:
        with output_directory(claim_output_directory(here / "out", "run", overwrite=True)) as tmp:
            (tmp / "report.json").write_text("{}")
            if rewrite:
                (tmp / "figs").mkdir()
                (tmp / "figs" / "a.png").write_text("new")
    except OutputError:
        pass  # refusing the folder is as good as replacing the link
    assert (here / "precious" / "a.png").read_text() == "a user's figure\n"


def test_record_outputs_adds_to_the_manifest(here):
    claim = claim_output_directory(here / "mc", "montecarlo")
    record_outputs(claim, ["results.sqlite"])
    assert json.loads((here / "mc" / MANIFEST).read_text()) == {
        "tool": "fieldassembly", "command": "montecarlo", "files": ["results.sqlite"]}
    record_outputs(claim, ["summary.json"])  # a later record keeps what is listed
    assert json.loads((here / "mc" / MANIFEST).read_text())["files"] == ["results.sqlite", "summary.json"]
    again = claim_output_directory(here / "mc", "montecarlo", resume=True)
    assert again.previous == ("results.sqlite", "summary.json")


# ----------------------------------------------------------------------------------------------
# Single files
# ----------------------------------------------------------------------------------------------


def test_new_file_path_refuses_anything_that_exists(here):
    assert new_file_path(here / "new.yaml", "--to") == here / "new.yaml"
    (here / "taken.yaml").write_text("mine\n")
    (here / "folder").mkdir()
    (here / "dangling").symlink_to(here / "nowhere")
    for name in ("taken.yaml", "folder", "dangling"):
        with pytest.raises(OutputError, match=rf"^--to {here / name}: already exists; choose a new file name"):
            new_file_path(here / name, "--to")


def test_exclusive_write_never_replaces_a_file(here):
    target = here / "dovetail.yaml"
    target.write_text("a user's scenario\n")
    with pytest.raises(OutputError, match="already exists"):
        write_text_atomic(target, "ours\n", exclusive=True)
    assert target.read_text() == "a user's scenario\n"
    assert sorted(p.name for p in here.iterdir()) == ["dovetail.yaml"]  # no temporary file left behind
    assert write_text_atomic(here / "fresh.yaml", "ours\n", exclusive=True).read_text() == "ours\n"


def test_plain_atomic_writes_replace_and_respect_the_umask(here):
    old = os.umask(0o027)
    try:
        path = write_text_atomic(here / "a" / "report.txt", "one\n")
        write_text_atomic(path, "two\n")
    finally:
        os.umask(old)
    assert path.read_text() == "two\n"
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~0o027
    assert sorted(p.name for p in path.parent.iterdir()) == ["report.txt"]
    data = {"x": float("nan"), "y": [1, 2]}
    assert json.loads(write_json_atomic(here / "d.json", data).read_text()) == {"x": "nan", "y": [1, 2]}


# ----------------------------------------------------------------------------------------------
# Partial folders of killed runs
# ----------------------------------------------------------------------------------------------


def dead_pid() -> int:
    """The pid of a process that has exited (and been reaped)."""
    return int(subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                              text=True, check=True).stdout)


def partial(parent: Path, name: str, marker: bool = True) -> Path:
    folder = parent / name
    folder.mkdir()
    (folder / "report.json").write_text("{}")
    if marker:
        (folder / PARTIAL_MARKER).write_text("")
    return folder


def test_only_our_partials_of_dead_processes_are_removed(here):
    dead = dead_pid()
    stale = partial(here, f".out.partial-{dead}-abc123")
    alive = partial(here, f".out.partial-{os.getppid()}-abc123")
    unmarked = partial(here, f".out.partial-{dead}-users", marker=False)
    misnamed = partial(here, f"out.partial-{dead}-abc123")
    (here / "target").mkdir()
    (here / "target" / PARTIAL_MARKER).write_text("")
    (here / f".out.partial-{dead}-link").symlink_to(here / "target")
    assert remove_stale_partials(here) == [stale]
    assert not stale.exists()
    for kept in (alive, unmarked, misnamed, here / "target", here / f".out.partial-{dead}-link"):
        assert kept.exists() or kept.is_symlink()
    assert (here / "target" / PARTIAL_MARKER).exists()


def test_a_new_output_folder_cleans_up_after_a_killed_run(here):
    stale = partial(here, f".out.partial-{dead_pid()}-abc123")
    with output_directory(claim_output_directory(here / "out", "run")) as tmp:
        (tmp / "report.json").write_text("{}")
    assert not stale.exists() and (here / "out" / "report.json").exists()


def test_an_unreadable_parent_has_no_partials_to_remove(here):
    assert remove_stale_partials(here / "missing") == []
