"""Real files (issue 22, item 7): files as DEM codes and their tools write them.

- LIGGGHTS ``dump custom`` text dumps whose ``ITEM: ATOMS`` repeats a column
  refdem does not read (``type type``, two ``c_...``);
- legacy VTK ``POLYDATA``, as LIGGGHTS's ``dump custom/vtk`` writes ``*.vtk``
  through VTK's ``vtkPolyDataWriter`` (ASCII and BINARY, file versions 4.2
  and 5.1);
- CSV tables with units in their header (``x [mm]``, ``d_mm``) and with a
  column map (``columns=``), among them ParaView's CSV export.

Every file is written in tmp_path the way the program writes it; expected
values are typed from the file's text, never taken from the reader.  Every
refusal is checked by its exact message, its type and its location, and
every input is checked unchanged after the test.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose, assert_array_equal

from refdem import io
from refdem.errors import FileFormatError, InputError, NonFiniteError, RadiusError, RefdemError

# A unit conversion is one rounded multiplication of a decimal that is itself
# rounded once: a few ulps.
RTOL_UNIT = 1e-15


def refused(error, call, message, *, path=None, line=None, column=None):
    """Run ``call``; expect exactly ``error`` with exactly ``message`` at ``line``/``column``."""
    with pytest.raises(error) as caught:
        call()
    exc = caught.value
    assert type(exc) is error, type(exc)
    assert str(exc) == message
    if path is not None:
        assert (exc.path, exc.line, exc.column) == (str(path), line, column)
    return exc


# --------------------------------------------------------------------------- LIGGGHTS dumps


def liggghts_dump(columns: str, atoms: list[tuple], *, step: int = 1000,
                  boundary: str = "pp pp ff",
                  box: tuple = ((-0.005, 0.005), (-0.005, 0.005), (0.0, 0.01))) -> str:
    """A frame as LIGGGHTS's ``dump custom`` writes it.

    Integers with ``%d``, reals with ``%g``, each value followed by a blank,
    the box bounds with ``%g %g``.
    """
    text = (f"ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n{len(atoms)}\n"
            f"ITEM: BOX BOUNDS {boundary}\n"
            + "".join(f"{lo:g} {hi:g}\n" for lo, hi in box) + f"ITEM: ATOMS {columns}\n")
    for atom in atoms:
        text += "".join(f"{v:d} " if isinstance(v, int) else f"{v:g} " for v in atom) + "\n"
    return text


#: The columns of the LIGGGHTS setups that issue 22 quotes (``type`` twice, a compute).
ISSUE_COLUMNS = ("id type type x y z ix iy iz vx vy vz fx fy fz omegax omegay omegaz radius "
                 "c_contactnum")
#: Three particles, written in that order: id, type, type, x, y, z, ix, iy, iz, v, f,
#: omega, radius, c_contactnum (atom 3 first: a dump is not sorted by id).
ISSUE_ATOMS = [
    (3, 1, 1, 0.0011, -0.0004, 0.0021, 0, 0, 0, 0.01, 0.0, -0.2, 0.0, 0.0, -9.81e-07, 0.5, 0.0,
     0.0, 0.00049, 2.0),
    (1, 1, 1, -0.0002, 0.0003, 0.0005, 0, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.81e-07, 0.0, 0.0, 0.0,
     0.0005, 1.0),
    (2, 2, 2, 0.0008, 0.0003, 0.0005, -1, 0, 0, 0.0, 0.0, 0.0, 0.0, 0.0, -9.81e-07, 0.0, 0.0, 0.0,
     0.00051, 1.0),
]


def test_liggghts_dump_with_type_twice_is_read(make):
    path = make("issue.liggghts", liggghts_dump(ISSUE_COLUMNS, ISSUE_ATOMS))
    packing = io.read_lammps_dump(path)
    # sorted by id: atoms 1, 2, 3 (the file holds 3, 1, 2)
    assert_array_equal(packing.centers, [[-0.0002, 0.0003, 0.0005], [0.0008, 0.0003, 0.0005],
                                         [0.0011, -0.0004, 0.0021]])
    assert_array_equal(packing.radii, [0.0005, 0.00051, 0.00049])
    assert_array_equal(packing.metadata["ids"], [1, 2, 3])
    assert packing.metadata["columns"] == tuple(ISSUE_COLUMNS.split())
    assert packing.metadata["boundary"] == ("pp", "pp", "ff")
    assert io.read_packing(path) == packing


@pytest.mark.parametrize("columns", [
    "id type x y z radius c_cn c_cn",  # a compute listed twice
    "id type x y z radius f_force[1] f_force[1] f_force[1]",  # a fix column, three times
    "id type x y z xs ys zs xs radius",  # scaled positions repeated, but x y z are read
    "id type x y z vx vx vx radius",
])
def test_repeated_columns_refdem_does_not_read_are_accepted(make, columns):
    names = columns.split()
    values = {"id": (1, 2), "type": (1, 1), "x": (0.001, 0.002), "y": (0.0, 0.0),
              "z": (0.003, 0.003), "radius": (0.0006, 0.0006)}
    atoms = [tuple(values.get(name, (0.25, 0.75))[k] for name in names) for k in range(2)]
    packing = io.read_lammps_dump(make("repeated.dump", liggghts_dump(columns, atoms)))
    assert_array_equal(packing.centers, [[0.001, 0.0, 0.003], [0.002, 0.0, 0.003]])
    assert_array_equal(packing.radii, [0.0006, 0.0006])
    assert packing.metadata["columns"] == tuple(names)


READ_TWICE = [
    # (columns, the repeated name, column of its first and of its second occurrence)
    ("id type x y z radius radius", "radius", 27, 34),
    ("id type x x y z radius", "x", 21, 23),
    ("id id type x y z radius", "id", 13, 16),
    ("id type x y z diameter radius diameter", "diameter", 27, 43),
    ("id type xs ys zs xs radius", "xs", 21, 30),  # no x y z: the scaled positions are read
]


@pytest.mark.parametrize(("columns", "name", "first", "again"), READ_TWICE)
def test_repeated_columns_that_refdem_reads_are_refused(make, columns, name, first, again):
    atoms = [tuple(0.0005 * (k + 1) for _ in columns.split()) for k in range(2)]
    path = make("twice.dump", liggghts_dump(columns, atoms))
    message = (f"{path}, line 9, column {again}: timestep 1000: the column name {name!r} appears "
               f"twice in 'ITEM: ATOMS' (also at column {first}); refdem reads this column, so "
               "which one holds the data is ambiguous")
    for read in (io.read_lammps_dump, io.read_lammps_dump_frames, io.dump_frames):
        refused(FileFormatError, lambda read=read: read(path), message, path=path, line=9,
                column=again)


# --------------------------------------------------------------------------- CSV: units, map

#: The spheres of the CSV tests in millimetres: centres, and diameters (1 mm apart,
#: diameter 1.02 mm: overlapping by 0.02 mm).
CSV_ROWS = "0,0,0.5,1.02\n1,0,0.5,1.02\n0.5,0.866,1.3,1.02\n"
CENTRES_MM = [[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [0.5, 0.866, 1.3]]


def csv_with(header: str, rows: str = CSV_ROWS) -> str:
    return f"{header}\n{rows}"


@pytest.mark.parametrize("header", [
    "x [mm],y [mm],z [mm],d [mm]",
    "x (mm),y (mm),z (mm),diameter (mm)",
    "X_mm,Y_mm,Z_mm,D_mm",
    "x[mm], y[mm], z[mm], d[mm]",
    '"x [mm]","y [mm]","z [mm]","d [mm]"',
])
def test_csv_takes_the_unit_from_the_header(make, header):
    path = make("units.csv", csv_with(header))
    for packing in (io.read_csv(path), io.read_csv(path, length_unit="mm"),
                    io.read_csv(path, length_unit=1e-3), io.read_packing(path)):
        assert_allclose(packing.centers, np.array(CENTRES_MM) * 1e-3, rtol=RTOL_UNIT, atol=0)
        assert_allclose(packing.radii, [0.51e-3] * 3, rtol=RTOL_UNIT, atol=0)
        assert packing.metadata["length_unit"] == 1e-3
        assert packing.metadata["header_unit"] == "mm"
        assert packing.metadata["columns_read"] == tuple(
            name.strip(' "') for name in header.split(","))


def test_csv_units_in_micrometres_and_without_a_unit(make):
    path = make("um.csv", csv_with("id,x (um),y (um),z (um),radius (um),type"
                                   , "1,0,0,5,5.1,1\n2,10,0,5,5.1,1\n"))
    packing = io.read_csv(path)
    assert_allclose(packing.centers, [[0.0, 0.0, 5e-6], [10e-6, 0.0, 5e-6]], rtol=RTOL_UNIT,
                    atol=0)
    assert_allclose(packing.radii, [5.1e-6, 5.1e-6], rtol=RTOL_UNIT, atol=0)
    assert packing.metadata["header_unit"] == "um"
    plain = io.read_csv(make("plain.csv", csv_with("x,y,z,d")))  # no unit: metres
    assert_array_equal(plain.centers, CENTRES_MM)
    assert plain.metadata["header_unit"] is None
    assert plain.metadata["length_unit"] == 1.0
    assert_array_equal(io.read_csv(make("plain.csv", csv_with("x,y,z,d")),
                                   length_unit="mm").radii, [0.51e-3] * 3)


def test_csv_column_map_with_the_unit_in_the_names(make):
    path = make("lab.csv", csv_with("particle,X_mm,Y_mm,Z_mm,D_mm,D_mm_sieve",
                                    "1,0,0,0.5,1.02,1.0\n2,1,0,0.5,1.02,1.0\n"))
    packing = io.read_csv(path, columns={"x": "X_mm", "y": "Y_mm", "z": "Z_mm", "d": "D_mm"})
    assert_allclose(packing.centers, [[0.0, 0.0, 0.5e-3], [1e-3, 0.0, 0.5e-3]], rtol=RTOL_UNIT,
                    atol=0)
    assert_allclose(packing.radii, [0.51e-3] * 2, rtol=RTOL_UNIT, atol=0)
    assert packing.metadata["columns_read"] == ("X_mm", "Y_mm", "Z_mm", "D_mm")
    assert packing.metadata["size_column"] == "D_mm"
    # the command line's spelling, through read_packing; keys in any order
    mapped = io.parse_columns("z=Z_mm, y=Y_mm ,x=X_mm,d=D_mm")
    assert mapped == {"z": "Z_mm", "y": "Y_mm", "x": "X_mm", "d": "D_mm"}
    assert io.read_packing(path, columns=mapped) == packing


def test_paraview_csv_export_with_a_column_map(make):
    """ParaView's File > Save Data (CSV) of a LIGGGHTS VTK dump: quoted names, Points:0..2."""
    text = ('"id","radius","type","v:0","v:1","v:2","Points:0","Points:1","Points:2"\n'
            "1,0.0005,1,0,0,-0.01,-0.0002,0.0003,0.0005\n"
            "2,0.00051,1,0,0,-0.01,0.0008,0.0003,0.0005\n")
    path = make("paraview.csv", text)
    packing = io.read_csv(path, columns={"x": "Points:0", "y": "Points:1", "z": "Points:2",
                                         "r": "radius"})
    assert_array_equal(packing.centers, [[-0.0002, 0.0003, 0.0005], [0.0008, 0.0003, 0.0005]])
    assert_array_equal(packing.radii, [0.0005, 0.00051])
    assert packing.metadata["header_unit"] is None
    assert packing.metadata["length_unit"] == 1.0


