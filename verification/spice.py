"""ngspice for the verification suite: the one place that finds, loads and runs it.

Two independent ways to run a netlist are offered:

- :func:`run_batch` runs the ``ngspice`` executable in batch mode
  (``ngspice -b -r out.raw netlist.cir``) on a ``.control``-free netlist and
  reads the binary raw file it writes (full double precision; the printed
  tables carry only 6-7 digits);
- :func:`run_shared` loads the netlist into the shared library
  ``libngspice`` through PySpice (:func:`shared_ngspice`) and reads the
  vectors from memory.

Both return a :class:`SpiceResult`.  PySpice 1.5 looks for ``libngspice.so``
while Debian ships only ``libngspice.so.0`` (the unversioned name comes with
the -dev package); PySpice reads the environment variable
``NGSPICE_LIBRARY_PATH`` when ``PySpice.Spice.NgSpice.Shared`` is first
imported, so :func:`shared_ngspice` sets it (and the class attribute, in case
the module was imported earlier) before it loads the library.
"""

from __future__ import annotations

import dataclasses
import functools
import glob
import logging
import os
import pathlib
import re
import shutil
import subprocess
import tempfile
import threading
from collections.abc import Mapping

import numpy as np

__all__ = [
    "SpiceError",
    "SpiceResult",
    "ngspice_executable",
    "ngspice_library_path",
    "ngspice_version",
    "pyspice_version",
    "shared_ngspice",
    "shared_version",
    "batch_available",
    "shared_available",
    "with_options",
    "run_batch",
    "run_shared",
    "node_potentials",
    "electrode_currents",
    "GMIN_STEPPING",
]

#: Where libngspice lives on the distributions we know, tried in order after
#: ``$NGSPICE_LIBRARY_PATH``; the unversioned name is only in -dev packages.
LIBRARY_GLOBS = (
    "/usr/lib/x86_64-linux-gnu/libngspice.so.0",
    "/usr/lib/*-linux-gnu/libngspice.so.0",
    "/usr/lib/*-linux-gnu/libngspice.so",
    "/usr/lib64/libngspice.so.0",
    "/usr/lib64/libngspice.so",
    "/usr/lib/libngspice.so.0",
    "/usr/lib/libngspice.so",
    "/usr/local/lib/libngspice.so.0",
    "/usr/local/lib/libngspice.so",
)

#: Text ngspice prints when the plain Newton solve of the operating point
#: failed and it falls back to gmin stepping (diagonal conductances to
#: ground, removed step by step): a result obtained that way deserves a look.
GMIN_STEPPING = "gmin stepping"

#: The exact text PySpice 1.5 logs (through ``logging``, not ``warnings``)
#: for ngspice releases newer than it knows.  It is filtered out of the log
#: and kept in :data:`PYSPICE_MESSAGES` so that the report can mention it.
UNSUPPORTED_VERSION = re.compile(r"^Unsupported Ngspice version \d+$")

#: Messages of PySpice's logger that were filtered out (see UNSUPPORTED_VERSION).
PYSPICE_MESSAGES: list[str] = []

_SHARED_LOCK = threading.Lock()


class SpiceError(RuntimeError):
    """ngspice did not produce the expected output."""


@dataclasses.dataclass(frozen=True)
class SpiceResult:
    """Vectors of one ngspice analysis.

    Attributes
    ----------
    plot : str
        Plot name ("Operating Point", "Transient Analysis" in batch mode;
        "op1", "tran1", ... in shared mode).
    voltages : dict of str to ndarray
        Node voltages [V] by lower-case node name (``n12``, ``ntop``).
    currents : dict of str to ndarray
        Current through each voltage source [A] by lower-case source name
        (``vt3``); SPICE's sign: positive into the source's + terminal.
    time : ndarray or None
        The time points of a transient analysis [s].
    log : str
        What ngspice printed (to scan for notes such as gmin stepping).
    backend : str
        "batch" or "shared".
    """

    plot: str
    voltages: dict
    currents: dict
    time: np.ndarray | None
    log: str
    backend: str

    @property
    def gmin_stepping(self) -> bool:
        """Whether ngspice needed gmin stepping (diagonal gmin) to find the point."""
        return GMIN_STEPPING in self.log.lower()


# --------------------------------------------------------------------- location
def ngspice_executable() -> str | None:
    """Path of the ``ngspice`` executable, or None."""
    return shutil.which("ngspice")


def ngspice_library_path() -> str | None:
    """Path of the shared library libngspice, or None.

    ``$NGSPICE_LIBRARY_PATH`` wins when it names an existing file; then the
    locations of :data:`LIBRARY_GLOBS`.
    """
    given = os.environ.get("NGSPICE_LIBRARY_PATH")
    if given and os.path.isfile(given):
        return given
    for pattern in LIBRARY_GLOBS:
        for candidate in sorted(glob.glob(pattern)):
            if os.path.isfile(candidate):
                return candidate
    return None


def pyspice_version() -> str | None:
    """Version of the installed PySpice, or None."""
    try:
        import PySpice
    except ImportError:
        return None
    return str(PySpice.__version__)


