"""Property-based tests (Hypothesis) of the readers and of the model/design file round trip.

- Any text given to the record reader, and any TOML to the configuration reader, either reads
  or raises the workbench's :class:`~workbench.errors.InputError`; nothing else escapes.
- A valid record reads the same whatever the order of its columns.
- Random valid models round-trip exactly through a model file.
- Random mutations of a model or design file's bytes are either read back identically or
  refused with :class:`~workbench.errors.InputError`.

Examples are derandomized (the same on every run), so the suite stays reproducible.
"""

from __future__ import annotations

import numpy as np
import pytest
from file_edits import arrays_meta, edit
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import workbench as wb
from workbench import cli, files
from workbench.records import read_record

SETTINGS = settings(derandomize=True, deadline=None, database=None,
                    suppress_health_check=[HealthCheck.function_scoped_fixture,
                                           HealthCheck.too_slow])

TOKENS = st.sampled_from(["t", "u1", "u2", "y1", "y2", "acc1", "time", "t_ms", "x", "T", '"u1"',
                          "0", "1.5", "-2e-3", "nan", "inf", "1e306", "1+2j", "True", "", " ",
                          "\ufeff", "#", "0.001", "0.002", "abc", "\x00", "é"])
LINE = st.lists(TOKENS, min_size=0, max_size=6).map(
    lambda xs: xs) .flatmap(lambda xs: st.sampled_from([",", ";", "\t", " "]).map(
        lambda d: d.join(xs)))
TEXT = st.lists(LINE, min_size=0, max_size=12).flatmap(
    lambda lines: st.sampled_from(["\n", "\r\n"]).map(lambda nl: nl.join(lines)))