def test_csv_repeated_columns_that_are_not_read_are_accepted(make):
    path = make("repeated.csv", csv_with("x,y,z,d,type,type,note,note", CSV_ROWS.replace(
        "\n", ",1,1,a,b\n")))
    assert_array_equal(io.read_csv(path).centers, CENTRES_MM)
    path = make("mapped.csv", "X,Y,Z,R,X\n0,0,0,1,5\n")  # 'X' twice, and the map reads it
    refused(FileFormatError,
            lambda: io.read_csv(path, columns={"x": "X", "y": "Y", "z": "Z", "r": "R"}),
            f"{path}, line 1, column 9: the column name 'X' appears twice (also at column 1); "
            "which one holds the data is ambiguous", path=path, line=1, column=9)


CSV_REFUSED = [
    # (name, header, keyword arguments, column, message after "line 1, column C: ")
    ("mixed.csv", "x [mm],y [mm],z [mm],d [um]", {}, 22,
     "the columns read are in different units: 'x [mm]' in mm, 'd [um]' in um; refdem reads "
     "one length unit per file: write them in one unit"),
    ("partial.csv", "x [mm],y,z,d", {}, 8,
     "the header gives the unit of 'x [mm]' but not of 'y'; state the unit of every column "
     "that is read (x, y, z and the size), or of none"),
    ("partial_size.csv", "x_mm,y_mm,z_mm,d", {}, 16,
     "the header gives the unit of 'x_mm' but not of 'd'; state the unit of every column that "
     "is read (x, y, z and the size), or of none"),
    ("inches.csv", "x [in],y [in],z [in],d [in]", {}, 1,
     "unknown length unit 'in' in the column name 'x [in]'; known: m, cm, mm, um, µm, μm, nm"),
    ("empty_unit.csv", "x,y,z,d ()", {}, 7,
     "unknown length unit '' in the column name 'd ()'; known: m, cm, mm, um, µm, μm, nm"),
    ("conflict.csv", "x [mm],y [mm],z [mm],d [mm]", {"length_unit": "um"}, 1,
     "the header gives the unit mm ('x [mm]') but length_unit is 'um' (1e-06 m); leave "
     "length_unit out (or 'auto') to take the header's unit"),
    ("conflict_m.csv", "x [mm],y [mm],z [mm],d [mm]", {"length_unit": 1.0}, 1,
     "the header gives the unit mm ('x [mm]') but length_unit is 1.0 (1 m); leave "
     "length_unit out (or 'auto') to take the header's unit"),
    ("two_x.csv", "x,y,z,d,x [mm]", {}, 9,
     "the columns 'x' (column 1) and 'x [mm]' both give x; which one holds the data is "
     "ambiguous: remove one, or say which with columns="),
    ("capitals.csv", "x_MM,y_MM,z_MM,d_MM", {}, 1,
     "no column x, y, z in the header; header found: ['x_MM', 'y_MM', 'z_MM', 'd_MM']; name "
     "them x, y, z and r or d, with or without a unit ('x [mm]', 'x (mm)', 'x_mm') (in 'x_MM', "
     "'y_MM', 'z_MM', 'd_MM' the part after '_' is none of the units m, cm, mm, um, µm, μm, nm, "
     "which are case-sensitive), or map them with columns="),
    ("paraview.csv", '"radius","Points:0","Points:1","Points:2"', {}, 1,
     "no column x, y, z in the header; header found: ['radius', 'Points:0', 'Points:1', "
     "'Points:2']; name them x, y, z and r or d, with or without a unit ('x [mm]', 'x (mm)', "
     "'x_mm'), or map them with columns="),
    ("absent.csv", "X_mm,Y_mm,Z_mm,D_mm", {"columns": {"x": "X", "y": "Y_mm", "z": "Z_mm",
                                                       "d": "D_mm"}}, 1,
     "no column 'X' (columns= maps the x to it) in the header; header found: ['X_mm', 'Y_mm', "
     "'Z_mm', 'D_mm']"),
    ("map_mixed.csv", "X_mm,Y_mm,Z_mm,D_um", {"columns": {"x": "X_mm", "y": "Y_mm",
                                                          "z": "Z_mm", "d": "D_um"}}, 16,
     "the columns read are in different units: 'X_mm' in mm, 'D_um' in um; refdem reads one "
     "length unit per file: write them in one unit"),
]


