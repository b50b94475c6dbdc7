"""Issue 10, sections 2 and 3 through the command line: each bad input or fault, one line.

Every input is made here in tmp_path and hashed before and after (refdem only
reads its inputs).  Expected values come from the API on the same packing or
from the file's own construction, never from the CLI's earlier output.
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest
from cli_runner import digest, one_error_line, run
from numpy.testing import assert_allclose

import refdem
from refdem.cli import main
from refdem.data import demo_packing
from refdem.errors import DomainError, InputError, OutputError
from refdem.study import figures
from refdem.study import report as paper_report

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
#: CLI and API run the same solver on the same packing: they agree to round-off.
SAME_RTOL = 1e-12








def cube_csv(tmp_path, name="cube.csv", unit=1.0):
    """A simple-cubic block of 6 x 6 x 6 spheres, spacing 10 (file units), radius 5.5."""
    lattice = refdem.gallery.simple_cubic((6, 6, 6), spacing=10.0)
    path = tmp_path / name
    rows = ["x,y,z,r"] + [",".join(repr(float(v) * unit) for v in (x, y, z, 5.5))
                          for x, y, z in lattice.packing.centers]
    path.write_text("\n".join(rows) + "\n")
    return path, lattice


# --------------------------------------------------------------------------- the domain rule


def test_cylinder_over_a_corner_is_refused_and_clip_says_how_many(tmp_path, capsys):
    path, lattice = cube_csv(tmp_path)
    before = digest(path)
    corner = ["--cylinder", "15", "0", "60", "--length-unit", "um", "--solver", "direct"]
    status, out, err = run(["conductivity", path, *corner], capsys)
    assert status == 2 and out == ""
    line = one_error_line(err)
    assert "lie entirely outside the domain (--cylinder" in line and "--clip" in line
    # What --clip keeps: the spheres that reach into the cylinder, by hand.
    centers = lattice.packing.centers * 1e-6
    radial = np.maximum(np.hypot(centers[:, 0], centers[:, 1]) - 15e-6, 0.0)
    keep = radial <= 5.5e-6 * (1 + 1e-6)
    status, out, err = run(["conductivity", path, *corner, "--clip", "--json"], capsys)
    assert status == 0
    facts = json.loads(out)
    dropped = int(np.count_nonzero(~keep))
    assert facts["n_outside_domain"] == dropped
    assert f"refdem: warning: --clip: dropped {dropped} of 216 particles" in err
    assert any(w.startswith("--clip: dropped") for w in facts["warnings"])
    api = refdem.effective_conductivity(
        refdem.Packing(centers[keep], np.full(keep.sum(), 5.5e-6), refdem.Cylinder(15e-6, 0, 60e-6)),
        conductivity=9.8e5, solver="direct")
    assert_allclose(facts["value"], api.value, rtol=SAME_RTOL)
    assert digest(path) == before


def test_the_api_refuses_particles_outside_their_domain():
    lattice = refdem.gallery.simple_cubic((6, 6, 6), spacing=10e-6)
    packing = lattice.packing.with_domain(refdem.Cylinder(15e-6, 0, 60e-6))
    with pytest.raises(DomainError, match="lie entirely outside the domain"):
        refdem.prepare(packing)
    # The tensor applies the same rule (it finds its own contacts, without prepare).
    with pytest.raises(DomainError, match="lie entirely outside the domain"):
        refdem.conductivity_tensor(packing.with_domain(refdem.Box([0, 0, 0], [20e-6] * 3)),
                                   conductivity=9.8e5)
    # Spheres crossing the domain's surface belong to it (the electrode rule counts them).
    assert not refdem.geometry.domain.outside_domain(refdem.data.demo_packing()).any()


def test_a_files_box_that_misses_atoms_is_refused(tmp_path, capsys):
    path = tmp_path / "box.dump"
    atoms = [(1, 1.0, 1.0, 1.0), (2, 2.5, 1.0, 1.0), (3, 9.0, 9.0, 9.0)]
    path.write_text("ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS pp pp pp\n"
                    "0 4\n0 4\n0 4\nITEM: ATOMS id x y z radius\n"
                    + "".join(f"{i} {x} {y} {z} 0.8\n" for i, x, y, z in atoms))
    before = digest(path)
    status, _, err = run(["conductivity", path], capsys)
    assert status == 2
    assert "1 of 3 particles lie entirely outside the domain (the file's domain" in \
        one_error_line(err)
    assert digest(path) == before


# --------------------------------------------------------------------------- units


def test_grain_boundary_thickness_is_in_the_file_unit_and_bounded(tmp_path, capsys):
    path, _ = cube_csv(tmp_path)
    base = ["conductivity", path, "--length-unit", "um", "--solver", "direct", "--json"]
    status, out, _ = run([*base, "--grain-boundary", "0.2", "0.1"], capsys)
    assert status == 0
    facts = json.loads(out)
    assert_allclose(facts["grain_boundary"]["thickness"], 0.2e-6, rtol=1e-15)
    packing = refdem.io.read_packing(path, length_unit="um")
    api = refdem.effective_conductivity(packing, conductivity=9.8e5, solver="direct",
                                        grain_boundary=refdem.GrainBoundary(thickness=0.2e-6,
                                                                            factor=0.1))
    assert_allclose(facts["value"], api.value, rtol=SAME_RTOL)
    status, _, err = run([*base, "--grain-boundary", "6", "0.1"], capsys)
    assert status == 2
    line = one_error_line(err)
    assert "6 um" in line and "smallest particle radius 5.5 um" in line
    with pytest.raises(InputError, match="thicker than the smallest particle radius"):
        refdem.effective_conductivity(packing, conductivity=9.8e5, grain_boundary=refdem.GrainBoundary(
            thickness=6e-6, factor=0.1))
    help_text = refdem.cli.build_parser()._subparsers._group_actions[0].choices[
        "conductivity"].format_help()
    assert "thickness in the file's length unit" in " ".join(help_text.split())
    # --axis all reads THICKNESS in the same unit (it was taken in metres there) and
    # refuses the same layers; the tensor API refuses them too.
    status, out, _ = run([*base, "--axis", "all", "--grain-boundary", "0.2", "0.1"], capsys)
    assert status == 0
    facts = json.loads(out)
    assert_allclose(facts["grain_boundary"]["thickness"], 0.2e-6, rtol=1e-15)
    tensor = refdem.conductivity_tensor(packing, conductivity=9.8e5, solver="direct",
                                        grain_boundary=refdem.GrainBoundary(thickness=0.2e-6,
                                                                            factor=0.1))
    assert_allclose([facts["tensor"][i][i] for i in range(3)], np.diag(tensor.tensor),
                    rtol=SAME_RTOL)
    assert_allclose(tensor.tensor[2, 2], api.value, rtol=SAME_RTOL)
    status, _, err = run([*base, "--axis", "all", "--grain-boundary", "6", "0.1"], capsys)
    assert status == 2 and "smallest particle radius 5.5 um" in one_error_line(err)
    with pytest.raises(InputError, match="thicker than the smallest particle radius"):
        refdem.conductivity_tensor(packing, conductivity=9.8e5, grain_boundary=refdem.GrainBoundary(
            thickness=6e-6, factor=0.1))


def test_length_unit_text_goes_to_the_io_rule(tmp_path, capsys):
    path, _ = cube_csv(tmp_path)
    values = []
    for unit in ("um", "1e-6"):
        status, out, _ = run(["conductivity", path, "--length-unit", unit, "--json",
                              "--solver", "direct"], capsys)
        assert status == 0
        values.append(json.loads(out)["value"])
    assert values[0] == values[1]
    status, _, err = run(["conductivity", path, "--length-unit", "1_0e-6"], capsys)
    assert status == 2 and "unknown length_unit '1_0e-6'" in one_error_line(err)


def test_plausibility_warnings_reach_stderr_and_json(tmp_path, capsys):
    # micrometre numbers read as metres: radii of 5.5 m
    path, _ = cube_csv(tmp_path)
    status, out, err = run(["conductivity", path, "--json", "--solver", "direct"], capsys)
    assert status == 0
    expected = refdem.io.plausibility_warnings(refdem.io.read_packing(path))
    assert expected and all(f"refdem: warning: {line}" in err for line in expected)
    assert set(expected) <= set(json.loads(out)["warnings"])


# --------------------------------------------------------------------------- frames


def two_frame_dump(tmp_path):
    path = tmp_path / "two.dump"
    frames = []
    for step, shift in ((100, 0.0), (200, 0.05)):
        frames.append(f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS ff ff ff\n"
                      f"-1 1\n-1 1\n-1 {4.6 + shift}\nITEM: ATOMS id x y z radius\n"
                      f"1 0 0 0 1\n2 0 0 {1.8 + shift} 1\n3 0 0 {3.6 + shift} 1\n")
    path.write_text("".join(frames))
    return path


def test_frames_by_timestep_and_by_index(tmp_path, capsys):
    path = two_frame_dump(tmp_path)
    before = digest(path)
    status, _, err = run(["conductivity", path], capsys)
    assert status == 2 and "100" in one_error_line(err) and "200" in one_error_line(err)
    by_index = run(["conductivity", path, "--frame", "-1", "--json", "--solver", "direct"], capsys)
    by_step = run(["conductivity", path, "--timestep", "200", "--json", "--solver", "direct"],
                  capsys)
    api = refdem.effective_conductivity(refdem.io.read_lammps_dump(path, frame=1),
                                        conductivity=9.8e5, solver="direct")
    for status, out, _ in (by_index, by_step):
        assert status == 0
        assert_allclose(json.loads(out)["value"], api.value, rtol=SAME_RTOL)
    with pytest.raises(SystemExit) as exited:
        main(["conductivity", str(path), "--frame", "0", "--timestep", "100"])
    assert exited.value.code == 2
    assert "not allowed with argument" in capsys.readouterr().err
    help_text = refdem.cli.build_parser()._subparsers._group_actions[0].choices[
        "conductivity"].format_help()
    assert "several frames needs --timestep or --frame" in " ".join(help_text.split())
    assert digest(path) == before


def test_timestep_on_a_file_without_timesteps(tmp_path, capsys):
    path, _ = cube_csv(tmp_path)
    status, _, err = run(["conductivity", path, "--timestep", "5"], capsys)
    assert status == 2
    line = one_error_line(err)
    assert "cube.csv" in line and "timestep" in line and "LAMMPS/LIGGGHTS dump" in line
    status, _, err = run(["conductivity", "--frame", "0"], capsys)
    assert status == 2 and "give the dump file" in one_error_line(err)
    with pytest.raises(SystemExit):
        main(["conductivity", str(path), "--timestep", "1_0"])
    assert "'1_0' is not an integer" in capsys.readouterr().err


# --------------------------------------------------------------------------- numbers


def test_negative_numbers_in_scientific_notation_are_values(capsys):
    positive = run(["conductivity", "--voltage", "3.5e-5", "--json", "--solver", "direct"], capsys)
    negative = run(["conductivity", "--voltage", "-3.5e-5", "--json", "--solver", "direct"],
                   capsys)
    assert positive[0] == negative[0] == 0
    a, b = json.loads(positive[1]), json.loads(negative[1])
    assert b["voltage"] == -3.5e-5
    assert_allclose(b["value"], a["value"], rtol=SAME_RTOL)
    assert_allclose(b["current"], -a["current"], rtol=SAME_RTOL)


@pytest.mark.parametrize("option, value, message", [
    ("--voltage", "1e-320", "|voltage| must lie in"),
    ("--voltage", "0", "voltage must be finite and non-zero"),
    ("--conductivity", "-1", "conductivity"),
    ("--rtol", "5", "rtol must be a number in (0, 1)"),
])
def test_bad_numbers_give_one_line(option, value, message, capsys):
    status, out, err = run(["conductivity", option, value], capsys)
    assert status == 2 and out == ""
    assert message in one_error_line(err)


@pytest.mark.parametrize("value", ["1_0", "nan", "inf", "1,5", "0x10"])
def test_numbers_follow_the_file_grammar(value, capsys):
    with pytest.raises(SystemExit) as exited:
        main(["conductivity", "--voltage", value])
    assert exited.value.code == 2
    err = capsys.readouterr().err
    assert "argument --voltage:" in err and "Traceback" not in err


def test_direct_cholmod_without_scikit_sparse_is_one_line(capsys, monkeypatch):
    monkeypatch.setattr(refdem.solvers.direct, "has_cholmod", lambda: False)
    status, out, err = run(["conductivity", "--solver", "direct-cholmod"], capsys)
    assert status == 2 and out == ""
    assert "needs scikit-sparse" in one_error_line(err)


@pytest.mark.parametrize("bad", [{"voltage": "1"}, {"conductivity": True},
                                 {"max_iterations": -5}, {"solver": "fast"}])
def test_api_arguments_are_typed(bad):
    options = {"conductivity": 9.8e5, **bad}
    with pytest.raises(InputError):
        refdem.effective_conductivity(demo_packing(), **options)


# --------------------------------------------------------------------------- outputs


def test_broken_pipe_ends_quietly():
    code = ("import sys; from refdem.cli import main; sys.exit(main(['conductivity']))")
    env = dict(os.environ, PYTHONPATH=ROOT)
    with subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                          stderr=subprocess.PIPE, env=env) as process:
        # The reader goes away before refdem writes anything (refdem ... | true): every
        # write then fails.  (Reading a few bytes first, as `head -c` would, was a race:
        # the whole output fits the pipe, and a busy machine let refdem finish writing
        # before the reader closed.)
        process.stdout.close()
        status = process.wait(timeout=300)
        err = process.stderr.read().decode()
    assert status == 141, err
    assert "Traceback" not in err and "BrokenPipeError" not in err


def test_export_checks_targets_before_loading(tmp_path, capsys):
    missing = tmp_path / "no_such_input.csv"
    status, _, err = run(["export", missing, "--vtu", tmp_path / "no_folder" / "x.vtu"], capsys)
    assert status == 2 and "the folder" in one_error_line(err)  # the target, not the input
    status, _, err = run(["export", "--vtu", tmp_path / "x", "--spice", tmp_path / "x"], capsys)
    assert status == 2 and "are the same file" in one_error_line(err)
    assert not (tmp_path / "x").exists()
    path, _ = cube_csv(tmp_path)
    status, _, err = run(["export", path, "--length-unit", "um", "--vtu", path, "--overwrite"],
                         capsys)
    assert status == 2 and "never modifies its inputs" in one_error_line(err)


def test_export_is_all_or_nothing(tmp_path, capsys, monkeypatch):
    vtu, spice = tmp_path / "out.vtu", tmp_path / "out.cir"

    def failing_spice(*args, **kwargs):
        raise OutputError("cannot write out.cir: No space left on device (simulated)")

    monkeypatch.setattr(refdem.io, "write_spice", failing_spice)
    status, _, err = run(["export", "--vtu", vtu, "--spice", spice], capsys)
    assert status == 2 and "No space left" in one_error_line(err)
    assert sorted(os.listdir(tmp_path)) == []  # neither file, no temporary left
    monkeypatch.undo()
    vtu.write_text("keep me")
    before = os.stat(vtu)
    status, _, err = run(["export", "--vtu", vtu, "--spice", spice], capsys)
    assert status == 2 and "already exists" in one_error_line(err)
    after = os.stat(vtu)
    assert (after.st_ino, after.st_mtime_ns) == (before.st_ino, before.st_mtime_ns)
    assert vtu.read_text() == "keep me" and not spice.exists()
    status, out, _ = run(["export", "--vtu", vtu, "--spice", spice, "--overwrite"], capsys)
    assert status == 0 and f"wrote {vtu}" in out and spice.stat().st_size > 0


# --------------------------------------------------------------------------- refdem paper


def test_paper_checks_its_folder_before_the_study(tmp_path, capsys, fake_study):
    taken = tmp_path / "taken"
    taken.mkdir()
    (taken / "summary.json").write_text("{}")
    (tmp_path / "plain").write_text("a file")
    for out, message in ((taken, "already holds summary.json"),
                         (tmp_path / "plain", "is not a folder"),
                         (tmp_path / "missing" / "study", "does not exist")):
        status, _, err = run(["paper", "--out", out], capsys)
        assert status == 2 and message in one_error_line(err)
    assert fake_study == []  # refused before any work
    assert (taken / "summary.json").read_text() == "{}"


def test_paper_writes_a_complete_folder_and_flags_impossible_values(tmp_path, capsys, fake_study,
                                                                    tiny_study):
    out = tmp_path / "study"
    status, stdout, err = run(["paper", "--out", out], capsys)
    assert status == 0 and fake_study == [1]
    assert sorted(os.listdir(out)) == sorted(paper_report.STUDY_FILES)
    assert not [name for name in os.listdir(tmp_path) if name.startswith(".")]  # no temp, no lock
    data = json.loads((out / "summary.json").read_text())
    flagged = paper_report.study_warnings(tiny_study)
    assert data["warnings"] == flagged  # every value in the files ...
    printed = [line for line in err.splitlines() if line.startswith("refdem: warning: ")]
    # ... one printed line per model above a bound (issue 21, item 3)
    assert printed == [f"refdem: warning: {line}" for line in paper_report.warning_lines(tiny_study)]
    assert 0 < len(printed) <= len(tiny_study.models) and flagged
    # the bound of each sample by hand, at the porosity of the modelled solid (the union
    # and the constant-volume fills; tests/test_solid_porosity.py checks it)
    for s, solid, entry in zip(tiny_study.samples, tiny_study.solids, data["samples"], strict=True):
        p, se = solid.value, solid.error
        assert entry["porosity_solid"] == p and solid.value < solid.union
        low = p - 3 * se
        assert_allclose(entry["hashin_shtrikman_upper"], 9.8e5 * 2 * (1 - low) / (2 + low),
                        rtol=1e-12)
        above = s.kappa_no_gb > entry["hashin_shtrikman_upper"]
        assert entry["above_hashin_shtrikman"]["no_gb"] == above
        assert (f"{s.kappa_no_gb:.4g}*" in stdout) == above
    # the other models (multicontact) are held to the same bounds, flags and warnings
    assert len(tiny_study.models) == len(data["models"]) >= 2
    for model, entry in zip(tiny_study.models[1:], data["models"][1:], strict=True):
        for s, row, sample in zip(model.samples, entry["samples"], data["samples"], strict=True):
            assert row["hashin_shtrikman_upper"] == sample["hashin_shtrikman_upper"]
            above = s.kappa_no_gb > sample["hashin_shtrikman_upper"]
            assert row["above_hashin_shtrikman"]["no_gb"] == above
            assert any(line.startswith(f"{model.particle_law} model, sample {s.sample}, no grain")
                       for line in flagged) == (above or s.kappa_no_gb > 9.8e5)


def test_paper_flags_the_dense_snapshots_in_its_headline(capsys):
    """The paper's own model exceeds the bounds on the bundled snapshots (docs/paper.md)."""
    from refdem.samples.snapshots import paper_snapshots

    snapshots = paper_snapshots()
    densest = refdem.prepare(snapshots[3]).effective_conductivity(conductivity=9.8e5)
    assert densest.warnings and densest.value > 9.8e5
    assert any("bulk conductivity" in line for line in densest.warnings)
    text = str(densest)
    assert "WARNING" in text and "Hashin-Shtrikman" in text