@SETTINGS
@given(text=TEXT)
def test_record_reader_reads_or_refuses(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("r") / "r.csv"
    path.write_bytes(text.encode("utf-8"))
    try:
        rec = read_record(path)
    except wb.InputError:
        return
    assert np.all(np.isfinite(rec.u)) and np.all(np.isfinite(rec.y_acc)) and rec.ts > 0
    assert rec.u.shape[0] == rec.y_acc.shape[0] >= 2


@SETTINGS
@given(raw=st.binary(max_size=400))
def test_record_reader_on_bytes(tmp_path_factory, raw):
    path = tmp_path_factory.mktemp("b") / "r.csv"
    path.write_bytes(b"t,u1,y1\n" + raw)
    try:
        read_record(path)
    except wb.InputError:
        pass


TOML_TEXT = st.lists(st.sampled_from(["[design]", "[plant]", "[desgin]", "E_u = 1e-6",
                                      "eps = -1", 'variant = "consistent"', "variant = 3",
                                      "E_u = [1, 2]", "E_u = true", "x = {a = 1}", "[[design]]",
                                      'compliance = "zoh"', "force_noise = 0.5", "= 1", "[",
                                      "E_u = 1e400", "eps = nan"]), max_size=6).map("\n".join)


@SETTINGS
@given(text=TOML_TEXT)
def test_config_reader_reads_or_refuses(tmp_path_factory, text):
    path = tmp_path_factory.mktemp("c") / "c.toml"
    path.write_text(text)
    try:
        cfg = cli.read_config(path)
    except wb.InputError:
        return
    assert set(cfg) == set(cli.DESIGN_DEFAULTS)


@SETTINGS
@given(m=st.integers(1, 3), p=st.integers(1, 3), n=st.integers(4, 40),
       perm_seed=st.integers(0, 2**32 - 1), data_seed=st.integers(0, 2**32 - 1))
def test_column_order_does_not_matter(tmp_path_factory, m, p, n, perm_seed, data_seed):
    rng = np.random.default_rng(data_seed)
    u, y = rng.standard_normal((n, m)), rng.standard_normal((n, p))
    names = ["t"] + [f"u{i + 1}" for i in range(m)] + [f"y{i + 1}" for i in range(p)]
    cols = np.hstack([np.arange(n)[:, None] * 1e-3, u, y])
    order = np.random.default_rng(perm_seed).permutation(len(names))
    path = tmp_path_factory.mktemp("p") / "r.csv"
    body = "\n".join(",".join(repr(float(v)) for v in row[order]) for row in cols)
    path.write_text(",".join(names[i] for i in order) + "\n" + body + "\n")
    rec = read_record(path)
    np.testing.assert_array_equal(rec.u, u)
    np.testing.assert_array_equal(rec.y_acc, y)
    assert rec.ts == pytest.approx(1e-3, rel=1e-12)


def _model(n, m, p, seed):
    rng = np.random.default_rng(seed)
    return wb.InertanceModel(A=rng.standard_normal((n, n)) * 0.3, B=rng.standard_normal((n, m)),
                             C_acc=rng.standard_normal((p, n)), D_acc=rng.standard_normal((p, m)),
                             v=rng.standard_normal(p), x0=rng.standard_normal(n),
                             ts=float(rng.uniform(1e-4, 1.0)),
                             singular_values=np.sort(rng.uniform(0, 1, 5))[::-1],
                             settings={"order": n, "note": "random"})


@SETTINGS
@given(n=st.integers(1, 8), m=st.integers(1, 3), p=st.integers(1, 3), seed=st.integers(0, 9999))
def test_model_files_round_trip_exactly(tmp_path_factory, n, m, p, seed):
    model = _model(n, m, p, seed)
    path = files.save_model(tmp_path_factory.mktemp("m") / "m.npz", model)
    back, comp, meta = files.load_model(path)
    assert comp is None and back.ts == model.ts
    for key in ("A", "B", "C_acc", "D_acc", "v", "x0", "singular_values"):
        np.testing.assert_array_equal(getattr(back, key), getattr(model, key))
    assert back.settings == model.settings


MUTATION = st.tuples(st.sampled_from(["flip", "truncate", "insert", "zero"]),
                     st.floats(0.0, 1.0), st.integers(1, 255))


def _mutate(data: bytes, how) -> bytes:
    kind, where, value = how
    i = min(int(where * len(data)), len(data) - 1)
    if kind == "flip":
        return data[:i] + bytes([data[i] ^ value]) + data[i + 1:]
    if kind == "truncate":
        return data[:i]
    if kind == "insert":
        return data[:i] + bytes([value]) * 3 + data[i:]
    return data[:i] + b"\0" * 16 + data[i + 16:]


@pytest.fixture(scope="module")
def small_files(tmp_path_factory):
    plant = wb.chain_plant([1.0, 2.0], [3.0, 1.0], [0.3, 0.2], ts=0.01)
    d = wb.simulate_experiment(plant, duration=20.0, seed=2)
    model = wb.identify_inertance(d.u, d.y_acc, plant.ts, 4)
    comp = wb.compliance_from_inertance(model)
    root = tmp_path_factory.mktemp("files")
    mf = files.save_model(root / "m.npz", model, comp)
    df = files.save_design(root / "d.npz", wb.design_lqg(model, comp), model, comp)
    return mf, df


@SETTINGS
@given(how=MUTATION)
def test_mutated_model_files_are_refused_or_identical(tmp_path_factory, small_files, how):
    mf, _ = small_files
    original, ocomp, _ = files.load_model(mf)
    path = tmp_path_factory.mktemp("mm") / "m.npz"
    path.write_bytes(_mutate(mf.read_bytes(), how))
    try:
        model, comp, _ = files.load_model(path)
    except wb.InputError:
        return
    for key in ("A", "B", "C_acc", "D_acc", "v", "x0"):
        np.testing.assert_array_equal(getattr(model, key), getattr(original, key))
    np.testing.assert_array_equal(comp.C_pos, ocomp.C_pos)


@settings(SETTINGS, max_examples=30)
@given(how=MUTATION)
def test_mutated_design_files_are_refused_or_identical(tmp_path_factory, small_files, how):
    _, df = small_files
    original, *_ = files.load_design(df)
    path = tmp_path_factory.mktemp("dm") / "d.npz"
    path.write_bytes(_mutate(df.read_bytes(), how))
    try:
        design, *_ = files.load_design(path)
    except wb.InputError:
        return
    for key in ("K", "L", "P", "Y"):
        np.testing.assert_array_equal(getattr(design, key), getattr(original, key))
    np.testing.assert_array_equal(design.A_c, original.A_c)


def test_a_design_with_its_own_eps_and_force_noise_round_trips(tmp_path):
    # Every design setting is used when the file is rebuilt: a design with a non-default ε and
    # force noise reads back with the same controller (a setting dropped on load would give
    # another controller and the file would be refused as edited).
    plant = wb.chain_plant([1.0, 2.0], [3.0, 1.0], [0.3, 0.2], ts=0.01)
    d = wb.simulate_experiment(plant, duration=20.0, seed=2)
    model = wb.identify_inertance(d.u, d.y_acc, plant.ts, 4)
    comp = wb.compliance_from_inertance(model)
    design = wb.design_lqg(model, comp, eps=0.05, force_noise=0.3, E_u=1e-5)
    path = files.save_design(tmp_path / "d.npz", design, model, comp)
    back = files.load_design(path)[0]
    assert back.settings["eps"] == 0.05 and back.settings["force_noise"] == 0.3
    # the compliance check is done again on load, with the tolerance the design used
    assert back.settings["compliance_check"] == design.settings["compliance_check"]
    assert back.settings["compliance_check"]["enforced"]
    for k in "ABCD":
        np.testing.assert_array_equal(getattr(back.controller, k), getattr(design.controller, k))


def test_a_stored_filter_the_library_refuses_is_named_with_its_error_cut_at_100(
        tmp_path, monkeypatch):
    """The library's reason is quoted, on one line and at most 100 characters of it (a
    constructor's message can run to pages)."""
    plant = wb.chain_plant([1.0, 2.0], [3.0, 1.0], [0.3, 0.2], ts=0.01)
    model = wb.as_inertance_model(plant.inertance)
    comp = wb.compliance.ComplianceModel(A=model.A, B=model.B, C_pos=plant.C_pos, ts=plant.ts,
                                         method="plant", horizon=0, fit_residual=0.0)
    path = files.save_design(tmp_path / "d.npz", wb.design_lqg(model, comp, compliance_tol=None),
                             model, comp)
    reason = "first line\n" + "x" * 120 + " end"

    def refuse(arrays, prefix, ts):
        raise ValueError(reason)

    monkeypatch.setattr(files, "_ss_from", refuse)
    quoted = " ".join(reason.split())[:100]
    assert len(quoted) == 100
    with pytest.raises(wb.FileFormatError, match=rf"the stored G_bp is not a state-space "
                                                 rf"system \({quoted}\)\.$"):
        files.load_design(path)


def test_a_model_file_whose_compliance_has_no_fit_residual_reads_as_nan(tmp_path, small_files):
    # fit_residual is null for a compliance that fits nothing (JSON has no NaN): it reads as NaN.
    mf, _ = small_files
    edit(mf, tmp_path / "m.npz", lambda arrays, meta: meta["compliance"].update(fit_residual=None))
    model, comp, _ = files.load_model(tmp_path / "m.npz")
    assert comp is not None and np.isnan(comp.fit_residual)
    np.testing.assert_array_equal(comp.C_pos, files.load_model(mf)[1].C_pos)


def test_a_design_file_without_a_compliance_check_is_rebuilt_with_the_default_one(
        small_files, tmp_path):
    # A design whose settings do not say how its compliance was checked (an older file) is
    # rebuilt, and verified, under the default check: enforced, at DEFAULT_COMPLIANCE_TOL.
    from workbench.compliance_check import DEFAULT_COMPLIANCE_TOL

    _, df = small_files
    stored = arrays_meta(df)[1]["settings"]["compliance_check"]
    path = edit(df, tmp_path / "d.npz",
                lambda arrays, meta: meta["settings"].pop("compliance_check"))
    design, *_ = files.load_design(path)
    check = design.settings["compliance_check"]
    assert check["enforced"] is True and check["tol"] == DEFAULT_COMPLIANCE_TOL
    assert check["band_error"] == pytest.approx(stored["band_error"], rel=1e-12)
    original, *_ = files.load_design(df)
    np.testing.assert_array_equal(np.asarray(design.controller.A),
                                  np.asarray(original.controller.A))


@pytest.mark.parametrize("kind", ["plant", None, 3])
def test_metadata_of_no_known_kind_are_refused_by_what_they_say(small_files, tmp_path, kind):
    # file_kind cannot tell what the archive holds (its metadata name no model or design): the
    # reader says what the metadata claim, after the hash is recomputed (so that only the kind
    # check can see the change).
    mf, _ = small_files
    path = edit(mf, tmp_path / "m.npz", lambda arrays, meta: meta.update(kind=kind))
    with pytest.raises(wb.FileFormatError) as err:
        files.load_model(path)
    assert str(err.value) == f"{path}: holds a {kind!r}, expected a 'model'."


def test_a_file_of_the_other_kind_is_named_with_what_to_pass(small_files):
    mf, df = small_files
    with pytest.raises(wb.FileFormatError) as err:
        files.load_model(df)
    assert str(err.value) == (f"{df}: holds a design, expected a model (design takes the model "
                              "file written by identify).")
    with pytest.raises(wb.FileFormatError) as err:
        files.load_design(mf)
    assert str(err.value) == (f"{mf}: holds a model, expected a design (certify and simulate "
                              "take the design file written by design).")


def test_record_memory_estimate_is_the_real_peak_within_a_small_factor(tmp_path, monkeypatch):
    # read_record refuses, before parsing, a record that would not fit: its estimate must be
    # near the traced peak of the parse (measured: 0.87 of it; the bound allows 0.5 to 8).
    import tracemalloc

    from workbench import records

    rng = np.random.default_rng(0)
    data = np.column_stack([np.arange(20000) * 1e-3, rng.standard_normal((20000, 6))])
    path = tmp_path / "r.csv"
    np.savetxt(path, data, delimiter=",", header="t,u1,u2,y1,y2,y3,y4", comments="",
               fmt="%.6g")
    estimate = {}
    monkeypatch.setattr(records, "check_memory",
                        lambda nbytes, what, advice: estimate.setdefault("bytes", nbytes))
    tracemalloc.start()
    try:
        records.read_record(path)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert 0.5 * peak <= estimate["bytes"] <= 8.0 * peak


def test_content_hash_is_of_the_values_not_their_byte_order_or_width():
    # A file rewritten big-endian (or an integer member) holds the same numbers: same hash.
    A = np.arange(6.0).reshape(2, 3)
    meta = {"kind": "model", "ts": 0.01}
    h = files.content_hash({"A": A}, meta)
    assert files.content_hash({"A": A.astype(">f8")}, meta) == h
    assert files.content_hash({"A": A.astype(np.int64)}, meta) == h
    assert files.content_hash({"A": A + 1e-12}, meta) != h


def test_a_model_file_keeps_the_compliance_fit_residual(tmp_path):
    # The fit residual is the compliance's own quality measure: it reads back bit for bit.
    plant = wb.chain_plant([1.0, 2.0], [3.0, 1.0], [0.3, 0.2], ts=0.01)
    d = wb.simulate_experiment(plant, duration=20.0, seed=2)
    model = wb.identify_inertance(d.u, d.y_acc, plant.ts, 4)
    comp = wb.compliance_from_inertance(model)
    assert np.isfinite(comp.fit_residual) and comp.fit_residual > 0
    path = files.save_model(tmp_path / "m.npz", model, comp)
    back = files.load_model(path)[1]
    assert back is not None and back.fit_residual == comp.fit_residual


def _design_file_with(tmp_path, small_files, key, rel):
    """The small design file with member `key` moved by `rel` (relative, Frobenius), the
    content hash recomputed: only the rebuild-and-compare check can see the edit."""
    import json

    _, df = small_files
    with np.load(df) as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("__meta__")))
    M = arrays[key]
    E = np.zeros_like(M)
    E.flat[0] = 1.0
    arrays[key] = M + rel * np.linalg.norm(M) * E
    meta.pop("content_sha256")
    meta.pop("format_version", None)
    return files._write_npz(tmp_path / f"{key}.npz", arrays, meta)


