"""Trustworthy files (issue 10): ambiguous or damaged inputs are refused where they go wrong.

Every test writes its own small inputs in tmp_path and checks the error's type,
that its message names the file (and the line and column where there is one),
its ``path``/``line``/``column`` attributes, and that the inputs are unchanged.
The catalogue of these cases is docs/reliability.md.
"""

from __future__ import annotations

import gzip
import io as pyio
import os
import stat
import threading
import warnings
import zipfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_array_equal

import refdem
from refdem import io
from refdem.errors import (
    EmptyPackingError,
    FileFormatError,
    InputError,
    LengthRangeError,
    NonFiniteError,
    OutputError,
    OutputExistsError,
    RadiusError,
    RefdemError,
    ShapeError,
)
from refdem.geometry.packing import MAX_LENGTH, MIN_LENGTH, Box, Cylinder, Packing
from refdem.io._text import decimal_or_none


def refused(error, call, path, *, line=None, column=None, match=None):
    """Run ``call``, expect ``error`` located at ``line``/``column`` of ``path``; return it."""
    with pytest.raises(error, match=match) as caught:
        call()
    exc = caught.value
    assert str(path) in str(exc), f"the message does not name the file: {exc}"
    assert "\n" not in str(exc), "a one-line message"
    if isinstance(exc, InputError):
        assert exc.path == str(path)
        if line is not None:
            assert (exc.line, exc.column) == (line, column), str(exc)
            assert f"line {line}, column {column}:" in str(exc)
    return exc


DUMP = ("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS pp pp ff\n"
        "0 1\n0 1\n0 1\nITEM: ATOMS {columns}\n{rows}")
ROWS = "1 0.5 0.5 0.5 0.1\n2 0.5 0.5 0.68 0.1\n"


def dump(step=10, columns="id x y z radius", rows=ROWS):
    return DUMP.format(step=step, columns=columns, rows=rows)


# --------------------------------------------------------------------------- ambiguous files

