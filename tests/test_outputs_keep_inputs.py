"""Issue 22, item 4: outputs never eat inputs, are replaced as a set, and are refused early.

Every input is made here in tmp_path and hashed before and after; "before the
work" is shown by the work's function recording its calls (none when refused).
"""

from __future__ import annotations

import errno
import os

import pytest
from cli_runner import digest, one_error_line, run

import refdem
from refdem.cli import trajectory as trajectory_cli
from refdem.errors import OutputError
from refdem.io import _output
from refdem.io._output import check_output_folder, write_into_folder, write_outputs

KAPPA = 9.8e5




def snapshot(folder) -> dict[str, str]:
    """Every file under ``folder`` (hidden ones included) and its hash."""
    found = {}
    for root, _, names in os.walk(folder):
        for name in names:
            path = os.path.join(root, name)
            found[os.path.relpath(path, folder)] = digest(path)
    return found


def writer(text: str):
    """A ``write(temporary)`` that writes ``text``."""
    def write(target: str) -> None:
        with open(target, "w") as handle:
            handle.write(text)
    return write






def packing_csv(path, seed=1):
    """A small packing as CSV in micrometres; returns the --box options of its domain."""
    packing = refdem.gallery.random_packing(150, seed=seed)
    rows = ["x,y,z,r"] + [",".join(repr(float(v) * 1e6) for v in (*c, r))
                          for c, r in zip(packing.centers, packing.radii, strict=True)]
    path.write_text("\n".join(rows) + "\n")
    return ["--length-unit", "um", "--box",
            *(repr(float(v) * 1e6) for v in (*packing.domain.lower, *packing.domain.upper))]