@pytest.mark.parametrize(("name", "header", "options", "column", "message"), CSV_REFUSED)
def test_csv_header_units_that_are_ambiguous_are_refused(make, name, header, options, column,
                                                        message):
    path = make(name, csv_with(header))
    refused(FileFormatError, lambda: io.read_csv(path, **options),
            f"{path}, line 1, column {column}: {message}", path=path, line=1, column=column)


MAPS_REFUSED = [
    ({"x": "X", "y": "Y", "z": "Z"},
     "columns must map x, y, z and one size (r or d); missing: a size (r or d); e.g. {'x': "
     "'X_mm', 'y': 'Y_mm', 'z': 'Z_mm', 'd': 'D_mm'}"),
    ({"x": "X", "z": "Z", "r": "R"},
     "columns must map x, y, z and one size (r or d); missing: y; e.g. {'x': 'X_mm', 'y': "
     "'Y_mm', 'z': 'Z_mm', 'd': 'D_mm'}"),
    ({"x": "X", "y": "Y", "z": "Z", "r": "R", "diameter": "D"},
     "columns must map x, y, z and one size (r or d); it maps both r and d; e.g. {'x': 'X_mm', "
     "'y': 'Y_mm', 'z': 'Z_mm', 'd': 'D_mm'}"),
    ({"x": "X", "y": "Y", "z": "Z", "r": "R", "radius": "R2"},
     "columns maps the radius twice ('r' and 'radius'); give one"),
    ({"x": "X", "y": "X", "z": "Z", "r": "R"},
     "columns maps the x and the y to the same column 'X'"),
    ({"x": "X", "y": "Y", "z": "Z", "size": "R"},
     "columns: unknown key 'size'; keys: x, y, z and r (radius) or d (diameter)"),
    ({"x": "X", "y": "Y", "z": "Z", "r": ""}, "columns['r'] must be a column name of the header, "
                                              "got ''"),
    ({"x": "X", "y": "Y", "z": "Z", "r": 3}, "columns['r'] must be a column name of the header, "
                                             "got 3"),
    ("x=X,y=Y,z=Z,r=R", "columns must be a mapping such as {'x': 'X_mm', 'y': 'Y_mm', 'z': "
                        "'Z_mm', 'd': 'D_mm'}, got 'x=X,y=Y,z=Z,r=R' (read the command line's "
                        "text with refdem.io.parse_columns)"),
]