def batch_available() -> bool:
    """Whether ``ngspice -b`` can be run."""
    return ngspice_executable() is not None


def shared_available() -> bool:
    """Whether PySpice is installed and libngspice can be found."""
    return pyspice_version() is not None and ngspice_library_path() is not None


def ngspice_version() -> str:
    """Version line of the ngspice executable, e.g. "ngspice-39 (Creation Date: ...)"."""
    executable = ngspice_executable()
    if executable is None:
        raise SpiceError("ngspice is not on PATH")
    output = subprocess.run([executable, "-v"], capture_output=True, text=True, timeout=30,
                            check=False).stdout
    name = re.search(r"(ngspice-\S+)", output)
    date = re.search(r"Creation Date:\s*(.+)", output)
    if name is None:
        raise SpiceError(f"cannot read the version from 'ngspice -v': {output!r}")
    return name.group(1) + (f" (built {date.group(1).strip()})" if date else "")


# ------------------------------------------------------------------ shared mode
class _DropUnsupportedVersion(logging.Filter):
    def filter(self, record: logging.LogRecord) -> bool:
        message = record.getMessage()
        if UNSUPPORTED_VERSION.match(message):
            PYSPICE_MESSAGES.append(message)
            return False
        return True


@functools.cache
def shared_ngspice():
    """The (cached) PySpice ``NgSpiceShared`` instance bound to libngspice.

    Raises
    ------
    SpiceError
        If PySpice or the library is missing.
    """
    path = ngspice_library_path()
    if path is None or pyspice_version() is None:
        raise SpiceError("PySpice or libngspice is not available")
    # PySpice 1.5 reads NGSPICE_LIBRARY_PATH when this module is first
    # imported (NgSpiceShared.setup_platform); set both in case it already was.
    os.environ["NGSPICE_LIBRARY_PATH"] = path
    from PySpice.Spice.NgSpice import Shared

    Shared.NgSpiceShared.LIBRARY_PATH = path
    logger = logging.getLogger("PySpice.Spice.NgSpice.Shared.NgSpiceShared")
    logger.addFilter(_DropUnsupportedVersion())
    return Shared.NgSpiceShared.new_instance()


def shared_version() -> str:
    """Version of the loaded libngspice, e.g. "ngspice-39"."""
    return f"ngspice-{shared_ngspice().ngspice_version}"


# ---------------------------------------------------------------------- netlists
def with_options(netlist: str, options: Mapping[str, object] | None) -> str:
    """Insert ``.options`` lines right after the title line of ``netlist``.

    ``options`` maps names to values; a value of None writes the bare flag
    (``.options noopiter``).
    """
    if not options:
        return netlist
    items = [name if value is None else f"{name}={value}" for name, value in options.items()]
    title, _, rest = netlist.partition("\n")
    lines = [f".options {' '.join(items[k:k + 6])}" for k in range(0, len(items), 6)]
    return title + "\n" + "\n".join(lines) + "\n" + rest


# -------------------------------------------------------------------- batch mode
def _parse_raw(data: bytes) -> list[tuple[str, list[tuple[str, str]], np.ndarray]]:
    """Plots of an ngspice raw file (binary or ASCII): (name, [(var, type)], values[point, var])."""
    plots = []
    position = 0
    while position < len(data):
        header: dict[str, str] = {}
        variables: list[tuple[str, str]] = []
        while True:
            end = data.index(b"\n", position)
            line = data[position:end].decode("ascii", "replace")
            position = end + 1
            if line.startswith("Variables:"):
                count = int(header["No. Variables"])
                for _ in range(count):
                    end = data.index(b"\n", position)
                    fields = data[position:end].decode("ascii").split()
                    position = end + 1
                    variables.append((fields[1], fields[2]))
                continue
            if line.startswith(("Binary:", "Values:")):
                kind = line[:-1]
                break
            key, _, value = line.partition(":")
            header[key.strip()] = value.strip()
        if "complex" in header.get("Flags", ""):
            raise SpiceError("complex raw files are not supported")
        count, points = len(variables), int(header["No. Points"])
        if kind == "Binary":
            size = 8 * count * points
            values = np.frombuffer(data[position:position + size], dtype="<f8")
            position += size
        else:
            numbers = []
            for _ in range(points * count):
                end = data.index(b"\n", position)
                fields = data[position:end].split()
                position = end + 1
                numbers.append(float(fields[-1]))
            values = np.array(numbers)
        plots.append((header.get("Plotname", ""), variables,
                      np.array(values).reshape(points, count)))
        while position < len(data) and data[position:position + 1] in (b"\n", b"\r"):
            position += 1
    return plots


