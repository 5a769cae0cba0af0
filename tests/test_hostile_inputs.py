"""The hostile-input corpus: every case runs the command line in-process on a file or argument
built to break it, and asserts

- the exit code (by class: 2 input, 3 numerical, 4 not certified, 5 solver, 130 interrupted,
  1 internal, 0 accepted);
- no traceback, and exactly one ``workbench …:`` message line naming what was wrong;
- a fragment of that message;
- that every file that existed before the call is unchanged (bytes and mode) and that no file
  appeared except the expected output (so no ``.tmp`` debris);
- for the cases that are accepted, that the answer is the right one (a record with its columns
  shuffled gives the same model, with the biases on the right channels);
- that the case took under 60 s.

The classes are those of the hostile-input issue: files that lie (records, model and design
files, TOML), outputs that could destroy, arguments out of range, resources.  The corpus is the
project's own, written against the classes, not against one tester's examples.
"""

from __future__ import annotations

import dataclasses
import hashlib
import io
import json
import os
import shutil
import stat
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from file_edits import arrays_meta as _arrays_meta
from file_edits import edit as _edit
from golden_messages import check_message

import workbench as wb
from workbench import cli, files

ROOT = os.geteuid() == 0 if hasattr(os, "geteuid") else False
needs_non_root = pytest.mark.skipif(ROOT, reason="root bypasses file permissions")

PAPER_TOML = """[plant]
M = [[1.0, 0.0], [0.0, 1.0]]
C = [[0.2, -0.1], [-0.1, 0.1]]
K = [[2.0, -1.0], [-1.0, 1.0]]
F = [[1.0, 0.0], [0.0, 1.0]]
ts = 0.001
"""


@dataclasses.dataclass
class Golden:
    dir: Path
    record: Path
    header: list
    rows: list
    data: object  # u, y_acc, y_pos of the record
    model: Path
    design: Path
    design_10ms: Path
    plant: Path
    chain: Path


@pytest.fixture(scope="module")
def golden(tmp_path_factory):
    return make_golden(tmp_path_factory.mktemp("golden"))


def make_golden(d: Path) -> Golden:
    """The valid files every case starts from: a 2 s record of the paper's plant, its model
    and design, a 10 ms design, and plant files."""
    plant = wb.two_mass_plant()
    data = wb.simulate_experiment(plant, duration=2.0, seed=3)
    data.to_csv(d / "rec.csv")
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, 4, block_rows=20)
    comp = wb.compliance_from_inertance(model)
    files.save_model(d / "model.npz", model, comp)
    design = wb.design_lqg(model, comp)
    files.save_design(d / "design.npz", design, model, comp)
    p10 = wb.two_mass_plant(ts=0.01)
    d10 = wb.simulate_experiment(p10, duration=20.0, seed=3)
    m10 = wb.identify_inertance(d10.u, d10.y_acc, p10.ts, 4)
    c10 = wb.compliance_from_inertance(m10)
    files.save_design(d / "design10.npz", wb.design_lqg(m10, c10), m10, c10)
    (d / "plant.toml").write_text(PAPER_TOML)
    (d / "chain.toml").write_text(
        "[plant]\nM = [[1.0,0,0],[0,1.0,0],[0,0,1.0]]\n"
        "C = [[0.3,-0.1,0],[-0.1,0.2,-0.1],[0,-0.1,0.1]]\n"
        "K = [[2.0,-1,0],[-1,2.0,-1],[0,-1,1.0]]\nF = [[1.0,0],[0,0],[0,1.0]]\nts = 0.001\n")
    np.savez(d / "signals.npz", u=data.u, y_acc=data.y_acc, y_pos=data.y_pos)
    return load_golden(d)


def load_golden(d: Path) -> Golden:
    """The golden files of :func:`make_golden` read back (a fresh process reuses them)."""
    import types

    lines = (d / "rec.csv").read_text().splitlines()
    with np.load(d / "signals.npz") as z:
        data = types.SimpleNamespace(**{k: z[k] for k in z.files})
    return Golden(d, d / "rec.csv", lines[0].split(","), [r.split(",") for r in lines[1:]],
                  data, d / "model.npz", d / "design.npz", d / "design10.npz",
                  d / "plant.toml", d / "chain.toml")


# --- helpers that build hostile files ------------------------------------------------------

def _csv(path: Path, header, rows, *, delim=",", prefix="", newline="\n", encoding="utf-8"):
    text = prefix + newline.join([delim.join(header)] + [delim.join(r) for r in rows]) + newline
    path.write_bytes(text.encode(encoding))
    return path


def _cols(g, order):
    """The golden record with its columns in `order` (indices into t,u1,u2,y1,y2)."""
    return [g.header[i] for i in order], [[r[i] for i in order] for r in g.rows]


def _set(rows, i, j, value):
    rows = [list(r) for r in rows]
    rows[i][j] = value
    return rows


def _zip_member(path, members: dict, *, compress=False):
    """An archive with raw members (name -> bytes)."""
    mode = zipfile.ZIP_DEFLATED if compress else zipfile.ZIP_STORED
    with zipfile.ZipFile(path, "w", mode) as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return path


def _npy_bytes(arr=None, *, header_shape=None, dtype="<f8"):
    """The bytes of an .npy member; `header_shape` lets the header lie about the shape."""
    buf = io.BytesIO()
    if header_shape is None:
        np.lib.format.write_array(buf, np.asarray(arr), allow_pickle=False)
        return buf.getvalue()
    header = {"descr": dtype, "fortran_order": False, "shape": header_shape}
    np.lib.format.write_array_header_1_0(buf, header)
    return buf.getvalue() + b"\0" * 64


def _npz_record(path, **arrays):
    np.savez(path, **arrays)
    return path


# --- the cases -----------------------------------------------------------------------------

@dataclasses.dataclass
class Case:
    name: str
    build: Callable  # (tmp_path, golden) -> argv
    code: int
    fragment: str
    creates: tuple = ()  # files the call may create or replace
    check: Callable | None = None  # (tmp_path, golden, out, err) -> None
    non_root: bool = False  # needs file permissions to be enforced


CASES: list[Case] = []


def case(name, code, fragment, creates=(), check=None, non_root=False):
    def deco(build):
        CASES.append(Case(name, build, code, fragment, creates, check, non_root))
        return build
    return deco


def identify(path, *extra, out="out.npz"):
    """The command runs in the case's directory, so the relative output lands there."""
    return ["identify", path, "--out", out, *extra]


E_IN, E_NUM, E_SOLVER, E_INT = cli.EXIT_INPUT, cli.EXIT_NUMERICAL, cli.EXIT_SOLVER, \
    cli.EXIT_INTERRUPTED


def _v_is_paper_bias(tmp, g, out, err):
    model, _, _ = files.load_model(tmp / "out.npz")
    np.testing.assert_allclose(model.v, wb.PAPER_BIAS, atol=1e-6)


# ---- records: the file itself ----
case("record missing", E_IN, "no such file")(lambda t, g: identify(t / "none.csv"))
case("record empty", E_IN, "the file is empty")(
    lambda t, g: identify(_touch(t / "e.csv")))
case("record is a directory", E_IN, "is a directory")(
    lambda t, g: identify(_mkdir(t / "d.csv")))
case("record is a FIFO", E_IN, "FIFO")(lambda t, g: identify(_fifo(t / "f.csv")))
case("record is a symlink loop", E_IN, "loop of symbolic links")(
    lambda t, g: identify(_loop(t / "l.csv")))
case("record is a dangling symlink", E_IN, "symbolic link to a missing file")(
    lambda t, g: identify(_dangling(t / "dl.csv")))
case("record UTF-16", E_IN, "UTF-16")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows[:50], encoding="utf-16")))
case("record binary garbage", E_IN, "binary data")(
    lambda t, g: identify(_bytes(t / "r.csv", bytes(range(256)) * 40)))
case("record NUL bytes after a valid header", E_IN, "NUL byte")(
    lambda t, g: identify(_bytes(t / "r.csv", b"t,u1,u2,y1,y2\n" + b"\0" * (8 << 20))))
case("record latin-1 byte", E_IN, "not UTF-8")(
    lambda t, g: identify(_bytes(t / "r.csv", "t,u1,u2,y1,y2\n0,1,2,3,4\u00e9\n".encode(
        "latin-1"))))
case("record header only", E_IN, "no data rows")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, [])))
case("record numbers where the header should be", E_IN, "holds numbers, not column names")(
    lambda t, g: identify(_csv(t / "r.csv", g.rows[0], g.rows[1:])))
