"""Measured records as they come: force and acceleration samples from a CSV or ``.npz`` file,
read strictly.

A record is read by *name*, never by position: the forces are the columns ``u1, u2, …``, the
accelerations ``y1, y2, …`` (or ``acc1, …``), the time ``t`` or ``time`` (seconds) or ``t_ms`` /
``time_ms`` (milliseconds), each channel ordered by its number whatever the column order of the
file.  A column the reader does not recognize is refused, unless the columns are chosen
explicitly (``time=``, ``inputs=``, ``outputs=``), in which case the others are ignored and
listed in :attr:`Record.ignored`.  Nothing is guessed silently:

- the text is UTF-8 (a byte-order mark is accepted); UTF-16, binary data, NUL bytes and lines
  longer than :data:`MAX_LINE` characters are refused before any parsing, so a hostile file
  cannot pull gigabytes into memory;
- the delimiter is a comma, a semicolon or a tab (whichever the header uses), or else
  whitespace, and header names may be quoted;
- every value is a finite real number of magnitude at most ``1e100``; the first that is not is
  named by its line and column;
- the time column must increase in equal steps within 1 % of a step (what printing with a
  fixed number of decimals leaves); the sampling time is the mean step, and a ``ts`` argument
  that contradicts it by more than that is refused;
- the content decides the format, and a suffix that contradicts the content (a CSV named
  ``.npz``, an archive named ``.csv``) is refused.

An ``.npz`` record holds arrays ``u`` (N, m), ``y_acc`` (N, p) and optionally a scalar ``ts``;
booleans, complex numbers and other members are refused.
"""

from __future__ import annotations

import codecs
import csv
import re
import warnings
from dataclasses import dataclass, field

import numpy as np

from ._npz import Member, input_file, read_npz, sniff
from ._results import Result
from ._validation import MAX_ABS
from .errors import FileFormatError, InputError
from .resources import check_memory, memory_budget

__all__ = ["Record", "read_record", "is_record_header", "MAX_LINE", "TIME_RTOL"]

#: Longest line (characters) of a CSV record.
MAX_LINE = 65536
#: Largest deviation of the time column from equal steps, relative to the step.
TIME_RTOL = 0.01

_TIME_NAMES = {"t": 1.0, "time": 1.0, "t_s": 1.0, "time_s": 1.0, "t_ms": 1e-3, "time_ms": 1e-3}
_INPUT = re.compile(r"u(\d+)")
_OUTPUT = re.compile(r"(y|acc)(\d+)")


def is_record_header(names) -> bool:
    """Whether lower-case column names are those of a record the reader accepts without
    choosing columns: time, ``u<k>`` and ``y<k>``/``acc<k>`` names only, with forces.

    Parameters
    ----------
    names : sequence of str
        Column names.

    Returns
    -------
    bool
    """
    known = [n in _TIME_NAMES or _INPUT.fullmatch(n) or _OUTPUT.fullmatch(n) for n in names]
    return all(known) and any(_INPUT.fullmatch(n) for n in names)


@dataclass(frozen=True, eq=False)
class Record(Result):
    """A force/acceleration record and where each of its parts came from.

    Attributes
    ----------
    u : (N, m) ndarray
        Forces.
    y_acc : (N, p) ndarray
        Accelerations.
    ts : float
        Sampling time (s).
    columns : dict
        ``{"time": name or None, "u": [names], "y_acc": [names]}``: the columns used, in
        channel order.
    ignored : list of str
        Columns present but not used (only when the columns were chosen explicitly).
    ts_source : str
        ``"time column"``, ``"ts argument"`` (agreeing with the time column, or without one)
        or ``"file"`` (the ``ts`` of an .npz record).
    source : str
        The file.
    """

    u: np.ndarray
    y_acc: np.ndarray
    ts: float
    columns: dict = field(default_factory=dict)
    ignored: list = field(default_factory=list)
    ts_source: str = ""
    source: str = ""

    @property
    def n_samples(self) -> int:
        return int(self.u.shape[0])

    def describe(self) -> str:
        """One line saying which columns were used and where ts came from.

        Returns
        -------
        str
        """
        c = self.columns
        text = (f"{self.n_samples} samples; forces {c.get('u')}, accelerations "
                f"{c.get('y_acc')}, ts={self.ts:g} s from the {self.ts_source}")
        if c.get("time"):
            text += f" ({c['time']})"
        if self.ignored:
            text += f"; ignored columns {self.ignored}"
        return text

    def __repr__(self) -> str:
        return f"Record({self.source}: {self.describe()})"