AMBIGUOUS = [
    # (name, text, error, line, column, message)
    ("repeated_name.csv", "x,y,z,r,r\n0,0,0,1,2\n", FileFormatError, 1, 9,
     r"the column name 'r' appears twice \(also at column 7\)"),
    ("repeated_case.csv", "x,y,z,R,r\n0,0,0,1,2\n", FileFormatError, 1, 9, r"'r' appears twice"),
    ("repeated_axis.csv", "x,y,z,x,r\n0,0,0,5,1\n", FileFormatError, 1, 7, r"'x' appears twice"),
    ("repeated_name.dump", dump(columns="id x y z radius radius",
                                rows="1 0.5 0.5 0.5 0.1 0.2\n2 0.5 0.5 0.68 0.1 0.2\n"),
     FileFormatError, 9, 29, r"timestep 10: the column name 'radius' appears twice"),
    ("repeated_step.dump", dump() + dump(), FileFormatError, 13, 1,
     r"timestep 10 appears twice \(also in the frame whose 'ITEM: TIMESTEP' is at line 1\)"),
    ("cut.csv", "x,y,z,r\n0,0,0,1.5\n3,0,0,1.", FileFormatError, 3, 9,
     r"the file ends inside this line, without a newline, so its last value '1.' may be cut"),
    ("cut_digit.csv", "x,y,z,r\n0,0,0,1.5\n3,0,0,1", FileFormatError, 3, 8,
     r"last value '1' may be cut off"),
    ("cut.txt", "#format x_y_z_r\n0 0 0 1\n1 0 0 1.2e-0", FileFormatError, 3, 13,
     r"last value '1.2e-0' may be cut off"),
    ("underscore.csv", "x,y,z,r\n0,0,0,1\n1_0,0,0,1\n", FileFormatError, 3, 1,
     r"'1_0' in column 'x' is not a number \(digit separators '_' are not accepted\)"),
    ("underscore.txt", "#format x_y_z_r\n0 0 0 1_0\n", FileFormatError, 2, 7,
     r"'1_0' in column 'r' is not a number"),
    ("underscore.dump", dump(rows="1 0.5 0.5 0.5 0.1\n2 0.5 0.5 6_8 0.1\n"), FileFormatError,
     11, 11, r"'6_8' in column 'z'"),
    ("underscore_step.dump", dump(step="1_0"), FileFormatError, 2, 1,
     r"'ITEM: TIMESTEP' needs an integer, found '1_0'"),
    ("underscore_box.dump", dump().replace("0 1\n0 1\n0 1\n", "0 1\n0 1\n0 1_0\n"),
     FileFormatError, 8, 3, r"'1_0' in column 'hi'"),
    ("arabic_digit.csv", "x,y,z,r\n0,0,0,\u0661\n", FileFormatError, 2, 7,
     r"in column 'r' is not a number \(it holds non-ASCII characters\)"),
    ("decimal_comma.txt", "#format x_y_z_r\n0 0 0 1,5\n", FileFormatError, 2, 7,
     r"'1,5' in column 'r' is not a number \(a decimal comma\? write a point\)"),
    ("fortran.txt", "#format x_y_z_r\n0 0 0 1.5D-3\n", FileFormatError, 2, 7,
     r"a Fortran 'D' exponent"),
    ("format_too_few.txt", "#format x_y_z_r_matId\n0 0 0 1\n1 0 0 1\n", FileFormatError, 2, 8,
     r"'#format x_y_z_r_matId' \(line 1\) names 5 columns \(x y z r matId\), but this row has 4"),
    ("format_too_many.txt", "#format x_y_z_r\n0 0 0 1 7\n", FileFormatError, 2, 9,
     r"names 4 columns \(x y z r\), but this row has 5 values"),
    ("attrs_ragged.txt", "#format x_y_z_r_attrs\n0 0 0 1 5\n1 0 0 1\n", FileFormatError, 3, 8,
     r"the first data row \(line 2\) has 5 values"),
    ("sizes_disagree.csv", "x,y,z,r,d\n0,0,0,1,2\n3,0,0,1,3\n", FileFormatError, 3, 9,
     r"two size columns disagree: 'r' = '1' gives the radius 1 m, 'd' = '3' gives 1.5 m"),
    ("two_radii.dump", dump(columns="id x y z radius diameter",
                            rows="1 0.5 0.5 0.5 0.1 0.2\n2 0.5 0.5 0.68 0.1 0.3\n"),
     FileFormatError, 11, 20, r"two size columns disagree: 'radius' = '0.1'"),
    ("float_id.dump", dump(rows="1 0.5 0.5 0.5 0.1\n2.5 0.5 0.5 0.68 0.1\n"), FileFormatError,
     11, 1, r"the atom id '2.5' is not an integer"),
    ("float_id.txt", "#format id_x_y_z_r_matId\n1 0 0 0 1 0\n2.5 3 0 0 1 0\n", FileFormatError,
     3, 1, r"the id '2.5' is not an integer"),
    ("repeated_id.dump", dump(rows="4 0.5 0.5 0.5 0.1\n4 0.5 0.5 0.68 0.1\n"), FileFormatError,
     11, 1, r"atom id 4 appears twice \(also at line 10\)"),
    ("nan_radius.csv", "x,y,z,r\n0,0,0,1\n3,0,0,nan\n", NonFiniteError, 3, 7,
     r"'nan' in column 'r': the radius nan m is not finite"),
    ("inf_centre.txt", "#format x_y_z_r\n0 0 0 1\n1 0 -inf 1\n", NonFiniteError, 3, 5,
     r"'-inf' in column 'z': the coordinate z -inf m is not finite"),
    ("overflow.csv", "x,y,z,r\n1e400,0,0,1\n", NonFiniteError, 2, 1,
     r"'1e400' in column 'x': the coordinate x inf m is not finite"),
    ("negative_radius.dump", dump(rows="1 0.5 0.5 0.5 0.1\n2 0.5 0.5 0.68 -0.1\n"), RadiusError,
     11, 16, r"'-0.1' in column 'radius': the radius -0.1 m is <= 0"),
    ("negative_diameter.csv", "x,y,z,d\n0,0,0,2\n0,0,1,-1\n0,0,2,-1\n", RadiusError, 3, 7,
     r"'-1' in column 'd': the radius -0.5 m is <= 0 \(and 1 more row\(s\) like it\)"),
    ("far.csv", "x,y,z,r\n0,0,0,1\n1e300,0,0,1\n", LengthRangeError, 3, 1,
     r"'1e300' in column 'x': the coordinate x 1e\+300 m lies beyond the representable bound "
     r"\|x\| <= MAX_LENGTH = 1e\+100 m"),
    ("tiny.txt", "#format x_y_z_r\n0 0 0 1e-200\n", LengthRangeError, 2, 7,
     r"the radius 1e-200 m lies outside the representable range"),
    ("header_only.csv", "# spheres\nx,y,z,r\n", EmptyPackingError, 2, None,
     r"line 2: the header is not followed by any data row"),
    ("header_only.txt", "#format x_y_z_r\n# no rows\n", EmptyPackingError, 1, None,
     r"line 1: '#format x_y_z_r' is not followed by any data row"),
    ("nul.csv", "x,y,z,r\n0,0,0,1\n\0\0\0\0", FileFormatError, 3, 1,
     r"a NUL byte; this is a binary file, or a damaged one"),
    ("latin1.csv", "x,y,z,r (\xb5m)\n0,0,0,1\n".encode("latin-1"), FileFormatError, 1, 10,
     r"byte 0xb5 is not UTF-8 text; save the file as UTF-8"),
    ("comma_yade.txt", "x,y,z,r\n0,0,0,1\n", FileFormatError, 1, 1,
     r"this looks like a CSV table: pass format='csv'"),
]


def read(path: Path):
    """Read as a user would; dumps with every frame."""
    return io.read_lammps_dump_frames(path) if path.suffix == ".dump" else io.read_packing(path)