case("record transposed", E_IN, "holds numbers")(
    lambda t, g: identify(_bytes(t / "r.csv", "\n".join(",".join(c) for c in zip(
        *g.rows[:300], strict=True)).encode())))
case("record row with a missing field", E_IN, "line 12 has 4 fields")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, [r[:4] if i == 10 else r for i, r in
                                                       enumerate(g.rows)])))
case("record text value", E_IN, "line 7, column 'y2': 'abc' is not a real number")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 5, 4, "abc"))))
case("record complex value", E_IN, "complex values are not accepted")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 5, 1, "1+2j"))))
case("record boolean value", E_IN, "'True' is not a real number")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 3, 2, "True"))))
case("record NaN value", E_IN, "line 10, column 'u1' is nan")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 8, 1, "nan"))))
case("record Inf value", E_IN, "column 'y1' is inf")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 8, 3, "inf"))))
case("record value 1e306", E_IN, "values beyond 1e+100 are refused")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 8, 3, "1e306"))))
case("record empty field", E_IN, "'' is not a real number")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 8, 3, ""))))
case("record duplicate column", E_IN, "duplicate column name(s) ['u1']")(
    lambda t, g: identify(_csv(t / "r.csv", ["t", "u1", "u1", "y1", "y2"], g.rows)))
case("record unrelated column", E_IN, "unrecognized column(s) ['yaw_rate']")(
    lambda t, g: identify(_csv(t / "r.csv", ["t", "u1", "u2", "y1", "yaw_rate"], g.rows)))
case("record temperature column T is not time", E_IN, "unrecognized column(s) ['T']")(
    lambda t, g: identify(_csv(t / "r.csv", ["T", "u1", "u2", "y1", "y2"], g.rows)))
case("record channel numbers with a gap", E_IN, "numbered 1 to 2")(
    lambda t, g: identify(_csv(t / "r.csv", ["t", "u1", "u3", "y1", "y2"], g.rows)))
case("record mixes y and acc", E_IN, "mix the names y<k> and acc<k>")(
    lambda t, g: identify(_csv(t / "r.csv", ["t", "u1", "u2", "y1", "acc2"], g.rows)))
case("record without forces", E_IN, "need force columns")(
    lambda t, g: identify(_csv(t / "r.csv", *_cols(g, [0, 3, 4]))))
case("record without accelerations", E_IN, "need force columns")(
    lambda t, g: identify(_csv(t / "r.csv", *_cols(g, [0, 1, 2]))))
case("record two time columns", E_IN, "more than one time column")(
    lambda t, g: identify(_csv(t / "r.csv", ["t", "time", "u1", "y1", "y2"], g.rows)))
case("record time goes back", E_IN, "does not increase at line")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 100, 0, "0.05"))))
case("record time NaN", E_IN, "column 't' is nan")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 100, 0, "nan"))))
case("record missing sample", E_IN, "a missing or repeated sample")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows[:500] + g.rows[501:])))
case("record time jitter of 5 % of a step", E_IN, "twice 0.01 of a step")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 700, 0, "0.70005"))))
case("record --ts contradicts the time column", E_IN, "--ts 0.002 s contradicts")(
    lambda t, g: identify(g.record, "--ts", "0.002"))
case("record without time or --ts", E_IN, "no sampling time")(
    lambda t, g: identify(_csv(t / "r.csv", *_cols(g, [1, 2, 3, 4]))))
case("record one sample", E_IN, "one sample")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows[:1])))
case("record too short for the block rows", E_IN, "samples are too few")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows[:150])))
case("record constant force", E_IN, "constant channel")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, [[r[0], "1", r[2], r[3], r[4]]
                                                       for r in g.rows])))
case("record CSV named .npz", E_IN, "named .npz but holds text")(
    lambda t, g: identify(_copy(g.record, t / "r.npz")))
case("record archive named .csv", E_IN, "holds an .npz (zip) archive but is named .csv")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc,
                                      ts=1e-3).rename(t / "r.csv") or t / "r.csv"))
case("record line longer than 64 KiB", E_IN, "longer than 65536 characters")(
    lambda t, g: identify(_csv(t / "r.csv", g.header, _set(g.rows, 3, 4, "1" * 70000))))
case("record column chosen that does not exist", E_IN, "no column 'F3' (the force)")(
    lambda t, g: identify(g.record, "--inputs", "u1,F3", "--outputs", "y1,y2"))
case("record output column chosen that does not exist", E_IN,
     "no column 'a9' (the acceleration)")(
    lambda t, g: identify(g.record, "--inputs", "u1,u2", "--outputs", "y1,a9"))
case("record column chosen twice", E_IN, "a column is chosen twice")(
    lambda t, g: identify(g.record, "--inputs", "u1,u1", "--outputs", "y1,y2"))
case("record inputs chosen without outputs", E_IN, "needs both")(
    lambda t, g: identify(g.record, "--inputs", "u1,u2"))
case("record order above what the data support", E_IN, "block_rows * p > order")(
    lambda t, g: identify(g.record, "--order", "60"))
case("record hold and decimate together", E_IN, "exclude each other")(
    lambda t, g: identify(g.record, "--hold", "2", "--decimate", "2"))

# ---- records accepted, and read right ----
case("accepted: columns shuffled", 0, "forces ['u1', 'u2']", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", *_cols(g, [4, 2, 0, 3, 1]))))
case("accepted: UTF-8 BOM", 0, "forces ['u1', 'u2']", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows, prefix="\ufeff")))
case("accepted: quoted header", 0, "accelerations ['y1', 'y2']", ("out.npz",),
     _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", [f'"{h}"' for h in g.header], g.rows)))
case("accepted: semicolons", 0, "ts=0.001 s", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows, delim=";")))
case("accepted: tabs", 0, "ts=0.001 s", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows, delim="\t")))
case("accepted: CRLF line ends", 0, "ts=0.001 s", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows, newline="\r\n")))
case("accepted: acc names and upper case", 0, "accelerations ['acc1', 'acc2']", ("out.npz",),
     _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", ["Time", "U1", "U2", "ACC1", "ACC2"], g.rows)))
case("accepted: time with 6 decimals", 0, "ts=0.001 s", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", g.header, [[f"{float(r[0]):.6f}"] + r[1:]
                                                       for r in g.rows])))
case("accepted: time in ms with 3 decimals", 0, "(t_ms)", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", ["t_ms"] + g.header[1:],
                               [[f"{1e3 * float(r[0]):.3f}"] + r[1:] for r in g.rows])))
case("accepted: epoch time stamps", 0, "ts=0.001 s", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", g.header, [[f"{1.7e9 + float(r[0]):.3f}"] + r[1:]
                                                       for r in g.rows])))
case("accepted: --ts agreeing with the time column", 0, "from the ts argument",
     ("out.npz",), _v_is_paper_bias)(lambda t, g: identify(g.record, "--ts", "0.001"))
case("accepted: comment lines", 0, "ts=0.001 s", ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", g.header, g.rows, prefix="# rig 3\n# 2026\n")))
case("accepted: explicit columns, others listed", 0, "ignored columns ['temp']",
     ("out.npz",), _v_is_paper_bias)(
    lambda t, g: identify(_csv(t / "r.csv", ["clock", "F_a", "F_b", "a1", "a2", "temp"],
                               [r + ["21.5"] for r in g.rows]),
                          "--time", "clock", "--inputs", "F_a,F_b", "--outputs", "a1,a2"))
case("accepted: explicit columns in another order", 0, "forces ['u2', 'u1']", ("out.npz",),
     lambda t, g, o, e: np.testing.assert_allclose(
         files.load_model(t / "out.npz")[0].v, wb.PAPER_BIAS[::-1], atol=1e-6))(
    lambda t, g: identify(g.record, "--inputs", "u2,u1", "--outputs", "y2,y1"))

# ---- .npz records ----
case("npz record missing y_acc", E_IN, "missing member(s) ['y_acc']")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u)))
case("npz record extra member", E_IN, "unknown member(s) ['y_pos']")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc,
                                      y_pos=g.data.y_pos)))
case("npz record complex force", E_IN, "has dtype complex128")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u * (1 + 1j), y_acc=g.data.y_acc,
                                      ts=1e-3)))
case("npz record boolean force", E_IN, "has dtype bool")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u > 0, y_acc=g.data.y_acc,
                                      ts=1e-3)))