@pytest.mark.parametrize("key", ["P", "Y"])
def test_riccati_solutions_are_compared_with_their_own_tolerance(tmp_path, small_files, key):
    # P and Y are determined to fewer digits than the gains: 1e-8 is inside riccati_rtol
    # (1e-7) and outside rtol (1e-9), so they pass; the same edit of a gain does not.
    path = _design_file_with(tmp_path, small_files, key, 1e-8)
    files.load_design(path)
    with pytest.raises(wb.FileFormatError, match=f"the stored {key} does not match"):
        files.load_design(path, riccati_rtol=1e-9)


def test_a_gain_moved_within_the_riccati_tolerance_is_refused(tmp_path, small_files):
    path = _design_file_with(tmp_path, small_files, "K", 1e-8)
    with pytest.raises(wb.FileFormatError, match="the stored K does not match"):
        files.load_design(path)


def test_the_provenance_names_the_checkout_commit():
    import shutil
    import subprocess
    from pathlib import Path

    from workbench import files

    root = Path(files.__file__).resolve().parent.parent
    git = shutil.which("git")
    head = (subprocess.run([git, "-C", str(root), "rev-parse", "HEAD"], capture_output=True,
                           text=True, check=False) if git else None)
    if head is None or head.returncode != 0:
        pytest.skip("the package is not in a git checkout here (an installed copy)")
    commit = files.provenance()["git_commit"]
    assert commit == head.stdout.strip() and len(commit) == 40