def read_record(path, *, ts: float | None = None, time: str | None = None,
                inputs=None, outputs=None) -> Record:
    """Read a force/acceleration record from a CSV or ``.npz`` file, strictly (module docstring).

    Parameters
    ----------
    path : str or Path
        The file.
    ts : float, keyword-only, optional
        Sampling time (s); needed when the record has no time column, checked against it
        when it has one.
    time : str, keyword-only, optional
        Name of the time column (seconds), choosing the columns explicitly.
    inputs, outputs : sequence of str, keyword-only, optional
        Names of the force and acceleration columns, in channel order.  Giving any of
        `time`, `inputs`, `outputs` ignores (and lists) the other columns.

    Returns
    -------
    Record

    Raises
    ------
    InputError
        Naming the file, and the line and column where it applies, what was found and what
        was expected.
    FileFormatError
        If the content is not a record (binary, UTF-16, an archive with other members).
    ResourceError
        If the record would not fit in the memory budget.
    """
    path = input_file(path, "record")
    if ts is not None:
        from ._validation import as_positive_scalar
        ts = as_positive_scalar(ts, "ts")
    kind = sniff(path)
    suffix = path.suffix.lower()
    if kind == "npz":
        if suffix not in (".npz", ""):
            raise FileFormatError(f"{path}: holds an .npz (zip) archive but is named "
                                  f"{path.suffix}; rename it to .npz.")
        if time is not None or inputs is not None or outputs is not None:
            raise InputError(f"{path}: an .npz record has arrays u and y_acc; the column "
                             "options are for CSV records.")
        return _read_npz_record(path, ts)
    if kind == "npy":
        raise FileFormatError(f"{path}: a single .npy array (np.save); a record is a CSV or an "
                              ".npz archive with arrays u and y_acc (np.savez).")
    if kind == "utf-16":
        raise FileFormatError(f"{path}: UTF-16 text; save the record as UTF-8.")
    if kind == "binary":
        raise FileFormatError(f"{path}: binary data (NUL bytes); a record is UTF-8 text (CSV) "
                              "or an .npz archive.")
    if suffix == ".npz":
        raise FileFormatError(f"{path}: named .npz but holds text (a CSV?); rename it to .csv.")
    return _read_csv_record(path, ts, time, inputs, outputs)


# --- CSV ------------------------------------------------------------------------------------

def _scan_text(path) -> tuple[list[str], int]:
    """The first lines (for the header) and the number of lines; refuses NUL bytes, invalid
    UTF-8 and over-long lines while reading 1 MiB at a time."""
    decoder = codecs.getincrementaldecoder("utf-8")()
    head: list[str] = []
    partial, n_lines, offset = "", 0, 0
    with open(path, "rb") as fh:
        while True:
            chunk = fh.read(2**20)
            if b"\x00" in chunk:
                raise FileFormatError(f"{path}: NUL byte at offset {offset + chunk.index(0)}; "
                                      "a record is UTF-8 text.")
            try:
                text = decoder.decode(chunk, final=not chunk)
            except UnicodeDecodeError as err:
                bad = err.object[err.start:err.start + 1]  # a decode error has a byte
                where = offset + err.start if chunk else "the end"
                raise FileFormatError(f"{path}: not UTF-8 text (byte 0x{bad[0]:02x} at offset "
                                      f"{where}).") from None
            lines = (partial + text).split("\n")
            partial = lines.pop()
            for line in lines:
                if len(line) > MAX_LINE:
                    raise FileFormatError(f"{path}: line {n_lines + 1} is longer than "
                                          f"{MAX_LINE} characters; not a CSV record.")
                n_lines += 1
                if len(head) < 64:
                    head.append(line)
            if len(partial) > MAX_LINE:
                raise FileFormatError(f"{path}: line {n_lines + 1} is longer than {MAX_LINE} "
                                      "characters; not a CSV record.")
            offset += len(chunk)
            if not chunk:
                break
    if partial:
        n_lines += 1
        if len(head) < 64:
            head.append(partial)
    return head, n_lines