@pytest.mark.parametrize(("columns", "message"), MAPS_REFUSED)
def test_bad_column_maps_are_refused_before_reading(tmp_path, columns, message):
    never = tmp_path / "never.csv"  # does not exist: the map is checked first
    refused(InputError, lambda: io.read_csv(never, columns=columns), message)


PARSE_COLUMNS = [
    ("x=X_mm,y=Y_mm,z=Z_mm,d=D_mm", {"x": "X_mm", "y": "Y_mm", "z": "Z_mm", "d": "D_mm"}),
    (" x = Points:0 , y=Points:1,z=Points:2,radius=radius ",
     {"x": "Points:0", "y": "Points:1", "z": "Points:2", "radius": "radius"}),
    ("X=a b,Y=c=d,Z=e,R=f", {"x": "a b", "y": "c=d", "z": "e", "r": "f"}),
]


@pytest.mark.parametrize(("text", "expected"), PARSE_COLUMNS)
def test_parse_columns(text, expected):
    assert io.parse_columns(text) == expected


@pytest.mark.parametrize(("text", "message"), [
    ("x=X,,y=Y", "column map 'x=X,,y=Y': '' is not KEY=NAME (e.g. 'x=X_mm,y=Y_mm,z=Z_mm,"
                 "d=D_mm')"),
    ("x=X,y", "column map 'x=X,y': 'y' is not KEY=NAME (e.g. 'x=X_mm,y=Y_mm,z=Z_mm,d=D_mm')"),
    ("x=", "column map 'x=': 'x=' is not KEY=NAME (e.g. 'x=X_mm,y=Y_mm,z=Z_mm,d=D_mm')"),
    ("=X", "column map '=X': '=X' is not KEY=NAME (e.g. 'x=X_mm,y=Y_mm,z=Z_mm,d=D_mm')"),
    ("x=X,q=Q", "column map 'x=X,q=Q': unknown key 'q'; keys: x, y, z and r (radius) or d "
                "(diameter)"),
    ("x=X,X=Y", "column map 'x=X,X=Y': the key 'X' appears twice"),
    (None, "the column map must be text such as 'x=X,y=Y,z=Z,r=R', got None"),
])
def test_parse_columns_refuses(text, message):
    refused(InputError, lambda: io.parse_columns(text), message)


def test_columns_on_a_dump_is_refused_by_read_packing(make):
    path = make("issue.liggghts", liggghts_dump(ISSUE_COLUMNS, ISSUE_ATOMS))
    exc = refused(InputError, lambda: io.read_packing(path, columns={"x": "x"}),
                  f"{path}: the lammps reader (read_lammps_dump) takes no option 'columns'; its "
                  "options: length_unit, timestep, frame")
    assert exc.path == str(path)


# --------------------------------------------------------------------------- legacy VTK


def _vtk_ascii(values, kind: str) -> str:
    """Values as vtkDataWriter writes them in ASCII: each followed by a blank, 9 a line."""
    text = {"float": lambda v: f"{float(np.float32(v)):g}", "double": lambda v: f"{v:.11g}",
            "int": lambda v: f"{int(v):d}", "vtktypeint64": lambda v: f"{int(v):d}"}[kind]
    out = []
    for k, value in enumerate(np.asarray(values).reshape(-1).tolist()):
        out.append(text(value) + " " + ("\n" if (k + 1) % 9 == 0 else ""))
    return "".join(out) + "\n"