@pytest.mark.parametrize("failure", [FileNotFoundError(2, "No such file", "git"),
                                     PermissionError(13, "Permission denied"),
                                     "timeout", "exit 128", "no output"])
def test_the_commit_is_none_when_git_cannot_say(monkeypatch, failure):
    # No git on the machine, one that may not run, one that hangs (the 5 s limit), a copy that
    # is not a checkout (exit 128), nothing printed: the provenance says None, never an error.
    import subprocess

    from workbench import files

    def run(argv, **kwargs):
        assert argv[0] == "git" and argv[-2:] == ["rev-parse", "HEAD"]
        assert kwargs["timeout"] == 5
        if isinstance(failure, OSError):
            raise failure
        if failure == "timeout":
            raise subprocess.TimeoutExpired(argv, kwargs["timeout"])
        code, out = (128, "") if failure == "exit 128" else (0, "\n")
        return subprocess.CompletedProcess(argv, code, stdout=out, stderr="")

    monkeypatch.setattr(files.subprocess, "run", run)
    assert files._git_commit() is None  # what provenance() stores as "git_commit"


def test_the_configuration_hash_is_of_compact_sorted_json():
    import hashlib

    from workbench import files

    # known answer: the SHA-256 of the compact, key-sorted JSON text
    text = '{"a":[1,2.5],"b":{"c":"x"}}'
    assert files.config_hash({"b": {"c": "x"}, "a": [1, 2.5]}) == hashlib.sha256(
        text.encode("utf-8")).hexdigest()