@pytest.fixture
def counted(monkeypatch):
    """Record every trajectory the CLI starts: refusals must come before."""
    calls = []
    real = trajectory_cli.conductivity_trajectory

    def counting(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(trajectory_cli, "conductivity_trajectory", counting)
    return calls


# ----------------------------------------------------------------- no command eats its input


def test_trajectory_refuses_to_overwrite_its_own_input(tmp_path, capsys, counted):
    run_folder = tmp_path / "run"
    run_folder.mkdir()
    table = run_folder / "trajectory.csv"  # a packing file that happens to have that name
    options = packing_csv(table)
    before = snapshot(run_folder)
    status, out, err = run(["trajectory", table, *options, "--out", run_folder, "--overwrite",
                            "--quiet"], capsys)
    assert status == 2 and out == ""
    line = one_error_line(err)
    assert f"refusing to write {table}: it is the input file {table}" in line
    assert "refdem never modifies its inputs" in line
    assert counted == [] and snapshot(run_folder) == before


def test_the_input_through_a_symlinked_folder_is_still_the_input(tmp_path, capsys, counted):
    real = tmp_path / "real"
    real.mkdir()
    options = packing_csv(real / "trajectory.csv")
    (tmp_path / "alias").symlink_to(real)
    before = snapshot(real)
    status, _, err = run(["trajectory", real / "trajectory.csv", *options, "--out",
                          tmp_path / "alias", "--overwrite", "--quiet"], capsys)
    assert status == 2 and "it is the input file" in one_error_line(err)
    assert counted == [] and snapshot(real) == before


def test_export_refuses_its_input_as_output(tmp_path, capsys):
    path = tmp_path / "p.vtu"
    refdem.io.write_vtu(path, refdem.gallery.random_packing(100, seed=2))
    before = digest(path)
    status, _, err = run(["export", path, "--vtu", path, "--overwrite"], capsys)
    assert status == 2 and "it is the input file" in one_error_line(err)
    assert digest(path) == before


# ----------------------------------------------------------------- a set, whole or not at all


def _earlier_run(folder, capsys, options, source):
    assert run(["trajectory", source, *options, "--out", folder, "--quiet"], capsys)[0] == 0
    return snapshot(folder)


@pytest.mark.parametrize("when", ["figure", "last rename"])
def test_an_interrupted_overwrite_keeps_the_earlier_set(tmp_path, capsys, monkeypatch, when):
    source = tmp_path / "p.csv"
    options = packing_csv(source)
    folder = tmp_path / "out"
    earlier = _earlier_run(folder, capsys, options, source)
    before = digest(source)
    if when == "figure":  # Ctrl-C while the figure is drawn, after the table is ready
        def interrupted(self, *args, **kwargs):
            raise KeyboardInterrupt
        monkeypatch.setattr("matplotlib.figure.Figure.savefig", interrupted)
    else:  # Ctrl-C as the third file is renamed into place, the first two already new
        real, calls = os.replace, []

        def replace(source_path, target):
            calls.append(target)
            if str(target).endswith("trajectory.png"):
                raise KeyboardInterrupt
            return real(source_path, target)
        monkeypatch.setattr(_output.os, "replace", replace)
    status, _, err = run(["trajectory", source, *options, "--grain-boundary", "0.01", "0.5",
                          "--out", folder, "--overwrite", "--quiet"], capsys)
    assert status == 130 and "refdem: interrupted" in err
    assert snapshot(folder) == earlier  # every file as before, no temporary left
    assert digest(source) == before


def test_write_outputs_puts_back_what_it_had_replaced(tmp_path, monkeypatch):
    targets = [tmp_path / f"{name}.txt" for name in "abc"]
    for target in targets:
        target.write_text("old " + target.name)
    real = os.replace

    def failing(source, target):
        if str(target).endswith("c.txt"):
            raise OSError(errno.EIO, "Input/output error")
        return real(source, target)

    monkeypatch.setattr(_output.os, "replace", failing)
    with pytest.raises(OutputError, match="cannot write .*c.txt: Input/output error"):
        write_outputs([(t, writer("new")) for t in targets], overwrite=True)
    assert [t.read_text() for t in targets] == ["old a.txt", "old b.txt", "old c.txt"]
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt", "c.txt"]
    monkeypatch.undo()
    write_outputs([(t, writer("new")) for t in targets], overwrite=True)
    assert [t.read_text() for t in targets] == ["new"] * 3
    assert sorted(os.listdir(tmp_path)) == ["a.txt", "b.txt", "c.txt"]


# ----------------------------------------------------------------- no empty folder on failure


def test_a_failed_trajectory_leaves_no_folder(tmp_path, capsys):
    source = tmp_path / "p.csv"
    options = packing_csv(source)
    out = tmp_path / "new" / "deeper"
    # every particle outside the --cylinder: refused after the folder check, while solving
    status, _, err = run(["trajectory", source, "--length-unit", "um", "--cylinder", "1", "0",
                          "1", "--out", out, "--quiet"], capsys)
    assert status == 2 and "Traceback" not in err
    assert not (tmp_path / "new").exists()
    assert sorted(os.listdir(tmp_path)) == ["p.csv"]
    # the same with a good domain: the folders appear, holding the three files
    assert run(["trajectory", source, *options, "--out", out, "--quiet"], capsys)[0] == 0
    assert sorted(os.listdir(out)) == list(trajectory_cli.OUTPUTS)
    assert sorted(os.listdir(tmp_path)) == ["new", "p.csv"]


def test_a_failed_write_leaves_no_folder(tmp_path):
    def broken(target):
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError, match="No space left on device"):
        write_into_folder(tmp_path / "a" / "b", [("x.txt", writer("x")), ("y.txt", broken)])
    assert os.listdir(tmp_path) == []


# ----------------------------------------------------------------- folder problems, before the work


def test_trajectory_out_under_a_file_is_one_line_before_the_work(tmp_path, capsys, counted):
    source = tmp_path / "p.csv"
    options = packing_csv(source)
    (tmp_path / "FILE").write_text("a file")
    for out, message in ((tmp_path / "FILE" / "sub", "is a file, not a folder"),
                         (tmp_path / "FILE", "it is a file, not a folder")):
        status, out_text, err = run(["trajectory", source, *options, "--out", out, "--quiet"],
                                    capsys)
        assert status == 2 and out_text == ""
        assert message in one_error_line(err)
    assert counted == [] and (tmp_path / "FILE").read_text() == "a file"