_VTK_BIG_ENDIAN = {"float": ">f4", "double": ">f8", "int": ">i4", "vtktypeint64": ">i8"}


def liggghts_vtk(points, arrays, *, version: str = "4.2", binary: bool = False) -> bytes:
    """A ``.vtk`` file as LIGGGHTS's ``dump custom/vtk`` writes it.

    LIGGGHTS puts the atoms in a ``vtkPolyData`` (float ``vtkPoints``, one
    vertex cell per atom, each attribute added with ``AddArray``) and writes
    it with ``vtkPolyDataWriter`` under the header "Generated by LIGGGHTS":
    the point data is one ``FIELD`` of arrays; ASCII floats with ``%g``,
    doubles with ``%.11g``, 9 values a line; BINARY big-endian.  Version 4.2
    writes ``VERTICES n 2n`` cells, 5.1 (VTK 9) ``OFFSETS``/``CONNECTIVITY``.
    This writer gives byte for byte what VTK 9.7's writer gives for these
    arrays (checked when it was written, for both versions and encodings).
    """
    n = len(points)

    def block(values, kind: str) -> bytes:
        if binary:
            return np.asarray(values).reshape(-1).astype(_VTK_BIG_ENDIAN[kind]).tobytes() + b"\n"
        return _vtk_ascii(values, kind).encode()

    out = (f"# vtk DataFile Version {version}\nGenerated by LIGGGHTS\n"
           f"{'BINARY' if binary else 'ASCII'}\nDATASET POLYDATA\nPOINTS {n} float\n").encode()
    out += block(points, "float")
    if version.startswith("5"):
        out += (f"VERTICES {n + 1} {n}\nOFFSETS vtktypeint64\n".encode()
                + block(range(n + 1), "vtktypeint64")
                + b"CONNECTIVITY vtktypeint64\n" + block(range(n), "vtktypeint64"))
    elif binary:
        out += (f"VERTICES {n} {2 * n}\n".encode()
                + np.array([[1, k] for k in range(n)]).astype(">i4").tobytes() + b"\n")
    else:
        out += (f"VERTICES {n} {2 * n}\n" + "".join(f"1 {k} \n" for k in range(n)) + "\n").encode()
    out += f"POINT_DATA {n}\nFIELD FieldData {len(arrays)}\n".encode()
    for name, kind, values in arrays:
        values = np.asarray(values)
        components = 1 if values.ndim == 1 else values.shape[1]
        out += f"{name} {components} {n} {kind}\n".encode() + block(values, kind)
    return out


#: Ten atoms of a settled bed, as a LIGGGHTS input script would dump them with
#: ``dump dmp all custom/vtk 1000 post/bed*.vtk id type vx vy vz fx fy fz radius``.
BED_POINTS = np.array([[-0.0021, 0.0013, 0.0005], [-0.0011, 0.0013, 0.0005],
                       [-0.0001, 0.0013, 0.0005], [0.0009, 0.0013, 0.0005],
                       [-0.0016, 0.0021, 0.0005], [-0.0006, 0.0021, 0.0005],
                       [0.0004, 0.0021, 0.0005], [-0.0016, 0.0016, 0.0013],
                       [-0.0006, 0.0016, 0.0013], [0.0004, 0.0016, 0.0013]])
BED_RADII = np.array([0.00051, 0.00051, 0.00052, 0.00051, 0.0005, 0.00051, 0.00053, 0.00051,
                      0.00052, 0.0005])
BED_ARRAYS = [("id", "int", np.arange(1, 11)), ("type", "int", np.ones(10, dtype=int)),
              ("v", "double", np.tile([0.0, 0.0, -1.25e-4], (10, 1))),
              ("f", "double", np.tile([0.0, 0.0, -5.1e-06], (10, 1))),
              ("radius", "double", BED_RADII)]
VTK_FILES = [("4.2", False), ("4.2", True), ("5.1", False), ("5.1", True)]


@pytest.mark.parametrize(("version", "binary"), VTK_FILES)
def test_liggghts_legacy_vtk_is_read(make, version, binary):
    path = make("bed1000.vtk", liggghts_vtk(BED_POINTS, BED_ARRAYS, version=version,
                                            binary=binary))
    packing = io.read_vtk(path, length_unit="m")
    # vtkPoints hold float32: BINARY gives these floats; ASCII their %g text (6
    # significant digits), which is the decimals above
    assert_array_equal(packing.centers,
                       BED_POINTS.astype(np.float32).astype(float) if binary else BED_POINTS)
    assert_array_equal(packing.radii, BED_RADII)
    assert packing.metadata["point_data"] == ("id", "type", "v", "f", "radius")
    assert packing.metadata["radius_array"] == "radius"
    assert (packing.metadata["vtk_version"], packing.metadata["encoding"],
            packing.metadata["title"]) == (version, "binary" if binary else "ascii",
                                           "Generated by LIGGGHTS")
    assert io.read_packing(path) == packing
    assert_allclose(io.read_vtk(path, length_unit="mm").radii, BED_RADII * 1e-3,
                    rtol=RTOL_UNIT, atol=0)