case("npz record ts True", E_IN, "member 'ts' has dtype bool")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc, ts=True)))
case("npz record ts negative", E_IN, "ts should be one positive number")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc, ts=-1e-3)))
case("npz record ts zero", E_IN, "ts should be one positive number of seconds; got 0.0")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc, ts=0.0)))
case("npz record two ts", E_IN, "ts should be one positive number")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc,
                                      ts=[1e-3, 2e-3])))
case("npz record transposed", E_IN, "transpose it")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u.T, y_acc=g.data.y_acc.T,
                                      ts=1e-3)))
case("npz record 3-D force", E_IN, "expected 1 or 2 dimension(s)")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u[:, :, None],
                                      y_acc=g.data.y_acc, ts=1e-3)))
case("npz record object array (pickle)", E_IN, "has dtype object")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=np.array([{"a": 1}] * 4, dtype=object),
                                      y_acc=g.data.y_acc, ts=1e-3)))
case("npz record lengths differ", E_IN, "u has 2000 samples and y_acc 1999")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc[:-1],
                                      ts=1e-3)))
case("npz record NaN acceleration", E_IN, "row 5, column 'y_acc[:, 1]' is nan")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u,
                                      y_acc=_nan_at(g.data.y_acc, 5, 1), ts=1e-3)))
case("npz record --ts contradicts the file", E_IN, "contradicts the record's file")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc, ts=1e-3),
                          "--ts", "0.01"))
case("npz record with column options", E_IN, "column options are for CSV records")(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc, ts=1e-3),
                          "--inputs", "a", "--outputs", "b"))
case("npz record truncated", E_IN, "truncated or corrupted")(
    lambda t, g: identify(_truncate(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc,
                                                ts=1e-3), 0.5)))
case("npz record corrupted member", E_IN, "is corrupted")(
    lambda t, g: identify(_flip(_zip_member(t / "r.npz", {
        "u.npy": _npy_bytes(g.data.u), "y_acc.npy": _npy_bytes(g.data.y_acc)},
        compress=True), 3000)))
case("npz record .npy renamed .npz", E_IN, "a single .npy array")(
    lambda t, g: identify(_npy_file(t / "r.npz", g.data.u)))
case("npz record header claims 1e15 floats", E_IN, "claims shape (1000000000000000, 2)")(
    lambda t, g: identify(_zip_member(t / "r.npz", {
        "u.npy": _npy_bytes(header_shape=(10**15, 2)),
        "y_acc.npy": _npy_bytes(g.data.y_acc)})))
case("npz record header smaller than its data", E_IN, "announces")(
    lambda t, g: identify(_zip_member(t / "r.npz", {
        "u.npy": _npy_bytes(header_shape=(5, 2)), "y_acc.npy": _npy_bytes(g.data.y_acc)})))
case("npz record member that is not .npy", E_IN, "unknown member(s) ['notes.txt']")(
    lambda t, g: identify(_zip_member(t / "r.npz", {
        "u.npy": _npy_bytes(g.data.u), "y_acc.npy": _npy_bytes(g.data.y_acc),
        "notes.txt": b"hello"})))
case("accepted: npz record with upper-case suffix", 0, "from the file", ("out.npz",),
     _v_is_paper_bias)(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc, ts=1e-3)
                          .rename(t / "R.NPZ") or t / "R.NPZ"))
case("accepted: npz record of float32", 0, "from the file", ("out.npz",))(
    lambda t, g: identify(_npz_record(t / "r.npz", u=g.data.u.astype(np.float32),
                                      y_acc=g.data.y_acc.astype(np.float32), ts=1e-3)))

# ---- identify options ----
case("--hold -5", 2, "expected a positive int")(lambda t, g: identify(g.record, "--hold", "-5"))
case("--decimate 0", 2, "expected a positive int")(
    lambda t, g: identify(g.record, "--decimate", "0"))
case("--order 0", 2, "expected a positive int")(lambda t, g: identify(g.record, "--order", "0"))
case("--order text", 2, "expected a int")(lambda t, g: identify(g.record, "--order", "four"))
case("--order 2.5", 2, "expected a int")(lambda t, g: identify(g.record, "--order", "2.5"))
case("--ts 0", 2, "expected a positive float")(lambda t, g: identify(g.record, "--ts", "0"))
case("--ts nan", 2, "expected a positive float")(lambda t, g: identify(g.record, "--ts", "nan"))
case("--ts -1", 2, "expected a positive float")(lambda t, g: identify(g.record, "--ts", "-1"))
case("--ts inf", 2, "expected a positive float")(lambda t, g: identify(g.record, "--ts", "inf"))
case("--block-rows 1", E_IN, "block_rows should be >= 2")(
    lambda t, g: identify(g.record, "--block-rows", "1"))
case("--compliance unknown", 2, "invalid choice")(
    lambda t, g: identify(g.record, "--compliance", "magic"))
case("--inputs empty name", 2, "expected comma-separated column names")(
    lambda t, g: identify(g.record, "--inputs", "u1,,u2", "--outputs", "y1"))


# ---- model files (design's input) ----
def design(t, model, *extra):
    return ["design", model, "--out", t / "d.npz", *extra]


case("model missing", E_IN, "no such file")(lambda t, g: design(t, t / "none.npz"))
case("model is a CSV record", E_IN, "holds a record, expected a model")(
    lambda t, g: design(t, _copy(g.record, t / "m.npz")))
case("model is a CSV of something else", E_IN, "not an .npz archive: the file is text")(
    lambda t, g: design(t, _bytes(t / "m.npz", b"name,value\nx,1\n")))
case("model is binary data", E_IN, "not an .npz archive: the file is binary data of another")(
    lambda t, g: design(t, _bytes(t / "m.npz", b"\x7fELF\x02\x01\x01\x00" * 64)))
case("model is UTF-16 text", E_IN, "not an .npz archive: the file is UTF-16 text")(
    lambda t, g: design(t, _bytes(t / "m.npz", "name,value\n".encode("utf-16"))))
case("model is a .npy", E_IN, "a single .npy array")(
    lambda t, g: design(t, _npy_file(t / "m.npz", np.eye(3))))
case("model truncated", E_IN, "truncated or corrupted")(
    lambda t, g: design(t, _truncate(_copy(g.model, t / "m.npz"), 0.6)))
case("model corrupted bytes", E_IN, "")(
    lambda t, g: design(t, _flip(_copy(g.model, t / "m.npz"), 600)))
case("model with a duplicate member", E_IN, "duplicate member(s) ['A']")(
    lambda t, g: design(t, _duplicate_member(g.model, t / "m.npz", "A.npy")))
case("model without metadata", E_IN, "missing member(s) ['__meta__']")(
    lambda t, g: design(t, _edit_raw(g.model, t / "m.npz", lambda a: a.pop("__meta__"))))
case("model metadata not JSON", E_IN, "metadata (__meta__) is not valid JSON")(
    lambda t, g: design(t, _edit_raw(g.model, t / "m.npz",
                                     lambda a: a.__setitem__("__meta__", np.array("{no")))))
case("model metadata a JSON list", E_IN, "should be a JSON object")(
    lambda t, g: design(t, _edit_raw(g.model, t / "m.npz",
                                     lambda a: a.__setitem__("__meta__", np.array("[1]")))))
case("model metadata nested 5000 deep", E_IN, "not valid JSON")(
    lambda t, g: design(t, _edit_raw(g.model, t / "m.npz", lambda a: a.__setitem__(
        "__meta__", np.array("[" * 5000 + "]" * 5000)))))
case("model metadata of 8 MiB", E_IN, "at most 4194304 bytes")(
    lambda t, g: design(t, _edit_raw(g.model, t / "m.npz", lambda a: a.__setitem__(
        "__meta__", np.array("x" * (2 << 20))))))
case("model metadata as a float array", E_IN, "member '__meta__' has dtype float64")(
    lambda t, g: design(t, _edit_raw(g.model, t / "m.npz",
                                     lambda a: a.__setitem__("__meta__", np.zeros(3)))))
case("design file given to design", E_IN, "holds a design, expected a model")(
    lambda t, g: design(t, g.design))
case("record npz given to design", E_IN, "holds a record, expected a model")(
    lambda t, g: design(t, _npz_record(t / "r.npz", u=g.data.u, y_acc=g.data.y_acc)))