@pytest.mark.parametrize(("name", "content", "error", "line", "column", "match"), AMBIGUOUS,
                         ids=[case[0] for case in AMBIGUOUS])
def test_ambiguous_or_damaged_file_is_refused_at_its_line(make, capfd, name, content, error, line,
                                                          column, match):
    path = make(name, content)
    exc = refused(error, lambda: read(path), path, match=match)
    assert exc.line == line
    if column is not None:
        assert exc.column == column
        assert f"line {line}, column {column}:" in str(exc)
    assert capfd.readouterr() == ("", "")  # the library prints nothing


@pytest.mark.parametrize("name", ["empty.csv", "empty.txt", "empty.dump", "empty.vtu",
                                  "empty.npz", "blank.csv"])
def test_empty_file(make, name):
    path = make(name, "   \n\n" if name.startswith("blank") else "")
    refused(FileFormatError, lambda: io.read_packing(path), path, match="empty")


def test_cut_off_last_frame_keeps_the_earlier_ones(make):
    path = make("killed.dump", dump(step=10) + dump(step=20)[:-4])
    frames = io.dump_frames(path)
    assert [(f.index, f.timestep, f.atoms, f.line) for f in frames] == [(0, 10, 2, 1),
                                                                        (1, 20, 2, 12)]
    assert frames[0].problem is None
    assert "may be cut off: line 22, column 16" in frames[1].problem
    assert io.read_lammps_dump(path, frame=0).metadata["timestep"] == 10
    refused(FileFormatError, lambda: io.read_lammps_dump(path, frame=-1), path,
            match=r"timestep 20 \(frame 1\) may be cut off")


def test_complete_files_without_these_problems_still_read(make):
    # the same contents with a final newline, agreeing size columns, integral float ids
    packing = io.read_packing(make("ok.csv", "x,y,z,r,diameter\n0,0,0,1,2.00001\n"))
    assert_array_equal(packing.radii, [1.0])
    frames = io.read_lammps_dump_frames(make("ok.dump", dump(step=10) + dump(step=5)))
    assert [f.metadata["timestep"] for f in frames] == [10, 5]  # decreasing is not ambiguous
    packing = io.read_packing(make("ok.txt", "#format id_x_y_z_r_matId\n7.0 0 0 0 1 0\n"))
    assert_array_equal(packing.metadata["ids"], [7])


@settings(derandomize=True, max_examples=300, deadline=None)
@given(st.text(alphabet="0123456789eE+-.", min_size=1, max_size=8))
def test_fast_path_accepts_exactly_the_strict_grammar(token):
    # parse_table trusts numpy.loadtxt only for lines made of these characters: it must
    # accept exactly the tokens the strict grammar accepts, with the same value.
    try:
        fast = float(np.loadtxt([token], comments=None, ndmin=2, dtype=float)[0, 0])
    except (ValueError, IndexError):  # IndexError: an empty line gives no column
        fast = None
    strict = decimal_or_none(token)
    assert fast == strict


def test_slow_and_fast_paths_agree(make):
    rows = "".join(f"{k * 1.5e-6!r},{-k * 2e-7!r},{k:.3e},{1e-6 + k * 1e-9!r}\n"
                   for k in range(50))
    fast = io.read_csv(make("fast.csv", "x,y,z,r\n" + rows))
    slow = io.read_csv(make("slow.csv", "x,y,z,r,name\n" + rows.replace("\n", ",grain\n")))
    assert_array_equal(fast.centers, slow.centers)
    assert_array_equal(fast.radii, slow.radii)


@pytest.mark.parametrize("text, value", [("1", 1.0), (" -2.5 ", -2.5), (".5", 0.5), ("3.", 3.0),
                                         ("+4E+05", 4e5), ("1e-6", 1e-6), ("NaN", None),
                                         ("-inf", -np.inf)])
def test_parse_decimal_accepts(text, value):
    result = io.parse_decimal(text)
    assert np.isnan(result) if value is None else result == value


@pytest.mark.parametrize("text", ["1_0", "0x10", "\u0661", "1,5", "1d5", "", "e5", "1e", "--1",
                                  "1 2", "\u00a01"])
def test_parse_decimal_refuses(text):
    with pytest.raises(InputError, match="is not a plain decimal number"):
        io.parse_decimal(text)


def test_length_unit_text_is_strict():
    assert io.length_unit_factor("1e-6") == 1e-6
    assert io.length_unit_factor("um") == 1e-6
    for text in ("1_0e-6", "1e-6m", "inch"):
        with pytest.raises(InputError, match="length_unit"):
            io.length_unit_factor(text)


# --------------------------------------------------------------------------- binary inputs


def test_compressed_text_is_named(make):
    path = make("spheres.csv", gzip.compress(b"x,y,z,r\n0,0,0,1\n"))
    refused(FileFormatError, lambda: io.read_csv(path), path,
            match=r"is a gzip-compressed file; decompress it first \(gunzip\), not a text file")