def test_ascii_points_are_read_as_written(make):
    """ASCII holds the %g text of the float32 points: 6 significant digits."""
    text = liggghts_vtk([[1 / 3, 0.5, 2 / 3]], [("radius", "double", [0.25])]).decode()
    assert "POINTS 1 float\n0.333333 0.5 0.666667 \n" in text
    packing = io.read_vtk(make("one.vtk", text))
    assert_array_equal(packing.centers, [[0.333333, 0.5, 0.666667]])


LEGACY_EXTRAS = """# vtk DataFile Version 4.2
written by hand: every section the reader steps over
ASCII
DATASET POLYDATA
FIELD FieldData 1
TIME 1 1 double
0.5
POINTS 2 double
0 0 0 0.001 0 0
METADATA
INFORMATION 1
NAME L2_NORM_RANGE LOCATION vtkDataArray
DATA 2 0 0.001

VERTICES 2 4
1 0
1 1

LINES 1 3
2 0 1

CELL_DATA 3
SCALARS cell%20ids int 1
LOOKUP_TABLE default
0 1 2
POINT_DATA 2
SCALARS radius double
LOOKUP_TABLE default
0.0006 0.0006
LOOKUP_TABLE table 2
0 0 0 1 1 1 1 1
COLOR_SCALARS rgb 3
0.5 0.5 0.5 1 1 1
VECTORS omega double
0 0 1 0 0 1
FIELD FieldData 3
element 1 2 string
Fe%20Al

v 3 2 double
1 2 3 4 5 6
METADATA
COMPONENT_NAMES
vx

vz


diameter 1 2 double
0.0012 0.0012
"""


def test_legacy_sections_that_are_not_read_are_stepped_over(make):
    packing = io.read_vtk(make("extras.vtk", LEGACY_EXTRAS))
    assert_array_equal(packing.centers, [[0.0, 0.0, 0.0], [0.001, 0.0, 0.0]])
    assert_array_equal(packing.radii, [0.0006, 0.0006])
    assert packing.metadata["point_data"] == ("radius", "rgb", "omega", "element", "v",
                                              "diameter")
    # the diameter was read and had to agree with the radius
    bad = make("disagree.vtk", LEGACY_EXTRAS.replace("0.0012 0.0012", "0.0012 0.0014"))
    refused(FileFormatError, lambda: io.read_vtk(bad),
            f"{bad}: point-data arrays 'radius' and 'diameter' disagree at point 1: radius "
            "0.0006 m against 0.0007 m (1 point(s)); pass radius_name= to say which holds the "
            "radii", path=bad)
    assert_array_equal(io.read_vtk(bad, radius_name="radius").radii, [0.0006, 0.0006])


def test_binary_strings_and_bits_are_stepped_over(make):
    def string(text: bytes) -> bytes:  # vtkDataWriter: a 1-byte (0b11......) or 2-byte length
        return (bytes([0xC0 | len(text)]) if len(text) < 64
                else (0x8000 | len(text)).to_bytes(2, "big")) + text

    data = (b"# vtk DataFile Version 4.2\nGenerated by LIGGGHTS\nBINARY\nDATASET POLYDATA\n"
            b"POINTS 2 float\n" + np.array([0, 0, 0, 1e-3, 0, 0], ">f4").tobytes() + b"\n"
            b"POINT_DATA 2\nFIELD FieldData 3\nelement 1 2 string\n" + string(b"Fe Al")
            + string(b"x" * 100) + b"\nflag 1 2 bit\n\x80\nradius 1 2 double\n"
            + np.array([6e-4, 6e-4], ">f8").tobytes() + b"\n")
    packing = io.read_vtk(make("strings.vtk", data))
    assert_array_equal(packing.radii, [6e-4, 6e-4])
    assert packing.metadata["point_data"] == ("element", "flag", "radius")


def _lines(text: str, line: int) -> str:
    return text.splitlines()[line - 1]


BED_ASCII = liggghts_vtk(BED_POINTS, BED_ARRAYS).decode()
#: Line numbers in BED_ASCII: POINTS 5 (30 values on lines 6-9), VERTICES 10, POINT_DATA 22,
#: FIELD 23, id 24-26, type 27-29, v 30-34, f 35-39, radius 40 (values on 41-42).
assert _lines(BED_ASCII, 22) == "POINT_DATA 10" and _lines(BED_ASCII, 40) == "radius 1 10 double"