case("model format version 1", E_IN, "version 1 had no content hash")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: m.__setitem__("format_version", 1))))
case("model format version 99", E_IN, "format version 99")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: m.__setitem__("format_version", 99))))
case("model unknown metadata key", E_IN, "unknown metadata key(s) ['owner']")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: m.__setitem__("owner", "x"))))
case("model ts a string", E_IN, "'ts' should be a positive number")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: m.__setitem__("ts", "1ms"))))
case("model ts true", E_IN, "'ts' should be a positive number")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz", lambda a, m: m.__setitem__("ts", True))))
case("model ts negative", E_IN, "'ts' should be a positive number")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz", lambda a, m: m.__setitem__("ts", -1))))
case("model without ts", E_IN, "metadata has no 'ts'")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz", lambda a, m: m.pop("ts"))))
case("model settings a list", E_IN, "'settings' should be a table")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: m.__setitem__("settings", [1]))))
case("model without B", E_IN, "missing member(s) ['B']")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz", lambda a, m: a.pop("B"))))
case("model extra array", E_IN, "unknown member(s) ['L']")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("L", np.eye(2)))))
case("model Kalman gain of the wrong shape", E_IN, "K has shape (2, 2); expected (4, 2)")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("K", np.eye(2)))))
case("model complex A", E_IN, "has dtype complex128")(
    lambda t, g: design(t, _edit_raw(g.model, t / "m.npz",
                                     lambda a: a.__setitem__("A", a["A"] * 1j))))
case("model A a vector", E_IN, "member 'A' has shape (16,)")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("A", a["A"].ravel()))))
case("model B of the wrong size", E_IN, "B has shape (3, 2); expected (4, 2)")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("B", a["B"][:3]))))
case("model A with NaN", E_IN, "['A'] contain NaN or Inf")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a["A"].__setitem__((0, 0), np.nan))))
case("model bias of the wrong size", E_IN, "v has shape (3,); expected (2,)")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("v", np.ones(3)))))
case("model edited without rehashing", E_IN, "content hash does not match")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("A", a["A"] * 1.01), rehash=False)))
case("model ts edited without rehashing", E_IN, "content hash does not match")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: m.__setitem__("ts", 0.01), rehash=False)))
case("model hash removed", E_IN, "content hash does not match")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz", lambda a, m: m.pop("content_sha256"),
                                 rehash=False)))
case("model C_pos without its metadata", E_IN, "'compliance' metadata table")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz", lambda a, m: m.pop("compliance"))))
case("model compliance horizon a string", E_IN, "'horizon' should be an integer")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: m["compliance"].__setitem__("horizon", "5"))))
case("model header claims 1e15 floats", E_IN, "claims shape (100000000, 10000000)")(
    lambda t, g: design(t, _lying_member(g.model, t / "m.npz", "A", (10**8, 10**7))))
case("model header of the right size but another shape", E_IN, "member 'B' has shape")(
    lambda t, g: design(t, _lying_member(g.model, t / "m.npz", "B", (8,))))
# A scaled A no longer matches the stored C_pos: the compliance check refuses it (issue 12) ...
case("design on an unstable model: its compliance no longer fits", E_IN,
     "compliance cannot be trusted")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("A", 1.5 * a["A"]))))
# ... and the override designs on it (the design can stabilize an unstable model).
case("accepted: design on an unstable model", 0, "wrote", ("d.npz",))(
    lambda t, g: design(t, _edit(g.model, t / "m.npz",
                                 lambda a, m: a.__setitem__("A", 1.5 * a["A"])),
                        "--allow-untrusted-compliance"))
# ... and the file it writes (no long-horizon error: NaN in its compliance check) is read
# back: certify gets as far as the loop, which this design does not stabilize.
case("certify the design on an unstable model: read back, loop not stable", E_IN,
     "the nominal system is not stable")(
    lambda t, g: ["certify", "--no-sdp", _design_of(t, _edit(
        g.model, t / "m.npz", lambda a, m: a.__setitem__("A", 1.5 * a["A"])))])


def _design_of(t, model):
    from workbench import cli

    assert cli.main(["design", str(model), "--out", str(t / "d.npz"),
                     "--allow-untrusted-compliance"]) == 0
    return t / "d.npz"
case("model order 5000", E_IN, "order 1 to 4000")(
    lambda t, g: design(t, _edit(g.model, t / "m.npz", lambda a, m: a.update(
        A=np.zeros((5000, 5000)), B=np.zeros((5000, 2)), C_acc=np.zeros((2, 5000)),
        x0=np.zeros(5000), C_pos=np.zeros((2, 5000))))))


# ---- design TOML ----
def _toml(t, text, name="c.toml", encoding="utf-8"):
    p = t / name
    p.write_bytes(text.encode(encoding))
    return p


def config(t, g, text, **kw):
    return design(t, g.model, "--config", _toml(t, text, **kw))


case("config missing", E_IN, "no such file")(
    lambda t, g: design(t, g.model, "--config", t / "none.toml"))
case("config malformed", E_IN, "malformed TOML")(lambda t, g: config(t, g, "[design\nE_u=1"))
case("config typo in the table", E_IN, "unknown table(s) or key(s) ['desgin']")(
    lambda t, g: config(t, g, "[desgin]\nE_u = 1e-6\n"))
case("config keys without a table", E_IN, "unknown table(s) or key(s) ['E_u']")(
    lambda t, g: config(t, g, "E_u = 1e-6\n"))
case("config unknown key", E_IN, "unknown key(s) ['Eu']")(
    lambda t, g: config(t, g, "[design]\nEu = 1e-6\n"))
case("config E_u a string", E_IN, "E_u should be a number")(
    lambda t, g: config(t, g, '[design]\nE_u = "small"\n'))
case("config E_u a boolean", E_IN, "E_u should be a number")(
    lambda t, g: config(t, g, "[design]\nE_u = true\n"))
case("config eps a table", E_IN, "eps should be a number")(
    lambda t, g: config(t, g, "[design]\neps = {a = 1}\n"))
case("config E_u NaN", E_IN, "E_u should be a finite number > 0")(
    lambda t, g: config(t, g, "[design]\nE_u = nan\n"))
case("config E_u zero", E_IN, "E_u should be a finite number > 0")(
    lambda t, g: config(t, g, "[design]\nE_u = 0\n"))
case("config eps infinite", E_IN, "eps should be a finite number >= 0")(
    lambda t, g: config(t, g, "[design]\neps = inf\n"))
case("config force_noise negative", E_IN, "force_noise should be a finite number >= 0")(
    lambda t, g: config(t, g, "[design]\nforce_noise = -1.0\n"))
case("config variant unknown", E_IN, "variant should be one of")(
    lambda t, g: config(t, g, '[design]\nvariant = "typo"\n'))
case("config compliance unknown", E_IN, "compliance should be one of")(
    lambda t, g: config(t, g, '[design]\ncompliance = "spline"\n'))
case("config nested 5000 deep", E_IN, "")(
    lambda t, g: config(t, g, "[design]\nE_u = " + "[" * 5000 + "]" * 5000 + "\n"))
case("config of 2 MiB", E_IN, "a TOML configuration is at most")(
    lambda t, g: config(t, g, "# " + "x" * (2 << 20) + "\n[design]\n"))
case("config UTF-16", E_IN, "not UTF-8 text")(
    lambda t, g: config(t, g, "[design]\nE_u = 1e-6\n", encoding="utf-16"))
case("config is the model file", E_IN, "not UTF-8 text")(
    lambda t, g: design(t, g.model, "--config", g.model))
case("config is a directory", E_IN, "is a directory")(
    lambda t, g: design(t, g.model, "--config", _mkdir(t / "cfg")))


# ---- plant TOML ----
def certify_with(t, g, text, **kw):
    return ["certify", g.design, "--no-sdp", "--plant", _toml(t, text, name="p.toml", **kw)]


def _plant(**changes):
    table = {"M": "[[1.0, 0.0], [0.0, 1.0]]", "C": "[[0.2, -0.1], [-0.1, 0.1]]",
             "K": "[[2.0, -1.0], [-1.0, 1.0]]", "F": "[[1.0, 0.0], [0.0, 1.0]]", "ts": "0.001"}
    table.update(changes)
    return "[plant]\n" + "".join(f"{k} = {v}\n" for k, v in table.items() if v is not None)


case("plant missing key", E_IN, "missing ['ts']")(lambda t, g: certify_with(t, g, _plant(ts=None)))
case("plant unknown key", E_IN, "unknown ['mass']")(
    lambda t, g: certify_with(t, g, _plant(mass="1")))