def test_devices_are_not_read():
    # a device would be read forever (/dev/zero) or block; it is refused from its stat
    for reader in (io.read_csv, io.read_npz, io.read_vtk, io.read_lammps_dump):
        with pytest.raises(FileFormatError, match=r"cannot read /dev/zero: it is a device"):
            reader("/dev/zero")


def test_a_pipe_is_read_as_text(tmp_path):
    fifo = tmp_path / "spheres.csv"
    os.mkfifo(fifo)

    def feed():
        with open(fifo, "w") as handle:
            handle.write("x,y,z,r\n0,0,0,1e-6\n")

    writer = threading.Thread(target=feed)
    writer.start()
    packing = io.read_csv(fifo)
    writer.join()
    assert_array_equal(packing.radii, [1e-6])
    for reader in (io.read_npz, io.read_vtk):  # a zip and meshio need a regular file
        with pytest.raises(FileFormatError, match=r"it is a pipe \(this format needs a regular"):
            reader(fifo)


def test_vtu_radius_arrays_must_be_unambiguous(tmp_path):
    import meshio

    def vtu(name, **arrays):
        path = tmp_path / name
        meshio.Mesh(np.array([[0, 0, 0], [0, 0, 1.8e-6]]), [("vertex", np.array([[0], [1]]))],
                    point_data=arrays).write(path)
        return path

    ones = np.full(2, 1e-6)
    path = vtu("case.vtu", radius=ones, Radius=2 * ones)
    refused(FileFormatError, lambda: io.read_vtk(path), path,
            match=r"point-data arrays \['radius', 'Radius'\] differ only in case; pass "
                  r"radius_name=")
    assert_array_equal(io.read_vtk(path, radius_name="Radius").radii, 2 * ones)
    path = vtu("disagree.vtu", radius=ones, diameter=np.array([2e-6, 3e-6]))
    refused(FileFormatError, lambda: io.read_vtk(path), path,
            match=r"'radius' and 'diameter' disagree at point 1: radius 1e-06 m against 1.5e-06")
    assert_array_equal(io.read_vtk(vtu("agree.vtu", radius=ones, diameter=2 * ones)).radii, ones)


@pytest.mark.parametrize("path", [3, None, b"", "", True])
def test_paths_that_are_not_paths(path):
    with pytest.raises(InputError, match="path"):
        io.read_csv(path)


# --------------------------------------------------------------------------- npz


def archive(**replace) -> bytes:
    """The bytes of a valid refdem archive with some arrays replaced (or dropped: None)."""
    arrays = {"refdem_version": np.array(1), "centers": np.array([[0, 0, 0], [0, 0, 1.8e-6]]),
              "radii": np.array([1e-6, 1e-6]), "domain_kind": np.array("none"),
              "domain": np.zeros(0), "metadata": np.array("{}")}
    arrays.update(replace)
    buffer = pyio.BytesIO()
    np.savez_compressed(buffer, **{k: v for k, v in arrays.items() if v is not None})
    return buffer.getvalue()


def zip_of(members: list[tuple[str, bytes]]) -> bytes:
    buffer = pyio.BytesIO()
    with zipfile.ZipFile(buffer, "w") as handle, warnings.catch_warnings():
        warnings.simplefilter("ignore")  # zipfile warns about the repeated names we want
        for name, data in members:
            handle.writestr(name, data)
    return buffer.getvalue()


def npy(array: np.ndarray) -> bytes:
    buffer = pyio.BytesIO()
    np.save(buffer, array, allow_pickle=True)
    return buffer.getvalue()


def damaged_crc() -> bytes:
    data = bytearray(archive())
    with zipfile.ZipFile(pyio.BytesIO(bytes(data))) as handle:
        info = handle.getinfo("radii.npy")
    offset = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[offset + info.compress_size // 2] ^= 0xFF
    return bytes(data)


def huge_header() -> bytes:
    header = pyio.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (10**11, 3)})
    members = [(f"{name}.npy", npy(value)) for name, value in
               [("refdem_version", np.array(1)), ("radii", np.ones(2)),
                ("domain_kind", np.array("none")), ("domain", np.zeros(0)),
                ("metadata", np.array("{}"))]]
    return zip_of([*members, ("centers.npy", header.getvalue() + bytes(48))])