def _unwritable_folder():
    """A folder in which even root cannot create a file (sysfs), or None."""
    folder = "/sys"
    if not os.path.isdir(folder):
        return None
    try:
        check_output_folder(folder, ["x"])
    except OutputError:
        return folder
    return None


@pytest.mark.skipif(_unwritable_folder() is None, reason="no unwritable folder on this system")
def test_an_unwritable_folder_is_refused_before_the_work(tmp_path, capsys, counted):
    source = tmp_path / "p.csv"
    options = packing_csv(source)
    folder = _unwritable_folder()
    for out in (folder, os.path.join(folder, "refdem-out")):
        status, _, err = run(["trajectory", source, *options, "--out", out, "--quiet"], capsys)
        assert status == 2 and "cannot write into" in one_error_line(err)
    assert counted == []
    status, _, err = run(["export", source, *options, "--vtu", os.path.join(folder, "p.vtu")],
                         capsys)
    assert status == 2 and f"cannot write into {folder}" in one_error_line(err)
    assert "effective conductivity" not in err


def test_generate_refuses_its_folder_before_the_hot_press(tmp_path, capsys, monkeypatch):
    from refdem.cli import generate

    calls = []
    monkeypatch.setattr(generate, "make_paper_snapshots",
                        lambda *a, **k: calls.append(1) or ([], []))
    (tmp_path / "FILE").write_text("a file")
    status, _, err = run(["generate", "--out", tmp_path / "FILE" / "sub", "--quiet"], capsys)
    assert status == 2 and "is a file, not a folder" in one_error_line(err)
    assert calls == []


def test_paper_refuses_a_full_disk_before_the_study(tmp_path, capsys, monkeypatch, fake_study):
    from refdem.cli import paper as paper_cli

    real = paper_cli.shutil.disk_usage
    monkeypatch.setattr(paper_cli.shutil, "disk_usage",
                        lambda path: real(path)._replace(free=1_000_000))
    status, _, err = run(["paper", "--out", tmp_path / "study"], capsys)
    assert status == 2
    assert "0.95 MiB free on its disk, the study needs about 4 MiB" in one_error_line(err)
    assert fake_study == [] and os.listdir(tmp_path) == []


def test_paper_reports_a_disk_that_fills_up_in_one_line(tmp_path, capsys, monkeypatch,
                                                        fake_study):
    def full(self, *args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr("matplotlib.figure.Figure.savefig", full)
    status, _, err = run(["paper", "--out", tmp_path / "study"], capsys)
    assert status == 2 and fake_study == [1]
    line = one_error_line(err)
    assert "cannot write the study to" in line and "No space left on device" in line
    assert [name for name in os.listdir(tmp_path) if not name.endswith(".lock")] == []


def test_write_folder_turns_a_full_disk_into_an_output_error(tmp_path):
    """The API (refdem.study.folder.write_folder, the paper study's writer): typed, nothing left."""
    from refdem.errors import OutputError
    from refdem.study.folder import write_folder

    def fill(temporary):
        (temporary / "a.txt").write_text("half")
        raise OSError(errno.ENOSPC, "No space left on device")

    with pytest.raises(OutputError, match="cannot write the results to .*No space left"):
        write_folder(tmp_path / "out", ["a.txt"], fill, what="the results")
    assert os.listdir(tmp_path) == []
    (tmp_path / "kept").mkdir()
    (tmp_path / "kept" / "a.txt").write_text("earlier")
    with pytest.raises(OutputError):
        write_folder(tmp_path / "kept", ["a.txt"], fill, overwrite=True)
    assert (tmp_path / "kept" / "a.txt").read_text() == "earlier"
    assert sorted(os.listdir(tmp_path)) == ["kept"]