def test_the_multicontact_model_is_flagged_on_constant_volume_necks():
    """The multicontact model on the paper's necks (constant volume, correction) exceeds the
    Hashin-Shtrikman bound of snapshot 3 even at the table's sum-of-spheres porosity, the most
    generous one (docs/paper.md, Plausibility): it must carry the warning, not hide it."""
    from refdem.samples.snapshots import paper_snapshots

    scene = refdem.prepare(paper_snapshots()[2])
    result = scene.effective_conductivity(conductivity=9.8e5, particle_law="multicontact")
    generous = 9.8e5 * 2 * (1 - 0.106) / (2 + 0.106)  # Table 1's porosity of sample 3
    assert result.value > generous
    assert any("Hashin-Shtrikman" in line for line in result.warnings)
    # on the union's own (geometric) necks, where it was validated, it stays below
    union = refdem.prepare(paper_snapshots()[2], neck="geometric").effective_conductivity(
        conductivity=9.8e5, particle_law="multicontact")
    assert not union.warnings


def test_conductivity_warns_above_the_bounds(tmp_path, capsys):
    from refdem.samples.snapshots import paper_snapshots

    path = tmp_path / "dense.npz"
    refdem.io.write_npz(path, paper_snapshots()[3])
    status, out, err = run(["conductivity", path, "--json"], capsys)
    assert status == 0
    facts = json.loads(out)
    api = refdem.effective_conductivity(refdem.io.read_npz(path), conductivity=9.8e5)
    assert list(api.warnings) == [w for w in facts["warnings"] if w.startswith("kappa_eff")]
    assert len(api.warnings) == 2  # above Hashin-Shtrikman (and parallel), above bulk
    for line in api.warnings:
        assert f"refdem: warning: {line}" in err
    assert facts["bounds"]["bulk"] == 9.8e5 and facts["value"] > 9.8e5