NPZ = [
    ("truncated", archive()[:300], r"not a readable \.npz \(zip\) archive"),
    ("tail_cut", archive()[:-10], r"not a readable \.npz \(zip\) archive"),
    ("crc", damaged_crc(), r"array 'radii' cannot be read: damaged archive \(.*CRC"),
    ("strings", archive(centers=np.array([["0", "0", "0"]])), r"'centers' has dtype <U1"),
    ("integers", archive(centers=np.zeros((2, 3), dtype=np.int64)), r"'centers' has dtype int64"),
    ("booleans", archive(radii=np.ones(2, dtype=bool)), r"'radii' has dtype bool"),
    ("complex", archive(radii=np.ones(2, dtype=complex)), r"'radii' has dtype complex128"),
    ("shape", archive(centers=np.zeros((2, 2))), r"'centers' has shape \(2, 2\)"),
    ("version_shape", archive(refdem_version=np.array([1, 2])), r"'refdem_version' has shape"),
    ("version", archive(refdem_version=np.array(7)), r"archive version 7, this refdem reads 1"),
    ("object", archive(radii=np.array([1e-6, 1e-6], dtype=object)),
     r"'radii' has dtype object; object, structured and sub-array dtypes are never loaded"),
    ("missing", archive(domain=None), r"missing arrays \['domain'\]"),
    ("metadata_list", archive(metadata=np.array("[1, 2]")), r"metadata must be a JSON object"),
    ("metadata_json", archive(metadata=np.array("{nope")), r"metadata is not valid JSON"),
    ("domain", archive(domain_kind=np.array("sphere")), r"unknown domain 'sphere'"),
    ("pickle", __import__("pickle").dumps({"centers": 1}), r"not a readable \.npz"),
    ("npy", npy(np.zeros((2, 3))), r"not a readable \.npz"),
    ("huge_header", huge_header(),
     r"'centers': its header declares \(100000000000, 3\) x 8 bytes but the archive holds 48"),
    ("twice", zip_of([("radii.npy", npy(np.ones(2))), ("radii.npy", npy(np.ones(2)))]),
     r"holds the array 'radii' twice"),
    ("pickled_member", zip_of([(f"{k}.npy", npy(np.array([{"a": 1}], dtype=object)))
                               for k in ("refdem_version", "centers", "radii", "domain_kind",
                                         "domain", "metadata")]),
     r"'refdem_version' has dtype object"),
]


@pytest.mark.parametrize(("name", "content", "match"), NPZ, ids=[case[0] for case in NPZ])
def test_damaged_or_crafted_npz(make, monkeypatch, name, content, match):
    # numpy.load is never called, so nothing can be unpickled
    monkeypatch.setattr(np, "load", lambda *a, **k: pytest.fail("numpy.load was called"))
    path = make(f"{name}.npz", content)
    refused(FileFormatError, lambda: io.read_npz(path), path, match=match)


def test_npz_bad_values_keep_their_type(make):
    path = make("far.npz", archive(centers=np.array([[0, 0, 0], [0, 0, 1e300]])))
    refused(LengthRangeError, lambda: io.read_npz(path), path, match="index 1")
    path = make("box.npz", archive(domain_kind=np.array("box"),
                                   domain=np.array([0, 0, 0, 1, 1, -1.0])))
    refused(InputError, lambda: io.read_npz(path), path, match="invalid box domain")


def test_npz_round_trip_of_a_dump_with_ids(make, tmp_path):
    packing = io.read_lammps_dump(make("ids.dump", dump()))
    io.write_npz(tmp_path / "ids.npz", packing)
    back = io.read_npz(tmp_path / "ids.npz")
    assert_array_equal(back.centers, packing.centers)
    assert back.metadata["ids"] == [1, 2]  # through JSON: an array comes back as a list


# --------------------------------------------------------------------------- reader options


def test_timestep_on_a_file_without_timesteps(make):
    path = make("one.csv", "x,y,z,r\n0,0,0,1\n")
    refused(InputError, lambda: io.read_packing(path, timestep=5), path,
            match=r"the csv reader \(read_csv\) takes no option 'timestep' \(timestep and frame "
                  r"select a frame of a LAMMPS/LIGGGHTS dump; this file holds one packing\); "
                  r"its options: length_unit, domain")


def test_frame_by_index_through_read_packing(make):
    path = make("two.dump", dump(step=10) + dump(step=20))
    assert io.read_packing(path, frame=-1).metadata["timestep"] == 20
    refused(InputError, lambda: io.read_packing(path), path, match=r"holds 2 frames")
    refused(InputError, lambda: io.read_packing(path, frame=2), path,
            match=r"frame=2 is out of range \(-2..1\)")


# --------------------------------------------------------------------------- Packing boundary


@pytest.mark.parametrize("centers, radii, error, match", [
    ([[1e300, 0, 0]], [1.0], LengthRangeError, r"beyond the representable bound"),
    ([[0, 0, -2e100]], [1.0], LengthRangeError, r"index 0"),
    ([[0, 0, 0]], [1e-101], LengthRangeError, r"outside the representable range"),
    ([[0, 0, 0]], [2e100], LengthRangeError, r"outside the representable range"),
    ([["0", "0", "0"]], [1.0], InputError, r"centers must hold real numbers.*strings"),
    ([[True, False, True]], [1.0], InputError, r"booleans"),
    ([[0, 0, 0]], [1 + 0j], InputError, r"radii must hold real numbers.*complex"),
    (np.zeros((1, 3), dtype=object), [1.0], InputError, r"Python objects"),
    ([[0, 0, 0], [0, 0]], [1.0, 1.0], ShapeError, r"different lengths"),
    (None, [1.0], InputError, r"got None"),
])
def test_packing_refuses(centers, radii, error, match):
    with pytest.raises(error, match=match):
        Packing(centers, radii)