VTK_REFUSED = [
    # (name, content, error, line, column, message after the path and place)
    ("few_values.vtk", BED_ASCII.replace("POINTS 10 float", "POINTS 11 float"),
     FileFormatError, 10, 1,
     "'VERTICES' after 30 of the 33 values of 'POINTS 11 float'"),
    ("many_values.vtk", BED_ASCII.replace("radius 1 10 double", "radius 1 9 double"),
     FileFormatError, 42, 1, "the number '0.0005' where a section keyword belongs: the section "
                             "before it holds more values than it declares"),
    ("many_on_a_line.vtk", BED_ASCII.replace("id 1 10 int", "id 1 8 int"), FileFormatError, 25,
     17, "more values than the 8 of 'id 1 8 int'"),
    ("point_data.vtk", BED_ASCII.replace("POINT_DATA 10", "POINT_DATA 9"), FileFormatError,
     22, 1, "'POINT_DATA 9' does not match the number of points (10)"),
    ("truncated.vtk", BED_ASCII[:BED_ASCII.rindex("0.0005 \n")], FileFormatError, 41, 1,
     "the file ends after 9 of the 10 values of 'radius 1 10 double'"),
    ("cut.vtk", BED_ASCII[:-3], FileFormatError, 42, 6,
     "the file ends inside this line, without a newline, so its last value '0.000' may be cut "
     "off (a file still being written, or an interrupted copy); if the file is complete, end it "
     "with a newline"),
    ("two_radii.vtk", BED_ASCII.replace("FIELD FieldData 5", "FIELD FieldData 6").replace(
        "id 1 10 int", "radius 1 10 double\n" + _vtk_ascii(BED_RADII, "double")
        + "id 1 10 int"), FileFormatError, 43, 1,
     "the point-data array 'radius' appears twice (also at line 24); which one holds the data "
     "is ambiguous"),
    ("word.vtk", BED_ASCII.replace("-0.0021 ", "-0,0021 "), FileFormatError, 6, 1,
     "'-0,0021' in 'POINTS 10 float' is not a number (a decimal comma? write a point)"),
    ("nan.vtk", BED_ASCII.replace("0.00053 ", "nan "), NonFiniteError, 41, 48,
     "'nan' in column 'radius': the radius nan m is not finite"),
    ("nan_point.vtk", BED_ASCII.replace(" 0.0021 0.0005 -0.0006", " 0.0021 0.0005 nan"),
     NonFiniteError, 7, 44, "'nan' in column 'POINTS': the coordinate x nan m is not finite"),
    ("negative.vtk", BED_ASCII.replace("0.00053 ", "-0.00053 "), RadiusError, 41, 48,
     "'-0.00053' in column 'radius': the radius -0.00053 m is <= 0"),
    ("polygons.vtk", BED_ASCII.replace("VERTICES 10 20", "POLYGONS 10 20"), FileFormatError,
     10, 1, "a POLYGONS section: this is a surface mesh (a LIGGGHTS wall or mesh dump?), not "
            "particles; refdem reads particles as points with a radius"),
    ("version.vtk", BED_ASCII.replace("Version 4.2", "Version 6.0"), FileFormatError, 1, 1,
     "legacy VTK version 6.0 is not read (versions 1.0 to 5.1 are); in ParaView, File > Save "
     "Data as CSV (point data), then read_csv(path, columns={'x': 'Points:0', 'y': "
     "'Points:1', 'z': 'Points:2', 'r': 'radius'})"),
    ("encoding.vtk", BED_ASCII.replace("ASCII", "ASCI"), FileFormatError, 3, 1,
     "expected ASCII or BINARY, found 'ASCI'"),
    ("section.vtk", BED_ASCII.replace("POINT_DATA 10", "POINT_DATA 10\nNORMALS2 n float"),
     FileFormatError, 23, 1,
     "unsupported section 'NORMALS2 n float' in a POLYDATA file; in ParaView, File > Save Data "
     "as CSV (point data), then read_csv(path, columns={'x': 'Points:0', 'y': 'Points:1', 'z': "
     "'Points:2', 'r': 'radius'})"),
    ("type.vtk", BED_ASCII.replace("type 1 10 int", "type 1 10 integer"), FileFormatError, 27,
     1, "'type 1 10 integer': unknown data type 'integer'; known: bit, char, double, float, "
        "int, long, short, signed_char, string, unsigned_char, unsigned_int, unsigned_long, "
        "unsigned_short, utf8_string, vtkidtype, vtktypefloat32, vtktypefloat64, vtktypeint16, "
        "vtktypeint32, vtktypeint64, vtktypeint8, vtktypeuint16, vtktypeuint32, vtktypeuint64, "
        "vtktypeuint8"),
    ("count.vtk", BED_ASCII.replace("VERTICES 10 20", "VERTICES 10 2_0"), FileFormatError, 10,
     1, "'VERTICES 10 2_0': a cell count must be a non-negative integer, found '2_0'"),
]


@pytest.mark.parametrize(("name", "content", "error", "line", "column", "message"), VTK_REFUSED)
def test_bad_legacy_ascii_files_are_refused_at_their_line(make, name, content, error, line,
                                                          column, message):
    path = make(name, content)
    refused(error, lambda: io.read_vtk(path), f"{path}, line {line}, column {column}: {message}",
            path=path, line=line, column=column)


BED_BINARY = liggghts_vtk(BED_POINTS, BED_ARRAYS, binary=True)
#: 73 bytes of header lines, then 'POINTS 10 float\n' (16) and 10 x 3 float32 (120 bytes).
assert BED_BINARY[73:89] == b"POINTS 10 float\n" and BED_BINARY[209:225] == b"\nVERTICES 10 20\n"