# -- the archive reader's refusals, one defect each (workbench._npz) ---------------------------

def _archive(path, members: dict) -> str:
    import zipfile

    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    return str(path)


def _npy(arr, version=None) -> bytes:
    import io

    buf = io.BytesIO()
    np.lib.format.write_array(buf, np.asarray(arr), version=version, allow_pickle=False)
    return buf.getvalue()


def test_input_file_names_each_kind_of_path_it_cannot_read(tmp_path):
    import os

    from workbench._npz import input_file

    fifo = tmp_path / "pipe"
    os.mkfifo(fifo)
    with pytest.raises(wb.InputError, match=r"pipe: is a FIFO \(named pipe\); expected a "
                                            r"regular design file\.$"):
        input_file(fifo, "design file")
    with pytest.raises(wb.InputError, match=r"null: is not a regular file \(a device or "
                                            r"socket\); expected a record\.$"):
        input_file("/dev/null", "record")
    (tmp_path / "f").write_text("x")
    with pytest.raises(wb.InputError, match=r"f/inside: cannot be read \(Not a directory\)\.$"):
        input_file(tmp_path / "f" / "inside", "record")  # ENOTDIR: neither missing nor a loop
    assert input_file(tmp_path / "f", "record") == tmp_path / "f"
    with pytest.raises(wb.InputError, match=r": is a directory; expected a file\.$"):
        input_file(tmp_path)  # what the file should be, by default: a file