def test_largest_representable_packing_runs_without_overflow():
    # filterwarnings = error turns any overflow in the neighbour search into a failure
    big = Packing([[-MAX_LENGTH, 0, 0], [-MAX_LENGTH + 1.8 * MAX_LENGTH / 2, 0, 0]],
                  [MAX_LENGTH / 2, MAX_LENGTH / 2])
    assert len(refdem.find_contacts(big)) == 1
    assert np.isfinite(big.volume()) and np.isfinite(big.solid_volume())
    small = Packing([[0, 0, 0], [0, 0, 1.8 * MIN_LENGTH]], [MIN_LENGTH, MIN_LENGTH])
    assert len(refdem.find_contacts(small)) == 1
    assert small.solid_volume() > 0


@pytest.mark.parametrize("make_domain, match", [
    (lambda: Box([-1e300] * 3, [1e300] * 3), "beyond the representable bound"),
    (lambda: Box([0, 0, 0], [1, 1, 1e-200]), "extent along axis 2 1e-200 m lies outside"),
    (lambda: Cylinder(1e-200, 0, 1), "Cylinder radius 1e-200 m"),
    (lambda: Cylinder(1.0, 0, 1e200), "beyond the representable bound"),
    (lambda: Cylinder(True, 0, 1), "must be a real number, got True"),
    (lambda: Cylinder("1", 0, 1), "must be a real number, got '1'"),
    (lambda: Box("abc", [1, 1, 1]), "must be an array of real numbers"),
])
def test_domains_refuse(make_domain, match):
    with pytest.raises(InputError, match=match):
        make_domain()


def test_packing_methods_refuse_bad_arguments():
    packing = Packing([[0, 0, 0], [0, 0, 1.5]], [1.0, 1.0])
    with pytest.raises(InputError, match="subset index 5 is out of range for 2"):
        packing.subset([5])
    with pytest.raises(InputError, match="integers or a boolean mask"):
        packing.subset([0.5])
    with pytest.raises(ShapeError, match="boolean subset mask"):
        packing.subset([True])
    with pytest.raises(InputError, match="scale factor must be a real number"):
        packing.scaled("2")
    with pytest.raises(LengthRangeError):
        packing.scaled(1e300)
    with pytest.raises(InputError, match="samples must be an integer"):
        packing.union_porosity(samples=2.5)
    with pytest.raises(InputError, match="axis"):
        packing.bounds(True)
    with pytest.raises(InputError, match="metadata must be a mapping"):
        Packing([[0, 0, 0]], [1.0], None, [("a", 1)])


# --------------------------------------------------------------------------- plausibility


def lattice(n=6, spacing=2e-6, radius=1.05e-6) -> tuple[np.ndarray, np.ndarray]:
    """A simple-cubic lattice of lightly sintered spheres (overlap ratio 0.95)."""
    grid = np.stack(np.meshgrid(*[np.arange(n) * spacing] * 3, indexing="ij"), -1).reshape(-1, 3)
    return grid, np.full(grid.shape[0], radius)


def test_plausible_packings_give_no_warning():
    centers, radii = lattice()
    assert io.plausibility_warnings(Packing(centers, radii)) == []
    assert io.plausibility_warnings(refdem.data.demo_packing()) == []


def test_micrometres_read_as_metres(make):
    centers, radii = lattice()
    rows = "".join(f"{x * 1e6!r},{y * 1e6!r},{z * 1e6!r},{r * 1e6!r}\n"
                   for (x, y, z), r in zip(centers.tolist(), radii.tolist(), strict=True))
    path = make("um.csv", "x,y,z,r\n" + rows)
    (warning,) = io.plausibility_warnings(io.read_csv(path))
    assert warning.startswith("216 of 216 radii are above 0.1 m (largest 1.05 m)")
    assert "the file was read with length_unit = 1 m per file unit; with length_unit = 'mm' " \
           "or 'um' every radius would lie within 1e-08 .. 0.01 m" in warning
    (warning,) = io.plausibility_warnings(io.read_csv(path, length_unit=1e-15))
    assert "radii are below 1e-09 m (smallest 1.05e-15 m)" in warning
    assert "with length_unit = 'mm' or 'um' every radius" in warning


def test_diameters_in_a_radius_column(make):
    centers, radii = lattice()
    rows = "".join(f"{x!r},{y!r},{z!r},{2 * r!r}\n"
                   for (x, y, z), r in zip(centers.tolist(), radii.tolist(), strict=True))
    (warning,) = io.plausibility_warnings(io.read_csv(make("d_as_r.csv", "x,y,z,radius\n" + rows)))
    assert "the median particle's closest neighbour is at 0.48 (r_i + r_j)" in warning
    assert "the size column ('radius') most likely holds diameters, not radii (halved, the " \
           "median would be 0.95)" in warning