def test_bad_legacy_binary_files_are_refused_at_their_byte(make):
    radius = BED_BINARY.index(b"radius 1 10 double\n")
    short = make("short.vtk", BED_BINARY[:-40])  # 80 bytes of radii and a newline, 40 cut
    refused(FileFormatError, lambda: io.read_vtk(short),
            f"{short}, byte {radius}: the file ends inside the binary data of 'radius 1 10 "
            f"double': 10 values need 80 bytes, 41 are left", path=short)
    # 'POINTS 9 float\n' (15 bytes) from byte 73: 9 points end at 73 + 15 + 108 = 196, inside
    # the float32 data of the tenth point, which is then read as a keyword line
    count = BED_BINARY.replace(b"POINTS 10 float", b"POINTS 9 float")
    assert count[196] not in b" \t\r\n"
    found = count[196:count.index(b"\n", 196)][:40]
    path = make("count.vtk", count)
    refused(FileFormatError, lambda: io.read_vtk(path),
            f"{path}, byte 196: expected a section keyword, found {found!r} (the binary data "
            "before it is longer or shorter than its header says, or the file is damaged)",
            path=path)
    wide = BED_BINARY.replace(b"type 1 10 int", b"type 1 10 long")
    path = make("long.vtk", wide)
    refused(FileFormatError, lambda: io.read_vtk(path),
            f"{path}, byte {wide.index(b'type 1 10 long')}: 'type 1 10 long': the type 'long' "
            "is not read in BINARY files (its size depends on the machine that wrote it); write "
            "the file in ASCII (LIGGGHTS: dump_modify ID binary no), or in ParaView, File > Save "
            "Data as CSV (point data), then read_csv(path, columns={'x': 'Points:0', 'y': "
            "'Points:1', 'z': 'Points:2', 'r': 'radius'})", path=path)


def test_legacy_vtk_without_a_radius_lists_its_arrays(make):
    arrays = [a for a in BED_ARRAYS if a[0] != "radius"]
    path = make("noradius.vtk", liggghts_vtk(BED_POINTS, arrays))
    refused(FileFormatError, lambda: io.read_vtk(path),
            f"{path}: no point-data array radius, radii, r or diameter; point-data arrays "
            "found: ['id', 'type', 'v', 'f']", path=path)
    # a size under another name: say which
    path = make("size.vtk", liggghts_vtk(BED_POINTS, [*arrays, ("c_size", "double",
                                                                 BED_RADII)]))
    assert_array_equal(io.read_vtk(path, radius_name="c_size").radii, BED_RADII)


def test_the_bounding_box_file_of_a_vtk_dump_is_named(make):
    """LIGGGHTS writes the box beside each dump as '<name>_boundingBox.vtk' (vtkRectilinearGridWriter)."""
    path = make("bed1000_boundingBox.vtk",
                "# vtk DataFile Version 4.2\nGenerated by LIGGGHTS\nASCII\n"
                "DATASET RECTILINEAR_GRID\nDIMENSIONS 2 2 2\nX_COORDINATES 2 double\n"
                "-0.005 0.005 \nY_COORDINATES 2 double\n-0.005 0.005 \n"
                "Z_COORDINATES 2 double\n0 0.01 \n")
    refused(FileFormatError, lambda: io.read_vtk(path),
            f"{path}: no point-data array radius, radii, r or diameter; point-data arrays "
            "found: []; a legacy RECTILINEAR_GRID: LIGGGHTS writes the box of a dump custom/vtk "
            "to '*_boundingBox.vtk' beside the particles; read the particle file and give the "
            "box with domain=", path=path)


def test_a_signalling_nan_in_a_binary_file_is_refused_without_a_warning(make):
    data = bytearray(BED_BINARY)
    data[89 + 36:89 + 40] = bytes.fromhex("7f800001")  # x of the fourth point (index 3)
    path = make("snan.vtk", bytes(data))
    y, z = (float(np.float32(value)) for value in BED_POINTS[3, 1:])
    refused(NonFiniteError, lambda: io.read_vtk(path),
            f"{path}: 1 centre(s) are not finite, first at index 3: [nan, {y!r}, {z!r}]",
            path=path)


#: Bytes and words that damage a legacy file the way editing, truncation or a wrong
#: writer would: digits, blanks, separators, NUL, a non-ASCII byte, section keywords.
DAMAGE = st.one_of(st.sampled_from([b" ", b"\n", b"0", b"9", b".", b"-", b"e", b"_", b",", b"%",
                                    b"\x00", b"\xff", b"\t"]),
                   st.sampled_from([b"POINTS", b"VERTICES", b"POINT_DATA", b"FIELD", b"SCALARS",
                                    b"METADATA", b"CELL_DATA", b"LOOKUP_TABLE", b"string", b"bit",
                                    b"long", b"double", b"99999999999", b"5.1"]))


@settings(derandomize=True, max_examples=400, deadline=None)
@given(st.sampled_from([*VTK_FILES, None]),
       st.lists(st.tuples(st.sampled_from(["replace", "delete", "insert", "truncate"]),
                          st.floats(0, 1, exclude_max=True), DAMAGE), min_size=1, max_size=4))
def test_damaged_legacy_files_are_read_or_refused_never_a_traceback(tmp_path_factory, base,
                                                                    edits):
    data = bytearray(LEGACY_EXTRAS.encode() if base is None
                     else liggghts_vtk(BED_POINTS, BED_ARRAYS, version=base[0], binary=base[1]))
    for edit, where, piece in edits:
        k = int(where * len(data)) if data else 0
        if edit == "replace":
            data[k:k + len(piece)] = piece
        elif edit == "delete":
            del data[k:k + len(piece)]
        elif edit == "insert":
            data[k:k] = piece
        else:
            del data[k:]
    path = tmp_path_factory.mktemp("damaged") / "bed.vtk"
    path.write_bytes(bytes(data))
    try:  # filterwarnings = error: a warning fails the test too
        io.read_vtk(path)
    except RefdemError as exc:
        assert str(path) in str(exc) and "\n" not in str(exc)