def _header(path, head: list[str]) -> tuple[int, str | None, list[str]]:
    """(line index of the header, delimiter, lower-case names)."""
    for index, raw in enumerate(head):  # noqa: B007 - index is the header's line
        line = raw.lstrip("\ufeff").strip()
        if line and not line.startswith("#"):
            break
    else:
        raise InputError(f"{path}: no header line; the first line should name the columns "
                         "(t, u1, u2, ..., y1, y2, ...).")
    counts = {d: line.count(d) for d in (",", ";", "\t")}
    delim = max(counts, key=lambda d: counts[d]) if max(counts.values()) > 0 else None
    if delim is None:
        names = line.split()  # whitespace-delimited (or a single column)
    else:
        names = next(csv.reader([line], delimiter=delim, quotechar='"', skipinitialspace=True))
    names = [n.strip().strip('"').strip("'").strip() for n in names]
    names = [n if n == "T" else n.lower() for n in names]  # T (temperature?) is not t
    if all(_is_number(n) for n in names):
        raise InputError(f"{path}: line {index + 1} holds numbers, not column names; the first "
                         "line should name the columns (t, u1, u2, ..., y1, y2, ...). A record "
                         "with one column per sample is transposed.")
    empty = [i + 1 for i, n in enumerate(names) if not n]
    if empty:
        raise InputError(f"{path}: header column(s) {empty} have no name.")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"{path}: duplicate column name(s) {dup} in the header.")
    return index, delim, names


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True


def _channels(path, names, pattern, role) -> list[int]:
    """Indices of the columns matching `pattern`, in the order of their channel number."""
    found: dict[int, int] = {}
    prefixes = set()
    for i, name in enumerate(names):
        match = pattern.fullmatch(name)
        if match:
            number = int(match.groups()[-1])
            prefixes.add(match.group(1) if match.re is _OUTPUT else "u")
            if number in found:
                raise InputError(f"{path}: two {role} columns are channel {number} "
                                 f"({names[found[number]]!r} and {name!r}).")
            found[number] = i
    if len(prefixes) > 1:
        raise InputError(f"{path}: the acceleration columns mix the names y<k> and acc<k> "
                         f"({sorted(names[i] for i in found.values())}); use one.")
    numbers = sorted(found)
    if numbers and numbers != list(range(1, len(numbers) + 1)):
        raise InputError(f"{path}: the {role} channels should be numbered 1 to {len(numbers)}; "
                         f"found {[names[found[k]] for k in numbers]}.")
    return [found[k] for k in numbers]


def _select(path, names, time, inputs, outputs):
    """(time index or None, time scale, input indices, output indices, ignored names)."""
    if time is None and inputs is None and outputs is None:
        tcols = [i for i, n in enumerate(names) if n in _TIME_NAMES]
        if len(tcols) > 1:
            raise InputError(f"{path}: more than one time column ({[names[i] for i in tcols]}).")
        ucols = _channels(path, names, _INPUT, "force")
        ycols = _channels(path, names, _OUTPUT, "acceleration")
        used = set(tcols) | set(ucols) | set(ycols)
        unknown = [n for i, n in enumerate(names) if i not in used]
        if unknown:
            raise InputError(f"{path}: unrecognized column(s) {unknown}. Name the forces u1, "
                             "u2, ..., the accelerations y1, ... or acc1, ..., the time t (s) "
                             "or t_ms; or choose the columns explicitly (--time, --inputs, "
                             "--outputs), which ignores the others.")
        if not ucols or not ycols:
            raise InputError(f"{path}: need force columns u1, u2, ... and acceleration columns "
                             f"y1, ... or acc1, ...; found {names}.")
        tcol = tcols[0] if tcols else None
        return tcol, (_TIME_NAMES[names[tcol]] if tcol is not None else 1.0), ucols, ycols, []

    def index(name, role):
        key = str(name).strip().lower()
        if key not in names:
            raise InputError(f"{path}: no column {name!r} (the {role}); the header names "
                             f"{names}.")
        return names.index(key)

    if inputs is None or outputs is None:
        raise InputError(f"{path}: choosing columns explicitly needs both the force (inputs) "
                         "and the acceleration (outputs) columns.")
    ucols = [index(n, "force") for n in _names(inputs)]
    ycols = [index(n, "acceleration") for n in _names(outputs)]
    if time is None:  # a column with a standard time name is still the time
        standard = [n for n in names if n in _TIME_NAMES]
        time = standard[0] if len(standard) == 1 else None
    tcol = None if time is None else index(time, "time")
    chosen = ([] if tcol is None else [tcol]) + ucols + ycols
    if len(set(chosen)) != len(chosen):
        raise InputError(f"{path}: a column is chosen twice ({[names[i] for i in chosen]}).")
    ignored = [n for i, n in enumerate(names) if i not in chosen]
    scale = _TIME_NAMES.get(names[tcol], 1.0) if tcol is not None else 1.0
    return tcol, scale, ucols, ycols, ignored


def _names(value) -> list[str]:
    if isinstance(value, str):
        value = value.split(",")
    names = [str(v).strip() for v in value]
    if not names or not all(names):
        raise InputError(f"column names should be a non-empty list; got {value!r}.")
    return names