def test_radii_in_a_diameter_column(make):
    centers, radii = lattice()
    rows = "".join(f"{x!r},{y!r},{z!r},{r!r}\n"
                   for (x, y, z), r in zip(centers.tolist(), radii.tolist(), strict=True))
    (warning,) = io.plausibility_warnings(io.read_csv(make("r_as_d.csv", "x,y,z,d\n" + rows)))
    assert "most particles touch no other: the median particle's closest neighbour is at 1.90" \
           in warning
    assert "the size column ('d') may hold radii that were read as diameters" in warning


def test_coordinates_far_from_the_origin():
    centers, radii = lattice()
    (warning,) = io.plausibility_warnings(Packing(centers + 1e4, radii))
    assert warning.startswith("coordinates reach 1e+04 m, where doubles are 1.82e-12 m apart")
    assert "move the origin into the packing" in warning


def test_plausibility_is_pure(capfd):
    centers, radii = lattice()
    packing = Packing(centers * 1e6, radii * 1e6)  # every check fires but the last
    warnings_found = io.plausibility_warnings(packing)
    assert len(warnings_found) == 1 and isinstance(warnings_found[0], str)
    assert capfd.readouterr() == ("", "")  # and filterwarnings = error: no warnings.warn
    with pytest.raises(InputError, match="must be a refdem Packing"):
        io.plausibility_warnings(centers)


# --------------------------------------------------------------------------- writers

def packing() -> Packing:
    return Packing([[0, 0, 0], [0, 0, 1.8e-6]], [1e-6, 1e-6])


WRITERS = {
    "csv": lambda path, **kw: io.write_csv(path, packing(), **kw),
    "npz": lambda path, **kw: io.write_npz(path, packing(), **kw),
    "vtu": lambda path, **kw: io.write_vtu(path, packing(), **kw),
    "spice": lambda path, **kw: io.write_spice(path, [[0, 1]], [2.0], top=[0], bottom=[1],
                                               voltage=1.0, **kw),
}


def listing(folder: Path) -> list[tuple[str, int]]:
    """Names and modes of everything in a folder (symbolic links not followed)."""
    return sorted((p.name, p.lstat().st_mode) for p in folder.iterdir())


def special_targets(tmp_path: Path) -> dict[str, tuple[Path, str]]:
    (tmp_path / "folder").mkdir()
    (tmp_path / "real.txt").write_text("real\n")
    (tmp_path / "link").symlink_to("real.txt")
    (tmp_path / "dangling").symlink_to("nowhere")
    os.mkfifo(tmp_path / "fifo")
    return {
        "missing folder": (tmp_path / "absent" / "out", r"the folder .*absent does not exist"),
        "file as folder": (tmp_path / "real.txt" / "out", r"a component of its folder is a file"),
        "directory": (tmp_path / "folder", r"it is a directory; refdem replaces only regular"),
        "trailing slash": (f"{tmp_path / 'new'}/", r"it names a folder \(trailing '/'\)"),
        "symlink": (tmp_path / "link", r"it is a symbolic link"),
        "dangling symlink": (tmp_path / "dangling", r"it is a symbolic link"),
        "fifo": (tmp_path / "fifo", r"it is a named pipe \(FIFO\)"),
    }


@pytest.mark.parametrize("writer", sorted(WRITERS))
@pytest.mark.parametrize("overwrite", [False, True])
@pytest.mark.parametrize("case", ["missing folder", "file as folder", "directory",
                                  "trailing slash", "symlink", "dangling symlink", "fifo"])
def test_writers_refuse_non_regular_targets(tmp_path, writer, overwrite, case):
    target, match = special_targets(tmp_path)[case]
    before = listing(tmp_path)
    real = (tmp_path / "real.txt").read_bytes()
    with pytest.raises(OutputError, match=match) as caught:
        WRITERS[writer](target, overwrite=overwrite)
    assert str(caught.value).count("\n") == 0 and str(target) in str(caught.value)
    assert caught.value.path == str(target)
    assert listing(tmp_path) == before  # nothing replaced, no temporary left
    assert (tmp_path / "real.txt").read_bytes() == real  # not written through the link


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_devices_are_never_replaced(tmp_path, monkeypatch, writer):
    # /dev/null itself, with every rename disabled: a bug cannot replace it even as root
    for name in ("replace", "rename", "link"):
        monkeypatch.setattr(os, name, lambda *a, _name=name, **k: pytest.fail(f"os.{_name} called"))
    with pytest.raises(OutputError, match=r"refusing to write /dev/null: it is a character "
                                          r"device; refdem replaces only regular files"):
        WRITERS[writer]("/dev/null", overwrite=True)
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode)