def test_paper_refuses_a_second_run_into_the_same_folder(tmp_path, capsys, fake_study):
    out = tmp_path / "study"
    lock = tmp_path / ".study.lock"
    lock.write_text(f"{socket.gethostname()} {os.getppid()}\n")  # a live process
    status, _, err = run(["paper", "--out", out], capsys)
    assert status == 2 and "another refdem paper run" in one_error_line(err)
    assert fake_study == [] and not out.exists() and lock.exists()
    # a lock whose process is gone is taken over
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    lock.write_text(f"{socket.gethostname()} {dead.pid}\n")
    status, _, _ = run(["paper", "--out", out], capsys)
    assert status == 0 and not lock.exists() and (out / "summary.json").exists()


def test_an_interrupted_paper_run_leaves_no_folder_and_keeps_an_old_one(tmp_path, tiny_study,
                                                                        monkeypatch):
    def broken_figures(study, folder):
        (folder / paper_report.FIGURES[0]).write_bytes(b"\x89PNG half")
        raise KeyboardInterrupt

    monkeypatch.setattr(figures, "draw", broken_figures)
    out = tmp_path / "study"
    with pytest.raises(KeyboardInterrupt):
        paper_report.write(tiny_study, out)
    assert os.listdir(tmp_path) == []
    monkeypatch.undo()
    paper_report.write(tiny_study, out)
    (out / "notes.txt").write_text("mine")
    old = {name: digest(out / name) for name in paper_report.STUDY_FILES}
    monkeypatch.setattr(figures, "draw", broken_figures)
    with pytest.raises(KeyboardInterrupt):
        paper_report.write(tiny_study, out, overwrite=True)
    assert {name: digest(out / name) for name in paper_report.STUDY_FILES} == old
    assert (out / "notes.txt").read_text() == "mine"
    assert sorted(os.listdir(tmp_path)) == ["study"]