def _read_csv_record(path, ts, time, inputs, outputs) -> Record:
    head, n_lines = _scan_text(path)
    index, delim, names = _header(path, head)
    tcol, tscale, ucols, ycols, ignored = _select(path, names, time, inputs, outputs)
    check_memory(8.0 * 4 * max(n_lines, 1) * len(names),
                 f"reading {n_lines} lines of {len(names)} columns",
                 "Split the record or keep only the columns needed.")
    usecols = ([] if tcol is None else [tcol]) + ucols + ycols
    data = _parse(path, index, delim, names, usecols)
    if data.shape[0] == 0:
        raise InputError(f"{path}: no data rows after the header.")
    _check_values(path, data, [names[i] for i in usecols], index)
    k = 0
    file_ts = None
    if tcol is not None:
        printed = _printed_resolution(head[index + 1:], delim, tcol) * tscale
        file_ts = _time_step(path, data[:, 0] * tscale, names[tcol], index, printed)
        k = 1
    u = data[:, k:k + len(ucols)]
    y = data[:, k + len(ucols):]
    ts, ts_source = _resolve_ts(path, ts, file_ts, "time column")
    columns = {"time": None if tcol is None else names[tcol], "u": [names[i] for i in ucols],
               "y_acc": [names[i] for i in ycols]}
    return Record(u=np.ascontiguousarray(u), y_acc=np.ascontiguousarray(y), ts=ts,
                  columns=columns, ignored=ignored, ts_source=ts_source, source=str(path))


def _parse(path, index, delim, names, usecols) -> np.ndarray:
    try:
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="loadtxt: input contained no data")
            return np.loadtxt(path, delimiter=delim, skiprows=index + 1, ndmin=2, comments="#",
                              usecols=usecols, encoding="utf-8-sig", quotechar='"',
                              dtype=float)
    except ValueError as err:
        text = " ".join(str(err).split())
    _locate_bad_value(path, index, delim, names, usecols)
    raise InputError(f"{path}: malformed CSV ({text[:150]}).")  # pragma: no cover - fallback


def _locate_bad_value(path, index, delim, names, usecols) -> None:
    """Raise an InputError naming the first line and column that is not a number."""
    with open(path, encoding="utf-8-sig", newline="") as fh:
        for _ in range(index + 1):
            fh.readline()
        reader = csv.reader(fh, delimiter=delim or " ", quotechar='"',
                            skipinitialspace=True)
        for line_no, row in enumerate(reader, start=index + 2):
            if not row or row[0].lstrip().startswith("#"):
                continue
            if len(row) != len(names):
                raise InputError(f"{path}: line {line_no} has {len(row)} fields; the header "
                                 f"names {len(names)} columns.")
            for i in usecols:
                field_ = row[i].strip()
                try:
                    float(field_)
                except ValueError:
                    hint = (" (complex values are not accepted)" if re.fullmatch(
                        r"\(?[-+0-9.eE]+[-+][0-9.eE]*[jJ]\)?", field_) else "")
                    raise InputError(f"{path}: line {line_no}, column {names[i]!r}: "
                                     f"{field_[:40]!r} is not a real number{hint}.") from None


def _check_values(path, data, used_names, index=None) -> None:
    """Finite values of moderate size; `index` is the header's line index (None: an array)."""
    def where(row, col):
        place = f"row {row}" if index is None else f"line {index + 2 + row}"
        return f"{path}: {place}, column {used_names[col]!r}"

    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise InputError(f"{where(row, col)} is {data[row, col]}; a record needs finite values "
                         f"({int(bad.sum())} non-finite in all).")
    big = np.abs(data) > MAX_ABS
    if big.any():
        row, col = np.argwhere(big)[0]
        raise InputError(f"{where(row, col)} is {data[row, col]:.3g}; values beyond "
                         f"{MAX_ABS:g} are refused (their squares overflow); rescale the units.")


#: The printed precision widens the time tolerance up to this share of a step, no further.
TIME_PRINTED_MAX = 0.1


def _printed_resolution(lines, delim, col) -> float:
    """Half a unit of the last digit the time column is printed with (0 if unknown).

    From the first data lines: ``0.000021`` has 6 decimals, so its rounding is up to 5e-7.
    """
    decimals = -1
    for line in lines:
        fields = line.split(delim) if delim else line.split()
        if col >= len(fields):
            continue
        text = fields[col].strip().strip('"').lower()
        if "e" in text or not text:
            return 0.0  # exponent notation: keeps its own significant digits
        if "." in text:
            decimals = max(decimals, len(text) - text.index(".") - 1)
        else:
            decimals = max(decimals, 0)
    return 0.0 if decimals < 0 else 0.5 * 10.0 ** (-decimals)