case("plant M not square", E_IN, "should be square")(
    lambda t, g: certify_with(t, g, _plant(M="[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]")))
case("plant M of strings", E_IN, "M should be a numeric matrix")(
    lambda t, g: certify_with(t, g, _plant(M='[["a", "b"], ["c", "d"]]')))
case("plant M ragged", E_IN, "M should be a numeric matrix")(
    lambda t, g: certify_with(t, g, _plant(M="[[1.0], [0.0, 1.0]]")))
case("plant M a table", E_IN, "M should be a numeric matrix")(
    lambda t, g: certify_with(t, g, _plant(M="{a = 1}")))
case("plant M of booleans", E_IN, "got booleans")(
    lambda t, g: certify_with(t, g, _plant(M="[[true, false], [false, true]]")))
case("plant ts a string", E_IN, "ts should be a number of seconds")(
    lambda t, g: certify_with(t, g, _plant(ts='"1ms"')))
case("plant ts a boolean", E_IN, "ts should be a number of seconds")(
    lambda t, g: certify_with(t, g, _plant(ts="true")))
case("plant undamped", E_IN, "undamped mode")(
    lambda t, g: certify_with(t, g, _plant(C="[[0.0, 0.0], [0.0, 0.0]]")))
case("plant rigid body", E_IN, "rigid-body mode")(
    lambda t, g: certify_with(t, g, _plant(K="[[1.0, -1.0], [-1.0, 1.0]]")))
case("plant M not positive definite", E_IN, "positive definite")(
    lambda t, g: certify_with(t, g, _plant(M="[[1.0, 0.0], [0.0, -1.0]]")))
case("plant of another sampling time", E_IN, "cannot be re-timed")(
    lambda t, g: ["simulate", g.design, "--plant", _toml(t, _plant(ts="0.01"), name="p.toml"),
                  "--duration", "1"])
case("10 ms design on a 1 ms plant", E_IN, "cannot be re-timed")(
    lambda t, g: ["simulate", g.design_10ms, "--plant", g.plant, "--duration", "1"])
case("2-channel design on a 3-channel plant", E_IN, "")(
    lambda t, g: ["simulate", g.design, "--plant", g.chain, "--duration", "1"])
case("plant table missing", E_IN, "no [plant] table")(lambda t, g: certify_with(t, g, "x = 1\n"
                                                                               .replace("x = 1",
                                                                                        "")))
case("plant file missing", E_IN, "no such file")(
    lambda t, g: ["certify", g.design, "--plant", t / "none.toml"])


# ---- design files (certify / simulate input) ----
def certify(t, path, *extra):
    return ["certify", path, "--no-sdp", *extra]


def forged(g, t, edit):
    return _edit(g.design, t / "d.npz", edit)


for _key, _change in [
    ("controller_A", lambda a: np.full_like(a, np.nan)),
    ("controller_A", lambda a: a * (1 + 1e-6)),
    ("controller_B", lambda a: a * 2),
    ("controller_C", lambda a: -a),
    ("controller_D", lambda a: a + 1.0),
    ("K", lambda a: 100 * a),
    ("L", np.zeros_like),
    ("P", lambda a: -a),
    ("Y", lambda a: a * (1 + 1e-3)),
]:
    _shown = _key.replace("controller_", "") + ("_c" if _key.startswith("controller") else "")
    _frag = "NaN or Inf" if "nan" in str(_change(np.ones(1))) else f"stored {_shown} does not match"
    case(f"design {_key} edited, hash recomputed ({_frag[:14]})", E_IN, _frag)(
        lambda t, g, k=_key, c=_change: certify(t, forged(g, t, lambda a, m: a.__setitem__(
            k, c(a[k])))))
    case(f"design {_key} edited, hash stale ({_frag[:14]})", E_IN, "content hash does not match")(
        lambda t, g, k=_key, c=_change: certify(t, _edit(g.design, t / "d.npz", lambda a, m:
                                                         a.__setitem__(k, c(a[k])),
                                                         rehash=False)))

case("design ts edited, hash stale", E_IN, "content hash does not match")(
    lambda t, g: certify(t, _edit(g.design, t / "d.npz",
                                  lambda a, m: m.__setitem__("ts", 0.002), rehash=False)))
case("design variant edited, hash recomputed", E_IN, "name two variants")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m.__setitem__("variant", "as-printed"))))
case("design unknown variant", E_IN, "'variant' should be one of")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m.__setitem__("variant", "x"))))
case("design E_u a string", E_IN, "'E_u' should be")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m["settings"].__setitem__("E_u", "1"))))
case("design E_u matrix with an infinite entry", E_IN, "'E_u' should be a number >= 0, a list")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m["settings"].__setitem__(
        "E_u", [[1e-6, float("inf")], [0.0, 1e-6]]))))
case("design eps negative", E_IN, "'eps' should be a number >= 0")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m["settings"].__setitem__("eps", -1))))
case("design without a variant", E_IN, "metadata has no 'variant'")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m.pop("variant"))))
case("design setting missing", E_IN, "design settings has no 'n_c'")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m["settings"].pop("n_c"))))
case("design unknown setting", E_IN, "unknown design settings key(s) ['gain']")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m["settings"].__setitem__("gain", 2))))
case("design E_u edited, hash recomputed", E_IN, "does not match")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: m["settings"].__setitem__("E_u", 1e-3))))
case("design G_bp with a pole at 1", E_IN, "pole at z = 1")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: a.__setitem__(
        "G_bp_A", np.eye(a["G_bp_A"].shape[0])))))
case("design G_bp of the wrong shape", E_IN, "G_bp")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: a.__setitem__("G_bp_B", np.ones((1, 1))))))
case("design controller_A of another shape", E_IN, "does not match")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: a.__setitem__("controller_A", np.eye(3)))))
case("design C_pos of the wrong shape", E_IN, "C_pos has shape (1, 4)")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: a.__setitem__("C_pos", a["C_pos"][:1]))))
case("design without K", E_IN, "needs the members ['K']")(
    lambda t, g: certify(t, forged(g, t, lambda a, m: a.pop("K"))))
case("design with a 128 MiB deflated extra member", E_IN, "unknown member(s) ['junk']")(
    lambda t, g: certify(t, _bomb(g.design, t / "d.npz", 2**27)))
case("design with a 1 GiB deflated extra member", E_IN, "unknown member(s) ['junk']")(
    lambda t, g: certify(t, _bomb(g.design, t / "d.npz", 2**30)))
case("model file given to certify", E_IN, "holds a model, expected a design")(
    lambda t, g: certify(t, g.model))
case("model file given to simulate", E_IN, "holds a model, expected a design")(
    lambda t, g: ["simulate", g.model, "--plant", "paper"])
case("design file is a directory", E_IN, "is a directory")(
    lambda t, g: certify(t, _mkdir(t / "d.npz")))


# ---- outputs that must not destroy ----
case("identify --out is the record", E_IN, "is the input")(
    lambda t, g: ["identify", _npz_record(t / "rec.npz", u=g.data.u, y_acc=g.data.y_acc,
                                          ts=1e-3), "--out", t / "rec.npz"])
case("identify --out is a hard link to the record", E_IN, "is the input")(
    lambda t, g: ["identify", _npz_record(t / "rec.npz", u=g.data.u, y_acc=g.data.y_acc,
                                          ts=1e-3), "--out", _hardlink(t / "rec.npz",
                                                                       t / "other.npz")])
case("identify --out is a symlink to the record", E_IN, "is the input")(
    lambda t, g: ["identify", _npz_record(t / "rec.npz", u=g.data.u, y_acc=g.data.y_acc,
                                          ts=1e-3), "--out", _symlink(t / "rec.npz",
                                                                      t / "ln.npz")])
case("design --out is the model", E_IN, "is the input")(
    lambda t, g: ["design", _copy(g.model, t / "m.npz"), "--out", t / "m.npz"])
case("design --out is the config", E_IN, "")(
    lambda t, g: ["design", g.model, "--config", _toml(t, "[design]\n", name="c.npz"),
                  "--out", t / "c.npz"])
case("record --out is the plant file", E_IN, "should end in .csv")(
    lambda t, g: ["record", _copy(g.plant, t / "p.toml"), "--out", t / "p.toml"])
case("simulate --out is the design", E_IN, "is the input")(
    lambda t, g: ["simulate", _copy(g.design, t / "d.npz"), "--plant", "paper", "--duration",
                  "1", "--out", t / "d.npz"])