def test_input_file_refuses_a_file_it_may_not_read(tmp_path, monkeypatch):
    # os.access decides (root bypasses file modes, so the denial is injected here; the hostile
    # corpus's "record unreadable" case runs it for real as another user).
    import os

    from workbench import _npz

    (tmp_path / "r.csv").write_text("t,u1,y1\n0,1,2\n")
    real = os.access
    asked = []

    def access(path, mode, **kwargs):
        asked.append(mode)
        return False if mode == os.R_OK else real(path, mode, **kwargs)

    monkeypatch.setattr(_npz.os, "access", access)
    with pytest.raises(wb.InputError, match=r"r\.csv: permission denied; the record is not "
                                            r"readable\.$"):
        _npz.input_file(tmp_path / "r.csv", "record")
    assert asked == [os.R_OK]


@pytest.mark.parametrize("version", [(1, 0), (2, 0), (3, 0)])
def test_every_npy_header_version_reads(tmp_path, version):
    from workbench._npz import Member, read_npz

    a = np.arange(6.0).reshape(2, 3)
    path = _archive(tmp_path / "v.npz", {"A.npy": _npy(a, version)})
    np.testing.assert_array_equal(read_npz(path, {"A": Member()})["A"], a)


@pytest.mark.parametrize("members, schema, match", [
    ({"A.npy": b"\x93NUMPY\x04\x00" + b"\x00" * 120}, None,
     r"member 'A': unknown \.npy version \(4, 0\)\."),
    ({"A": _npy(np.eye(2))}, None, r"member 'A' is not an \.npy array\."),
    ({"A.npy": _npy(np.eye(40)), "B.npy": _npy(np.eye(40))}, "small",
     r"the members hold more than 20000 bytes; not a workbench file\."),
])
def test_archive_member_defects_are_refused_by_name(tmp_path, members, schema, match):
    from workbench._npz import Member, read_npz

    path = _archive(tmp_path / "m.npz", members)
    spec = {name.removesuffix(".npy"): Member() for name in members}
    kwargs = {"max_total_bytes": 20000} if schema == "small" else {}
    with pytest.raises(wb.FileFormatError, match=match):
        read_npz(path, spec, **kwargs)
    # one member of 12 800 bytes is under that limit: the sum is what is bounded
    if schema == "small":
        assert read_npz(_archive(tmp_path / "one.npz", {"A.npy": _npy(np.eye(40))}),
                        {"A": Member()}, max_total_bytes=20000)["A"].shape == (40, 40)


def test_metadata_check_goes_on_past_an_optional_key_that_is_absent():
    # an optional key missing is skipped, and the keys after it are still checked
    spec = {"note": (lambda x: isinstance(x, str), False, "a string"),
            "ts": (lambda x: isinstance(x, float) and x > 0, True, "a positive float")}
    files._check({"ts": 1e-3}, "m.npz", spec)
    with pytest.raises(wb.FileFormatError, match=r"^m\.npz: metadata 'ts' should be a positive "
                                                 r"float; got '-1\.0'\.$"):
        files._check({"ts": -1.0}, "m.npz", spec)
    with pytest.raises(wb.FileFormatError, match=r"^m\.npz: settings has no 'ts'\.$"):
        files._check({}, "m.npz", spec, "settings")
    with pytest.raises(wb.FileFormatError, match=r"^m\.npz: unknown metadata key\(s\) \['x'\]"):
        files._check({"ts": 1e-3, "x": 1}, "m.npz", spec)