def _time_step(path, t, name, index, printed: float) -> float:
    if t.size < 2:
        raise InputError(f"{path}: one sample; a record needs at least two.")
    dt = np.diff(t)
    if not np.all(dt > 0):
        row = int(np.argmax(~(dt > 0)))
        raise InputError(f"{path}: the time column {name!r} does not increase at line "
                         f"{index + 3 + row} ({t[row]:.12g} then {t[row + 1]:.12g}).")
    step = (t[-1] - t[0]) / (t.size - 1)
    # Equal steps to 1 % of a step, or to the precision the column is printed with (two
    # roundings: this sample's and the first's), whichever is larger, but never more than
    # 10 % of a step: a column printed too coarsely to show its steps cannot vouch for them.
    tol = max(TIME_RTOL * step, min(2.0 * printed * (1 + 1e-9), TIME_PRINTED_MAX * step))
    median = float(np.median(dt))
    jumps = np.nonzero(np.abs(dt - median) > 2 * tol)[0]  # one step: two roundings each end
    if jumps.size:
        row = int(jumps[0])
        raise InputError(f"{path}: the time column {name!r} should increase in equal steps; "
                         f"from line {index + 2 + row} to {index + 3 + row} it steps "
                         f"{dt[row]:.6g} s against {median:.6g} s elsewhere (tolerance "
                         f"{2 * tol:.3g} s: twice {TIME_RTOL:g} of a step or the printed "
                         f"precision): a missing or repeated sample, or jitter.")
    dev = np.abs((t - t[0]) - step * np.arange(t.size))
    worst = int(np.argmax(dev))
    if dev[worst] > tol:
        raise InputError(f"{path}: the time column {name!r} should increase in equal steps; "
                         f"at line {index + 2 + worst} it is {dev[worst]:.3g} s off the mean "
                         f"step {step:.6g} s (tolerance {tol:.3g} s: {TIME_RTOL:g} of a step "
                         f"or the printed precision, whichever is larger): a missing or "
                         f"repeated sample, or jitter.")
    return float(step)


def _resolve_ts(path, ts, file_ts, where) -> tuple[float, str]:
    if ts is None and file_ts is None:
        raise InputError(f"{path}: no sampling time: add a time column (t, in s) or pass ts "
                         "(--ts).")
    if ts is None:
        return float(file_ts), where
    if file_ts is not None and abs(ts - file_ts) > TIME_RTOL * file_ts:
        raise InputError(f"{path}: --ts {ts:g} s contradicts the record's {where} "
                         f"({file_ts:.6g} s); drop --ts or fix the record.")
    return float(ts), "ts argument"


# --- npz ------------------------------------------------------------------------------------

def _read_npz_record(path, ts) -> Record:
    budget = memory_budget() // 4
    signal = Member(kinds="fiu", ndim=(1, 2), max_bytes=budget)
    schema = {"u": signal, "y_acc": signal, "ts": Member(kinds="fiu", ndim=(0, 1),
                                                         required=False, max_bytes=64)}
    arrays = read_npz(path, schema, what="record (.npz with arrays u, y_acc and optionally ts)")
    out = {}
    for name in ("u", "y_acc"):
        a = arrays[name].astype(float)
        a = a[:, None] if a.ndim == 1 else a
        if a.shape[0] < a.shape[1]:
            raise InputError(f"{path}: {name} has shape {a.shape}: fewer samples than "
                             f"channels. Samples go along the first axis, (N, channels); "
                             f"transpose it.")
        _check_values(path, a, [f"{name}[:, {j}]" for j in range(a.shape[1])])
        out[name] = a
    if out["u"].shape[0] != out["y_acc"].shape[0]:
        raise InputError(f"{path}: u has {out['u'].shape[0]} samples and y_acc "
                         f"{out['y_acc'].shape[0]}; they should be equal.")
    file_ts = None
    if "ts" in arrays:
        t = arrays["ts"].astype(float).ravel()
        if t.size != 1 or not np.isfinite(t[0]) or not t[0] > 0:
            raise InputError(f"{path}: ts should be one positive number of seconds; got "
                             f"{arrays['ts'].tolist()}.")
        file_ts = float(t[0])
    ts_value, source = _resolve_ts(path, ts, file_ts, "file")
    m, p = out["u"].shape[1], out["y_acc"].shape[1]
    return Record(u=out["u"], y_acc=out["y_acc"], ts=ts_value,
                  columns={"time": None, "u": [f"u[:, {j}]" for j in range(m)],
                           "y_acc": [f"y_acc[:, {j}]" for j in range(p)]},
                  ignored=[], ts_source=source, source=str(path))