def _result_from_columns(plot: str, names: list[str], columns: list[np.ndarray], log: str,
                         backend: str) -> SpiceResult:
    voltages, currents, time = {}, {}, None
    for name, column in zip(names, columns, strict=True):
        name = name.lower()
        if name == "time":
            time = column
        elif name.startswith("i(") and name.endswith(")"):
            currents[name[2:-1]] = column
        elif name.endswith("#branch"):
            currents[name[:-len("#branch")]] = column
        elif name.startswith("v(") and name.endswith(")"):
            voltages[name[2:-1]] = column
        elif not name.startswith("@"):
            voltages[name] = column
    return SpiceResult(plot=plot, voltages=voltages, currents=currents, time=time, log=log,
                       backend=backend)


def run_batch(netlist_path: str | os.PathLike, *, options: Mapping[str, object] | None = None,
              timeout: float = 300.0) -> SpiceResult:
    """Run ``ngspice -b -r <raw>`` on a ``.control``-free netlist and read the raw file.

    Parameters
    ----------
    netlist_path : path
        The netlist, with one analysis line (``.op`` or ``.tran``).
    options : mapping, optional
        ``.options`` to add (a modified copy is run; the file is untouched).
    timeout : float
        Seconds before the run is abandoned.

    Returns
    -------
    SpiceResult
        The last analysis of the file.
    """
    executable = ngspice_executable()
    if executable is None:
        raise SpiceError("ngspice is not on PATH")
    netlist_path = pathlib.Path(netlist_path)
    with tempfile.TemporaryDirectory(prefix="refdem-ngspice-") as work:
        work_path = pathlib.Path(work)
        netlist = netlist_path.resolve()
        if options:
            netlist = work_path / netlist_path.name
            netlist.write_text(with_options(netlist_path.read_text(), options))
        raw = work_path / "out.raw"
        # cwd: a fresh directory, so no stray ./.spiceinit is read.
        done = subprocess.run([executable, "-b", "-r", str(raw), str(netlist)], cwd=work,
                              capture_output=True, text=True, timeout=timeout, check=False)
        log = done.stdout + done.stderr
        errors = [line for line in log.splitlines() if line.lstrip().lower().startswith("error")]
        if done.returncode != 0 or not raw.is_file() or errors:
            raise SpiceError(f"ngspice -b failed (exit {done.returncode}):\n{log[-3000:]}")
        plots = _parse_raw(raw.read_bytes())
    if not plots:
        raise SpiceError(f"ngspice wrote an empty raw file:\n{log[-3000:]}")
    name, variables, values = plots[-1]
    return _result_from_columns(name, [v for v, _ in variables], list(values.T), log, "batch")


# ------------------------------------------------------------------- shared mode
def run_shared(netlist_text: str, *, options: Mapping[str, object] | None = None
               ) -> SpiceResult:
    """Run a ``.control``-free netlist in libngspice (PySpice) and read its vectors.

    Parameters
    ----------
    netlist_text : str
        The netlist, with one analysis line.
    options : mapping, optional
        ``.options`` to add.

    Returns
    -------
    SpiceResult
    """
    ngspice = shared_ngspice()
    text = with_options(netlist_text, options)
    with _SHARED_LOCK:
        ngspice.destroy()
        ngspice.load_circuit(text)
        log = ngspice.stdout
        try:
            ngspice.run()
            log = "\n".join([log, ngspice.stdout, ngspice.stderr])
            plot_name = ngspice.last_plot
            if plot_name == "const":
                raise SpiceError(f"ngspice produced no analysis:\n{log[-3000:]}")
            plot = ngspice.plot(None, plot_name)
            names = list(plot)
            # Vector data: the float64 copies PySpice made of ngspice's vectors.
            columns = [np.asarray(plot[name].to_waveform(to_real=True), dtype=float).reshape(-1)
                       for name in names]
        finally:
            ngspice.remove_circuit()
            ngspice.destroy()
    return _result_from_columns(plot_name, names, columns, log, "shared")


# ----------------------------------------------------- refdem's netlist conventions
def node_potentials(result: SpiceResult, nodes: np.ndarray, *, point: int = -1) -> np.ndarray:
    """Potentials [V] of particles ``nodes`` (nodes ``n<i>`` of io.write_spice)."""
    return np.array([result.voltages[f"n{int(i)}"][point] for i in nodes])


def electrode_currents(result: SpiceResult, top: np.ndarray, bottom: np.ndarray, *,
                       point: int = -1) -> dict[str, object]:
    """Electrode currents of an io.write_spice netlist in refdem's sign convention.

    Returns a mapping with ``top`` and ``bottom`` (I_top, I_bottom [A],
    positive into the network), ``top_nodes`` and ``bottom_nodes`` (the
    current entering the network at each electrode particle [A]) and
    ``source`` (``-I(Vtop)``, which must equal ``top``).
    """
    top_nodes = np.array([result.currents[f"vt{int(i)}"][point] for i in top])
    # VB<i> n<i> 0: SPICE's current flows from n<i> through the source to
    # ground, i.e. out of the network.
    bottom_nodes = -np.array([result.currents[f"vb{int(i)}"][point] for i in bottom])
    return {"top": float(np.sum(top_nodes)), "bottom": float(np.sum(bottom_nodes)),
            "top_nodes": top_nodes, "bottom_nodes": bottom_nodes,
            "source": -float(result.currents["vtop"][point])}