@pytest.mark.skipif(not hasattr(os, "geteuid") or os.geteuid() != 0, reason="mknod needs root")
def test_device_node_in_a_folder_is_not_replaced(tmp_path):
    node = tmp_path / "null"
    os.mknod(node, 0o600 | stat.S_IFCHR, os.makedev(1, 3))
    with pytest.raises(OutputError, match="character device"):
        io.write_csv(node, packing(), overwrite=True)
    assert stat.S_ISCHR(node.lstat().st_mode)


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_overwrite_false_never_touches_an_existing_file(tmp_path, writer):
    path = tmp_path / "existing.out"
    path.write_text("precious\n")
    os.utime(path, (1_000_000_000, 1_000_000_000))
    before = path.stat()
    with pytest.raises(OutputExistsError, match=r"existing.out already exists; pass "
                                                r"overwrite=True") as caught:
        WRITERS[writer](path)
    assert isinstance(caught.value, FileExistsError) and isinstance(caught.value, RefdemError)
    after = path.stat()
    assert (after.st_ino, after.st_mtime_ns, after.st_size) == (before.st_ino,
                                                                before.st_mtime_ns,
                                                                before.st_size)
    assert path.read_text() == "precious\n"
    assert [p.name for p in tmp_path.iterdir()] == ["existing.out"]


@pytest.mark.parametrize("writer", sorted(WRITERS))
def test_overwrite_must_be_a_flag(tmp_path, writer):
    path = tmp_path / "existing.out"
    path.write_text("precious\n")
    with pytest.raises(InputError, match="overwrite must be True or False, got 'no'"):
        WRITERS[writer](path, overwrite="no")  # a truthy string must not mean yes
    assert path.read_text() == "precious\n"


@pytest.mark.parametrize("interruption", [OSError(28, "No space left on device"),
                                          KeyboardInterrupt()])
def test_interrupted_write_leaves_nothing(tmp_path, interruption):
    existing = tmp_path / "old.csv"
    existing.write_text("old\n")

    def half(target):
        Path(target).write_text("x,y,z,r\n0,0,")
        raise interruption

    expected = OutputError if isinstance(interruption, OSError) else KeyboardInterrupt
    for target, overwrite in ((tmp_path / "new.csv", False), (existing, True)):
        with pytest.raises(expected) as caught:
            io.atomic_write(target, half, overwrite=overwrite)
        if expected is OutputError:
            assert str(caught.value) == f"cannot write {target}: No space left on device"
    assert existing.read_text() == "old\n"
    assert [p.name for p in tmp_path.iterdir()] == ["old.csv"]


def test_write_outputs_is_all_or_nothing(tmp_path):
    first, second = tmp_path / "a.vtu", tmp_path / "b.cir"

    def bad_netlist(target):
        io.write_spice(target, [[0, 1]], [np.nan], top=[0], bottom=[1], voltage=1.0,
                       overwrite=True)

    with pytest.raises(NonFiniteError, match="conductance 0 is not finite"):
        io.write_outputs([(first, lambda t: io.write_vtu(t, packing(), overwrite=True)),
                          (second, bad_netlist)])
    assert list(tmp_path.iterdir()) == []  # the VTU was complete, but is not committed
    written = io.write_outputs([(first, lambda t: io.write_vtu(t, packing(), overwrite=True)),
                                (second, lambda t: WRITERS["spice"](t, overwrite=True))])
    assert written == [str(first), str(second)]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.vtu", "b.cir"]


def test_same_target_twice_and_input_as_output(make, tmp_path):
    source = make("in.vtu", "")
    (tmp_path / "sub").mkdir()
    (tmp_path / "alias").symlink_to("sub")
    with pytest.raises(OutputError, match=r"out.x and .*out.x are the same file"):
        io.check_output_targets([tmp_path / "sub" / "out.x", tmp_path / "alias" / "out.x"])
    with pytest.raises(OutputError, match=r"same file"):
        io.check_output_targets(["x.out", "./x.out"])
    with pytest.raises(OutputError, match=r"it is the input file .*in.vtu; refdem never "
                                          r"modifies its inputs"):
        io.check_output_targets([tmp_path / "." / "in.vtu"], overwrite=True, inputs=[source])
    os.link(source, tmp_path / "hard.vtu")
    with pytest.raises(OutputError, match="it is the input file"):
        io.check_output_targets([tmp_path / "hard.vtu"], overwrite=True, inputs=[source])
    assert list(io.check_output_targets([tmp_path / "new.x"], inputs=[source])) == \
        [str(tmp_path / "new.x")]
    os.unlink(tmp_path / "hard.vtu")


def test_check_output_target_accepts_absent_and_regular(tmp_path):
    assert io.check_output_target(tmp_path / "new.csv") == str(tmp_path / "new.csv")
    (tmp_path / "old.csv").write_text("old\n")
    assert io.check_output_target(tmp_path / "old.csv", overwrite=True) == str(tmp_path / "old.csv")
    with pytest.raises(OutputExistsError):
        io.check_output_target(tmp_path / "old.csv")