case("design --out over a model file", E_IN, "exists and is a model file, not a design file")(
    lambda t, g: ["design", g.model, "--out", _copy(g.model, t / "other.npz")])
case("identify --out over a design file", E_IN, "exists and is a design file")(
    lambda t, g: identify(g.record, out="d.npz") if _copy(g.design, t / "d.npz") and False
    else ["identify", g.record, "--out", _copy(g.design, t / "d.npz")])
case("record --out over a trajectory", E_IN, "exists and is a trajectory")(
    lambda t, g: ["record", "paper", "--duration", "1", "--out",
                  _bytes(t / "traj.csv", b"t,r1,r2,y_pos1,y_pos2\n0,0,0,0,0\n")])
case("identify --out over a file of another program", E_IN, "a file the workbench did not "
     "write")(lambda t, g: ["identify", g.record, "--out", _bytes(t / "x.npz", b"PK\x05\x06"
                                                                  + b"\0" * 18)])
case("record --out over a CSV of another program", E_IN, "a file the workbench did not write")(
    lambda t, g: ["record", "paper", "--duration", "1", "--out",
                  _bytes(t / "users.csv", b"user_id,year\n1,2020\n")])
case("accepted: --force over a model file", 0, "wrote", ("other.npz",),
     lambda t, g, o, e: files.load_design(t / "other.npz"))(
    lambda t, g: ["design", g.model, "--force", "--out", _copy(g.model, t / "other.npz")])
case("write-protected target", E_IN, "is write-protected")(
    lambda t, g: ["design", g.model, "--out", _chmod(_copy(g.design, t / "d.npz"), 0o444)])
case("accepted: --force on a write-protected target keeps its mode", 0, "wrote", ("d.npz",),
     lambda t, g, o, e: _assert_mode(t / "d.npz", 0o444))(
    lambda t, g: ["design", g.model, "--force", "--out",
                  _chmod(_copy(g.design, t / "d.npz"), 0o444)])
case("accepted: --out through a symlink keeps the link", 0, "wrote", ("real.npz",),
     lambda t, g, o, e: _assert_link(t / "ln.npz", t / "real.npz"))(
    lambda t, g: ["design", g.model, "--out", _symlink(_copy(g.design, t / "real.npz"),
                                                       t / "ln.npz")])
case("--out is a directory", E_IN, "is a directory; the output should be a file path")(
    lambda t, g: ["design", g.model, "--out", _mkdir(t / "d.npz")])
case("--out is a FIFO", E_IN, "is not a regular file")(
    lambda t, g: ["design", g.model, "--out", _fifo(t / "d.npz")])
case("--out symlink loop", E_IN, "loop of symbolic links")(
    lambda t, g: ["design", g.model, "--out", _loop(t / "d.npz")])
case("--out with a wrong suffix", E_IN, "should end in .npz")(
    lambda t, g: ["design", g.model, "--out", t / "d.json"])
case("--out under a file", E_IN, "is a file, not a directory")(
    lambda t, g: ["design", g.model, "--out", _bytes(t / "f", b"x") / "d.npz"])
case("accepted: --out in a new directory", 0, "wrote", ("new", "new/sub", "new/sub/d.npz"))(
    lambda t, g: ["design", g.model, "--out", t / "new" / "sub" / "d.npz"])
case("simulate trajectory with a wrong suffix", E_IN, "should end in .csv or .npz")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--out", t / "x.txt"])


case("record unreadable", E_IN, "permission denied", non_root=True)(
    lambda t, g: identify(_chmod(_copy(g.record, t / "r.csv"), 0o000)))
case("--out in a read-only directory", E_IN, "is not writable", non_root=True)(
    lambda t, g: ["design", g.model, "--out", _chmod(_mkdir(t / "ro"), 0o555) / "d.npz"])


# ---- arguments and resources ----
case("simulate zero-length", E_IN, "gives 0 sample(s)")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--duration", "1e-5"])
case("simulate NaN bias", 2, "expected finite numbers")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--bias", "nan,1"])
case("simulate bias of the wrong length", E_IN, "one value per accelerometer (2)")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--bias", "1,2,3"])
case("simulate needing 149 GiB", E_IN, "would need about")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--duration", "1e6"])
case("simulate duration 1e306", E_IN, "would need about")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--duration", "1e306"])
case("simulate commands of the wrong number", E_IN, "one Sinusoid per position output (2)")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--command", "1:1"])
case("simulate command malformed", 2, "AMPLITUDE:FREQUENCY_HZ")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--command", "1-1"])
case("simulate negative frequency", 2, "frequency >= 0")(
    lambda t, g: ["simulate", g.design, "--plant", "paper", "--command", "1:-1",
                  "--command", "1:1"])
case("record negative seed", 2, "expected an integer >= 0")(
    lambda t, g: ["record", "paper", "--seed", "-1", "--out", t / "r.csv"])
case("record text seed", 2, "expected an integer >= 0")(
    lambda t, g: ["record", "paper", "--seed", "abc", "--out", t / "r.csv"])
case("record negative noise", 2, "expected a finite number >= 0")(
    lambda t, g: ["record", "paper", "--noise", "-0.1", "--out", t / "r.csv"])
case("record needing 10 TiB", E_IN, "would need about")(
    lambda t, g: ["record", "paper", "--duration", "1e9", "--out", t / "r.csv"])
case("record duration too short for the hold", E_IN, "need at least 200")(
    lambda t, g: ["record", "paper", "--duration", "0.01", "--hold", "100", "--out",
                  t / "r.csv"])
case("record bias of the wrong length", E_IN, "one value per accelerometer")(
    lambda t, g: ["record", "paper", "--bias", "1,2,3", "--out", t / "r.csv"])
case("certify with a time limit that is too short", E_INT, "time limit of 0.001 s was reached")(
    lambda t, g: ["certify", g.design, "--time-limit", "0.001"])
case("certify negative time limit", 2, "expected a positive float")(
    lambda t, g: ["certify", g.design, "--time-limit", "-1"])
case("certify unknown option", 2, "unrecognized arguments")(
    lambda t, g: ["certify", g.design, "--fast"])
case("identify 10 million samples (memory refused before allocation)", E_IN,
     "would need about")(
    lambda t, g: identify(_npz_record(t / "big.npz", u=np.random.default_rng(0)
                                      .standard_normal((10_000_000, 1)),
                                      y_acc=np.zeros((10_000_000, 1)), ts=1e-3),
                      "--block-rows", "40"))  # the QR route's 22 GB, over any 2-core CI's half


# --- helpers used by the cases (defined after use is fine: they run at test time) -----------

def _touch(p):
    p.write_bytes(b"")
    return p


def _mkdir(p):
    p.mkdir()
    return p


def _fifo(p):
    os.mkfifo(p)
    return p


def _loop(p):
    other = p.with_name(p.name + ".b")
    os.symlink(other, p)
    os.symlink(p, other)
    return p


def _dangling(p):
    os.symlink(p.with_name("gone.csv"), p)
    return p


def _bytes(p, data):
    p.write_bytes(data)
    return p


def _copy(src, dst):
    return Path(shutil.copyfile(src, dst))


def _truncate(p, fraction):
    data = p.read_bytes()
    p.write_bytes(data[: int(len(data) * fraction)])
    return p


def _flip(p, offset):
    data = bytearray(p.read_bytes())
    for i in range(offset, min(offset + 64, len(data))):
        data[i] ^= 0xFF
    p.write_bytes(bytes(data))
    return p


def _npy_file(p, arr):
    with open(p, "wb") as fh:
        np.save(fh, arr)
    return p


def _nan_at(a, i, j):
    a = np.array(a)
    a[i, j] = np.nan
    return a


def _edit_raw(src, dst, edit):
    with np.load(src) as z:
        arrays = {k: z[k] for k in z.files}
    edit(arrays)
    np.savez(dst, **arrays)
    return dst


def _duplicate_member(src, dst, name):
    """The file with a second archive member called `name` (zipfile warns, and writes it)."""
    import warnings

    _copy(src, dst)
    with zipfile.ZipFile(src) as zin:
        data = zin.read(name)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with zipfile.ZipFile(dst, "a") as zf:
            zf.writestr(name, data)
    return dst


