"""Issue 21, item 1 on the command line: ``refdem generate --mass-conserving``.

A 300-particle run of the recipe through the command line against the same
run through the API (the recipe itself: tests/test_mass_conserving.py).
"""

import refdem
from refdem.cli import main


def test_cli_generate_mass_conserving_small_recipe(tmp_path, capsys):
    from refdem.samples import MASS_CONSERVING_RECIPE, make_mass_conserving_snapshots
    from refdem.samples.snapshots import MASS_CONSERVING_FILES, same_snapshot

    out = tmp_path / "grown"
    command = ["generate", "--mass-conserving", "--out", str(out), "--n", "300", "--density",
               "0.55", "--seed", "7", "--quiet"]
    assert main(command) == 0
    assert sorted(p.name for p in out.iterdir()) == sorted(MASS_CONSERVING_FILES)
    recipe = dict(MASS_CONSERVING_RECIPE, n=300, density=0.55, seed=7)
    recipe.pop("domain")
    _, expected = make_mass_conserving_snapshots(recipe)
    for name, packing in zip(MASS_CONSERVING_FILES, expected, strict=True):
        assert same_snapshot(refdem.io.read_npz(out / name), packing)
    capsys.readouterr()
    assert main(command) == 2  # existing files are kept without --force
    assert "--force" in capsys.readouterr().err
    # --check compares with the shipped 17,109-particle files: a 300-particle run differs
    assert main([*command, "--force", "--check"]) == 1
    assert "DIFFERENT from the shipped mass-conserving snapshots" in capsys.readouterr().out
    assert main(["generate", "--mass-conserving", "--out", str(out), "--pressure", "5"]) == 2
    assert "--pressure cannot be combined with --mass-conserving" in capsys.readouterr().err


def test_check_compares_with_the_files_as_shipped_before_the_run(tmp_path, monkeypatch, capsys):
    """--check --force into the shipped files' own folder compares with them as they were.

    The comparison used to read the shipped set after writing, i.e. the run with
    itself: a 300-particle run passed for the 17,109-particle snapshots.
    """
    import shutil

    import refdem.samples.snapshots as snapshots
    from refdem.samples.snapshots import LOOSE_FILE, MASS_CONSERVING_FILES, SNAPSHOT_FILES

    data = tmp_path / "data"
    data.mkdir()
    for name in (*MASS_CONSERVING_FILES, LOOSE_FILE, *SNAPSHOT_FILES):
        shutil.copy(refdem.samples.snapshots._data_file(name).metadata["source"], data / name)
    monkeypatch.setattr(snapshots, "_data_file", lambda name: refdem.io.read_npz(data / name))
    small = ["--n", "300", "--density", "0.55", "--seed", "7", "--quiet", "--force", "--check"]
    assert main(["generate", "--mass-conserving", "--out", str(data), *small]) == 1
    assert "DIFFERENT from the shipped mass-conserving snapshots" in capsys.readouterr().out
    assert main(["generate", "--out", str(data), *small, "--porosities", "0.3"]) == 1
    assert "DIFFERENT from the shipped snapshots" in capsys.readouterr().out


def test_the_scripts_check_into_a_temporary_folder(monkeypatch):
    """scripts/make_*_snapshots.py --check never writes into refdem/data."""
    import importlib.util
    import pathlib

    scripts = pathlib.Path(__file__).parents[1] / "scripts"
    monkeypatch.syspath_prepend(str(scripts))
    spec = importlib.util.spec_from_file_location("make_paper_snapshots",
                                                  scripts / "make_paper_snapshots.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    calls = []
    monkeypatch.setattr(script, "refdem_main", lambda argv: calls.append(argv) or 0)
    assert script.generate(["--check"]) == 0
    assert script.generate(["--mass-conserving", "--force"]) == 0
    assert script.generate(["--out", "elsewhere", "--check"]) == 0
    assert len(calls) == 3
    assert calls[0][:2] == ["generate", "--out"] and calls[0][3:] == ["--check"]
    assert pathlib.Path(calls[0][2]) != script.DATA and not pathlib.Path(calls[0][2]).exists()
    assert calls[1] == ["generate", "--out", str(script.DATA), "--mass-conserving", "--force"]
    assert calls[2] == ["generate", "--out", "elsewhere", "--check"]