def _bomb(src, dst, nbytes):
    """The design file plus a member of `nbytes` zeros, deflated to about nbytes / 1000."""
    _copy(src, dst)
    with zipfile.ZipFile(dst, "a", zipfile.ZIP_DEFLATED) as zf, \
            zf.open("junk.npy", "w", force_zip64=True) as fh:
        buf = io.BytesIO()
        np.lib.format.write_array_header_1_0(buf, {"descr": "<f8", "fortran_order": False,
                                                   "shape": (nbytes // 8,)})
        fh.write(buf.getvalue())
        block = b"\0" * (1 << 24)
        for _ in range(nbytes >> 24):
            fh.write(block)
    return dst


def _lying_member(src, dst, name, shape):
    """A copy of a workbench file whose member `name` has a header claiming `shape`."""
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info)
            if info.filename == f"{name}.npy":
                data = _npy_bytes(header_shape=shape)[:-64] + data[128:]
            zout.writestr(info.filename, data)
    return dst


def _hardlink(src, dst):
    os.link(src, dst)
    return dst


def _symlink(src, dst):
    os.symlink(src, dst)
    return dst


def _chmod(p, mode):
    os.chmod(p, mode)
    return p


def _assert_mode(p, mode):
    assert stat.S_IMODE(os.stat(p).st_mode) == mode


def _assert_link(link, target):
    assert link.is_symlink() and os.path.samefile(link, target)
    files.load_design(target)


# --- the runner ----------------------------------------------------------------------------

def _snapshot(root: Path) -> dict:
    out = {}
    for p in sorted(root.rglob("*")):
        if p.is_symlink():
            out[str(p.relative_to(root))] = ("link", os.readlink(p))
        elif p.is_file() and not os.access(p, os.R_OK):
            out[str(p.relative_to(root))] = ("unreadable", stat.S_IMODE(p.stat().st_mode))
        elif p.is_file():
            out[str(p.relative_to(root))] = (hashlib.sha256(p.read_bytes()).hexdigest(),
                                             stat.S_IMODE(p.stat().st_mode))
        elif p.is_dir() or stat.S_ISFIFO(p.lstat().st_mode):
            out[str(p.relative_to(root))] = ("node", stat.S_IFMT(p.lstat().st_mode))
    return out


MESSAGES = Path(__file__).with_name("golden") / "hostile_messages.json"
#: Messages that depend on timing (which computation a time limit interrupts) or on the
#: bytes of a freshly written zip archive (its members' timestamps).
VOLATILE_MESSAGES = {"certify with a time limit that is too short", "config is the model file"}


def run_case(c: Case, tmp_path: Path, golden: Golden, capsys):
    os.chdir(tmp_path)
    argv = [str(a) for a in c.build(tmp_path, golden)]
    before = _snapshot(tmp_path)
    golden_before = _snapshot(golden.dir)
    capsys.readouterr()
    t0 = time.perf_counter()
    try:
        code = cli.main(argv)
    except SystemExit as exc:  # argparse
        code = exc.code
    elapsed = time.perf_counter() - t0
    out, err = capsys.readouterr()
    return argv, before, golden_before, code, out, err, elapsed


#: The cases whose point is memory: each would allocate gigabytes if it were not refused first.
#: Ordered by the memory their own file needs, the 160 MB record last (ru_maxrss only grows).
#: They run only in a fresh process (test_heavy_cases_...), where their peak memory is measured
#: and every check of test_hostile_case is made on what they did.
HEAVY = ["record NUL bytes after a valid header", "design with a 1 GiB deflated extra member",
         "simulate needing 149 GiB", "npz record header claims 1e15 floats",
         "identify 10 million samples (memory refused before allocation)"]
_IN_PROCESS = [c for c in CASES if c.name not in HEAVY]


@pytest.mark.parametrize("c", [pytest.param(c, marks=needs_non_root) if c.non_root else c
                               for c in _IN_PROCESS], ids=[c.name for c in _IN_PROCESS])
def test_hostile_case(c, tmp_path, golden, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    argv, before, golden_before, code, out, err, elapsed = run_case(c, tmp_path, golden, capsys)
    check_case(c, tmp_path, golden, argv, before, golden_before, code, out, err, elapsed)


def check_case(c: Case, tmp_path: Path, golden: Golden, argv, before, golden_before, code, out,
               err, elapsed) -> None:
    """Every check of a hostile case on what it did: its exit code, one line of message with
    the expected fragment and the golden text, no Traceback, no file changed or left but those
    it creates, the golden files untouched, the case's own check, under a minute."""
    assert "Traceback" not in err and "Traceback" not in out, err
    assert code == c.code, f"{argv}: exit {code}, expected {c.code}\n{err}"
    text = err if code else out
    assert c.fragment in text, f"{c.fragment!r} not in {text!r}"
    if code not in (0, 2):  # argparse's usage message has two lines; ours have one
        lines = [ln for ln in err.splitlines() if ln.startswith("workbench ")]
        assert len(lines) == 1 and err.count("\n") == 1, err
    after = _snapshot(tmp_path)
    for name, state in before.items():
        if name not in c.creates:
            assert after.get(name) == state, f"{name} changed"
    assert set(after) - set(before) <= set(c.creates), set(after) - set(before)
    assert _snapshot(golden.dir) == golden_before
    if c.check is not None:
        c.check(tmp_path, golden, out, err)
    assert elapsed < 60
    if code and c.name not in VOLATILE_MESSAGES:
        check_message(MESSAGES, c.name, err, tmp_path, golden.dir)


def test_corpus_size_and_classes():
    """At least 150 cases, over every class of the issue."""
    assert len(CASES) >= 150
    names = " ".join(c.name for c in CASES)
    for word in ("record", "npz", "model", "design", "config", "plant", "--out", "simulate",
                 "accepted"):
        assert word in names
    assert len({c.name for c in CASES}) == len(CASES)


_CHILD = """
import contextlib, io, json, os, resource, sys, time
from pathlib import Path
sys.path.insert(0, {tests!r})
import test_hostile_inputs as h
from workbench import cli
root = Path({root!r})
g = h.load_golden(Path({golden!r}))
report = sys.stdout
for i, name in enumerate(h.HEAVY):
    c = next(c for c in h.CASES if c.name == name)
    work = root / f"case{{i}}"
    work.mkdir()
    os.chdir(work)
    argv = [str(a) for a in c.build(work, g)]
    before = h._snapshot(work)
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = cli.main(argv)
        except SystemExit as exc:  # argparse
            code = exc.code
    print(json.dumps({{"name": name, "code": code, "seconds": time.perf_counter() - t0,
                      "maxrss_bytes": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
                      * 1024, "argv": argv, "before": before, "out": out.getvalue(),
                      "err": err.getvalue()}}), file=report, flush=True)
"""


def test_heavy_cases_in_a_fresh_process_stay_under_2_gib(tmp_path, golden):
    """The resource cases in a process of their own, one after the other. ru_maxrss (which
    includes building each case's file) only grows, so the value after a case bounds that
    case's own peak: each must stay under 2 GiB, and each refusal under 60 s."""
    import subprocess
    import sys

    assert all(any(c.name == name for c in CASES) for name in HEAVY)
    script = _CHILD.format(tests=str(Path(__file__).parent), root=str(tmp_path),
                           golden=str(golden.dir))
    golden_before = _snapshot(golden.dir)
    proc = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                          timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "Traceback" not in proc.stderr
    results = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert [r["name"] for r in results] == HEAVY
    for i, r in enumerate(results):
        assert r["code"] == cli.EXIT_INPUT, (r["name"], r["code"], r["err"], proc.stderr)
        assert r["maxrss_bytes"] < 2 * 2**30, r
        c = next(c for c in CASES if c.name == r["name"])
        before = {k: tuple(v) for k, v in r["before"].items()}  # JSON gave lists
        check_case(c, tmp_path / f"case{i}", golden, r["argv"], before, golden_before,
                   r["code"], r["out"], r["err"], r["seconds"])
        print(f"{r['name']}: peak RSS so far {r['maxrss_bytes'] / 2**20:.0f} MiB, "
              f"{r['seconds']:.2f} s")
    assert _snapshot(golden.dir) == golden_before


# --- what a case list cannot express: signals, a full disk, a vanished directory, bugs -------

def _design_argv(golden, out):
    return ["design", str(golden.model), "--out", str(out)]


def test_sigterm_between_write_and_rename_leaves_the_old_file_and_no_debris(
        golden, tmp_path, capsys, monkeypatch):
    import signal

    out = _copy(golden.design, tmp_path / "d.npz")
    before = out.read_bytes()
    real_replace = os.replace

    def replace_after_sigterm(src, dst):
        os.kill(os.getpid(), signal.SIGTERM)  # arrives after the data, before the rename
        real_replace(src, dst)

    monkeypatch.setattr(os, "replace", replace_after_sigterm)
    code = cli.main(_design_argv(golden, out))
    err = capsys.readouterr().err
    assert code == cli.EXIT_INTERRUPTED and "interrupted: SIGTERM" in err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]
    assert signal.getsignal(signal.SIGTERM) is not cli._on_sigterm  # handler restored


def test_ctrl_c_is_one_line_and_exit_130(golden, tmp_path, capsys, monkeypatch):
    def interrupt(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(wb, "design_lqg", interrupt)
    code = cli.main(_design_argv(golden, tmp_path / "d.npz"))
    err = capsys.readouterr().err
    assert code == cli.EXIT_INTERRUPTED and err.count("\n") == 1 and "Ctrl-C" in err
    assert list(tmp_path.iterdir()) == []


def test_full_disk_is_one_line_and_keeps_the_old_file(golden, tmp_path, capsys, monkeypatch):
    import errno

    from workbench import reporting

    out = _copy(golden.design, tmp_path / "d.npz")
    before = out.read_bytes()
    real_fdopen = os.fdopen

    class Full:
        def __init__(self, fd, mode):
            self.fh = real_fdopen(fd, mode)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            self.fh.close()

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(reporting.os, "fdopen", Full)
    code = cli.main(_design_argv(golden, out))
    err = capsys.readouterr().err
    assert code == cli.EXIT_INPUT and "No space left on device" in err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["d.npz"]


def test_deleted_working_directory(golden, tmp_path, capsys, monkeypatch):
    gone = tmp_path / "gone"
    gone.mkdir()
    monkeypatch.chdir(gone)
    gone.rmdir()
    code = cli.main(["design", str(golden.model), "--out", "d.npz"])
    err = capsys.readouterr().err
    assert code == cli.EXIT_INPUT and err.count("\n") == 1 and "Traceback" not in err


def test_an_internal_error_says_so_and_where_and_debug_shows_the_traceback(
        golden, tmp_path, capsys, monkeypatch):
    def bug(*a, **k):
        return {}["missing"]

    monkeypatch.setattr(wb, "design_lqg", bug)
    code = cli.main(_design_argv(golden, tmp_path / "d.npz"))
    err = capsys.readouterr().err
    assert code == cli.EXIT_UNEXPECTED and err.count("\n") == 1
    assert "internal error: KeyError" in err and "This is a bug" in err and "--debug" in err
    assert "Traceback" not in err
    code = cli.main(_design_argv(golden, tmp_path / "d.npz") + ["--debug"])
    err = capsys.readouterr().err
    assert code == cli.EXIT_UNEXPECTED and "Traceback" in err and "internal error" in err


def test_a_solver_failure_has_its_own_exit_code(golden, tmp_path, capsys, monkeypatch):
    def fail(*a, **k):
        raise wb.SolverError("qpOASES", "infeasible", "the QP has no solution")

    monkeypatch.setattr(wb, "design_lqg", fail)
    code = cli.main(_design_argv(golden, tmp_path / "d.npz"))
    err = capsys.readouterr().err
    assert code == cli.EXIT_SOLVER and "solver failure (qpOASES: infeasible)" in err


def test_a_non_finite_identified_model_is_a_numerical_error(monkeypatch):
    from workbench import identification

    real = identification.fit_output_parameters

    def poisoned(*a, **k):
        out = real(*a, **k)
        out["B"] = out["B"] * np.nan
        return out

    monkeypatch.setattr(identification, "fit_output_parameters", poisoned)
    d = wb.simulate_experiment(wb.two_mass_plant(), duration=2.0, seed=0)
    with pytest.raises(wb.NumericalError, match=r"non-finite entries in \['B'\]"):
        wb.identify_inertance(d.u, d.y_acc, 1e-3, 4)


def test_certificate_progress_and_time_limit():
    plant = wb.two_mass_plant()
    design = wb.design_lqg(plant)
    stages = []
    cert = wb.certify_design(design, sdp=False, progress=stages.append)
    assert stages == ["the control Riccati equation", "the estimator Riccati equation",
                      "closed-loop stability", "the H2 norm"]
    assert cert.control.certified and cert.stability.certified
    with pytest.raises(wb.TimeLimitError, match="time limit of 0.001 s"):
        wb.certify_design(design, sdp=True, time_limit=1e-3)


def test_sdps_of_a_large_loop_are_refused_before_they_start(monkeypatch):
    """An order-60 model gives a loop of about 130 states: with a 64 MiB budget the SDPs are
    refused at once, and the closed-form certificate still runs."""
    rng = np.random.default_rng(0)
    n, m = 60, 2
    A = np.diag(rng.uniform(0.5, 0.95, n))
    model = wb.InertanceModel(A=A, B=rng.standard_normal((n, m)),
                              C_acc=rng.standard_normal((m, n)), D_acc=np.zeros((m, m)),
                              v=np.zeros(m), x0=np.zeros(n), ts=1e-3,
                              singular_values=np.zeros(0))
    design = wb.design_lqg(model, rng.standard_normal((m, n)), compliance_tol=None)
    monkeypatch.setenv("WORKBENCH_MEMORY_LIMIT", "64M")
    with pytest.raises(wb.ResourceError, match="--no-sdp"):
        wb.certify_design(design, sdp=True)
    assert wb.certify_design(design, sdp=False, h2=False).stability is not None


def test_memory_limit_variable_is_checked(monkeypatch):
    from workbench.resources import memory_budget

    monkeypatch.setenv("WORKBENCH_MEMORY_LIMIT", "1.5G")
    assert memory_budget() == int(1.5 * 2**30)
    monkeypatch.setenv("WORKBENCH_MEMORY_LIMIT", "lots")
    with pytest.raises(wb.ResourceError, match="WORKBENCH_MEMORY_LIMIT should be"):
        memory_budget()


@pytest.fixture(scope="module")
def model_file_with_k(tmp_path_factory):
    """A model file with every optional member: a compliance and an innovation gain K."""
    plant = wb.two_mass_plant()
    data = wb.simulate_experiment(plant, duration=2.0, seed=3)
    model = wb.identify_inertance(data.u, data.y_acc, plant.ts, 4, block_rows=20,
                                  noise_model=True)
    assert model.K is not None
    return files.save_model(tmp_path_factory.mktemp("k") / "model.npz", model,
                            wb.compliance_from_inertance(model))


@pytest.mark.parametrize("member", ["A", "B", "C_acc", "D_acc", "v", "x0", "C_pos", "K"])
def test_a_model_file_with_a_non_finite_member_is_refused_naming_it(model_file_with_k, tmp_path,
                                                                    member):
    # every numeric member the reader uses, each alone, in a file rehashed as an editor who
    # knows the format would (so that only the finiteness check can refuse it)
    arrays, _ = _arrays_meta(model_file_with_k)
    assert member in arrays
    path = _edit(model_file_with_k, tmp_path / "m.npz",
                 lambda a, m: a[member].__setitem__((0,) * a[member].ndim, np.inf))
    with pytest.raises(wb.FileFormatError) as err:
        files.load_model(path)
    assert f"['{member}'] contain NaN or Inf" in str(err.value)


def test_the_order_limit_of_a_model_file_is_inclusive(golden, monkeypatch):
    # the golden model has order 4: readable with the limit at 4, refused with it at 3
    monkeypatch.setattr(files, "MAX_ORDER", 4)
    model, *_ = files.load_model(golden.model)
    assert model.A.shape == (4, 4)
    monkeypatch.setattr(files, "MAX_ORDER", 3)
    with pytest.raises(wb.FileFormatError, match="expected a square matrix of order 1 to 3"):
        files.load_model(golden.model)


def test_a_corrupted_member_quotes_at_most_120_characters_of_the_reason(golden, monkeypatch):
    # whatever numpy's reader says about a corrupted member is quoted, on one line, cut at 120
    from workbench import _npz

    def broken(fh):
        raise ValueError("w" * 100 + "\n" + "v" * 100)

    monkeypatch.setattr(_npz.npformat, "read_magic", broken)
    with pytest.raises(wb.FileFormatError) as err:
        files.load_model(golden.model)
    quoted = "w" * 100 + " " + "v" * 19
    assert f"is corrupted ({quoted})." in str(err.value)
