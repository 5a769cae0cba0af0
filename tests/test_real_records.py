"""Issue 12: measured records. The compliance checked where it is used, the noise model,
refine_pem that never makes things worse, the decimation check, and the command line that says
all of it (on the DaISy robot arm record and on plants that are not the paper's)."""

import subprocess
import sys
import warnings
from pathlib import Path

import control
import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb
from workbench.noise_model import kalman_gain, one_step_prediction

ROOT = Path(__file__).resolve().parents[1]
ARM = ROOT / "studies" / "data" / "daisy_robot_arm" / "robot_arm.csv"
SPLIT = 700  # identification samples; the rest (324) is held out


@pytest.fixture(scope="module")
def arm():
    data = np.loadtxt(ARM, delimiter=",", skiprows=1)
    return data[:, :1], data[:, 1:]


@pytest.fixture(scope="module")
def arm_model(arm):
    u, y = arm
    return wb.identify_inertance(u[:SPLIT], y[:SPLIT], 1.0, 4, noise_model=True)


# --- the compliance check --------------------------------------------------------------------

def test_exact_compliance_is_trusted_to_round_off(plant):
    check = wb.check_compliance(plant, plant.C_pos)
    # measured 1.2e-11 in band, 1.4e-8 below, 9.4e-12 over 20 000 samples
    assert check.trusted and not check.near_dc_mode
    assert check.band_error < 1e-9 and check.below_band_error < 1e-6
    assert check.horizon == 20000 and check.horizon_error < 1e-9
    assert check.valid_from == 0.0


def test_paper_fit_compliance_error_is_measured_not_assumed(model, compliance):
    check = wb.check_compliance(model, compliance)
    # The paper's n + 1 Markov-parameter fit: 1.3e-4 in band (measured), far below 10 %.
    assert 1e-6 < check.band_error < 1e-3
    assert check.trusted


def test_robot_arm_compliance_is_refused(arm_model):
    comp = wb.compliance_from_inertance(arm_model)
    assert comp.fit_residual < 1e-2  # what the paper's residual says: fine
    check = wb.check_compliance(arm_model, comp)
    assert not check.trusted and check.near_dc_mode
    assert check.band_error > 0.9 and check.horizon_error > 0.9  # 100 % wrong
    assert check.valid_from == np.inf
    assert "cannot be recovered from acceleration at low frequency" in check.describe()
    with pytest.raises(wb.AssumptionError, match="compliance cannot be trusted") as info:
        wb.design_lqg(arm_model, comp)
    assert info.value.assumption == "compliance valid in the command band"
    design = wb.design_lqg(arm_model, comp, compliance_tol=None)  # the explicit override
    stored = design.settings["compliance_check"]
    assert stored["trusted"] is False and stored["enforced"] is False


def test_a_near_dc_mode_limits_the_band_where_position_is_valid():
    # A soft spring to the ground (1e-6 N/m): a mode at 1.3e-4 Hz.  A model identified from 30 s
    # of it keeps a static acceleration gain (0 to 1e-2 of its peak depending on the noise
    # seed, and on the round-off of the simulated record); here that defect is put in by hand:
    # the true inertance plus a static gain δ on the forced mass.  Position is then valid in
    # the command band but not below a frequency that grows with δ (the compliance error
    # grows like δ/ω² below the band).
    plant = wb.mechanical_plant([[1, 0], [0, 0.5]], [[0.2001, -0.2], [-0.2, 0.2]],
                                [[2 + 1e-6, -2], [-2, 2]], [[1], [0]], 1e-3)
    true = wb.as_inertance_model(plant)
    exact = wb.check_compliance(true, wb.compliance_from_inertance(true))
    assert not exact.near_dc_mode and exact.valid_from == 0.0
    valid_from = []
    for delta in (0.02, 0.2):
        model = wb.as_inertance_model(control.ss(true.A, true.B, true.C_acc,
                                                 true.D_acc + [[delta], [0.0]], plant.ts))
        check = wb.check_compliance(model, wb.compliance_from_inertance(model))
        assert check.near_dc_mode and check.trusted
        assert 0 < check.valid_from < check.band[0]
        assert "position is valid only above" in check.describe()
        valid_from.append(check.valid_from)
    # measured 3.9e-4 and 1.24e-3 rad/s: a tenfold δ, about √10 in frequency (error ∝ δ/ω²)
    assert valid_from[1] / valid_from[0] == pytest.approx(np.sqrt(10), rel=0.25)
    # Its exact compliance has no such limit: the limit is the identified model's.
    assert wb.check_compliance(plant, plant.C_pos).valid_from == 0.0


def test_free_free_plant_is_refused_by_both_entry_points(plant):
    # Two free masses joined by a spring: a rigid-body mode (eigenvalues at 0).
    with pytest.raises(wb.AssumptionError, match="asymptotically stable"):
        wb.mechanical_plant(np.eye(2), [[0.1, -0.1], [-0.1, 0.1]], [[1, -1], [-1, 1]],
                            [[1], [0]], 1e-3)
    from dataclasses import replace

    rigid = replace(plant, A_ct=np.zeros_like(plant.A_ct))
    with pytest.raises(wb.AssumptionError, match="asymptotically stable"):
        wb.simulate_experiment(rigid, duration=1.0)


def test_compliance_check_rejects_a_compliance_of_another_size(model):
    with pytest.raises(wb.InputError, match="should be 2 x 4"):
        wb.check_compliance(model, np.ones((2, 3)))


# --- the noise model -------------------------------------------------------------------------

def _innovations_record(seed=0, n_samples=20000):
    rng = np.random.default_rng(seed)
    A = np.array([[0.9, 0.2], [-0.2, 0.9]])
    B, C, D = np.array([[1.0], [0.5]]), np.array([[1.0, 0.3]]), np.array([[0.1]])
    K = np.array([[0.5], [0.2]])
    u = rng.standard_normal((n_samples, 1))
    eps = 0.3 * rng.standard_normal((n_samples, 1))
    x, y = np.zeros(2), np.empty((n_samples, 1))
    for k in range(n_samples):
        y[k] = C @ x + D @ u[k] + eps[k]
        x = A @ x + B @ u[k] + K @ eps[k]
    return (A, C, K), u, y + 0.7


def _predictor_markov(A, C, K, n=10):
    out, X = [], K.copy()
    for _ in range(n):
        out.append((C @ X).item())
        X = (A - K @ C) @ X
    return np.array(out)


def test_noise_model_recovers_a_known_kalman_gain():
    (A, C, K), u, y = _innovations_record()
    model = wb.identify_inertance(u, y, 1.0, 2, block_rows=10, noise_model=True)
    assert model.K is not None
    # basis-free: the predictor's Markov parameters C (A − K C)^i K; measured within 2 %
    assert_allclose(_predictor_markov(model.A, model.C_acc, model.K)[:4],
                    _predictor_markov(A, C, K)[:4], rtol=0.05, atol=0.01)
    R_e = model.settings["noise_model"]["innovation_cov"]
    assert_allclose(R_e, [[0.09]], rtol=0.05)
    val = wb.validate_model(model, u, y)
    # the one-step prediction uses the noise: measured 87.5 % against 81.3 % simulated
    assert val.prediction_fit_percent[0] > val.fit_percent[0] + 4


def test_no_noise_model_is_said_not_invented(arm_model):
    assert arm_model.K is None
    assert "no noise model" in arm_model.settings["noise_model"]["none"]
    with pytest.raises(wb.NumericalError, match="too few"):
        kalman_gain(np.eye(2) * 0.5, np.ones((1, 2)), np.ones((10, 1)))


def test_one_step_prediction_of_a_noise_free_model_is_the_simulation(plant, id_data, model):
    # With K = 0 the predictor is the simulation (x̂ started at 0 instead of x0 = 0: same).
    y_pred = one_step_prediction(model, np.zeros((4, 2)), id_data.u[:2000], id_data.y_acc[:2000])
    assert_allclose(y_pred, id_data.y_acc[:2000], rtol=0, atol=1e-8)


# --- refine_pem never makes things worse -------------------------------------------------------

def test_refine_pem_keeps_the_best_held_out_iterate(arm, arm_model):
    u, y = arm
    held_out = (u[SPLIT:], y[SPLIT:])
    before = wb.validate_model(arm_model, *held_out).fit_percent[0]
    refined = wb.refine_pem(arm_model, u[:SPLIT], y[:SPLIT], validation=held_out)
    info = refined.settings["pem"]
    after = wb.validate_model(refined, *held_out).fit_percent[0]
    assert after >= before - 1e-9
    assert info["selection"] == "held-out fit"
    assert info["validation_fit_before"] == pytest.approx(before, abs=1e-9)
    assert info["converged"] is False or info["status"] in ("Solve_Succeeded",
                                                           "Solved_To_Acceptable_Level")
    # Without a held-out record the training cost decides, and the held-out fit may drop
    # (measured 96.73 -> 96.60 %): exactly why the validation option exists.
    plain = wb.refine_pem(arm_model, u[:SPLIT], y[:SPLIT])
    assert plain.settings["pem"]["final_cost"] <= plain.settings["pem"]["initial_cost"]


def test_refine_pem_reports_an_iteration_limit_as_not_converged(plant):
    data = wb.simulate_experiment(plant, duration=20.0, seed=4, noise_std=0.01, hold=50)
    slow = wb.identify_inertance(data.u[::50], data.y_acc[::50], 50 * plant.ts, 4, block_rows=8)
    refined = wb.refine_pem(slow, data.u[::50], data.y_acc[::50], max_iter=2)
    info = refined.settings["pem"]
    assert info["status"] == "Maximum_Iterations_Exceeded" and info["converged"] is False
    assert info["final_cost"] <= info["initial_cost"]


# --- decimation beyond the bandwidth ------------------------------------------------------------

def test_decimation_that_loses_a_mode_says_so():
    chain = wb.chain_plant([1.0, 0.2], [2.0, 400.0], [0.2, 0.4], [[1.0], [0.0]], ts=1e-3)
    data = wb.simulate_experiment(chain, duration=60.0, seed=2, noise_std=0.01)
    with pytest.warns(wb.WorkbenchWarning, match="modes above the decimated Nyquist"):
        lost = wb.identify_decimated(data.u, data.y_acc, chain.ts, 2, factor=200, block_rows=10)
    assert lost.settings["decimation_check"]["beyond_bandwidth"]
    with warnings.catch_warnings():
        warnings.simplefilter("error", wb.WorkbenchWarning)
        kept = wb.identify_decimated(data.u, data.y_acc, chain.ts, 4, factor=5, block_rows=20)
    assert not kept.settings["decimation_check"]["beyond_bandwidth"]


# --- the command line -----------------------------------------------------------------------

def _cli(*args, cwd):
    """The command line in a process of its own (``python -m workbench.cli``)."""
    return subprocess.run([sys.executable, "-m", "workbench.cli", *map(str, args)], cwd=cwd,
                          capture_output=True, text=True)


@pytest.fixture
def cli_here(tmp_path, capsys, monkeypatch):
    """The command line in this process, run in tmp_path: what :func:`_cli` returns, without
    the seconds a fresh interpreter spends importing the numerical stack."""
    from types import SimpleNamespace

    from workbench import cli

    monkeypatch.chdir(tmp_path)

    def run(*args):
        capsys.readouterr()
        try:
            code = cli.main([str(a) for a in args])
        except SystemExit as exc:  # argparse
            code = exc.code
        out, err = capsys.readouterr()
        return SimpleNamespace(returncode=code, stdout=out, stderr=err)

    return run


def test_cli_on_the_robot_arm(tmp_path, cli_here):
    rows = ARM.read_text().splitlines()
    (tmp_path / "id.csv").write_text("\n".join(rows[:SPLIT + 1]) + "\n")
    (tmp_path / "val.csv").write_text("\n".join([rows[0]] + rows[SPLIT + 1:]) + "\n")
    # the first command in a process of its own (the module entry point), the others here
    r = _cli("identify", "id.csv", "--ts", "1", "--out", "m.npz", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    out = r.stdout
    assert out.startswith("read id.csv: 700 samples; forces ['u1'], accelerations ['y1']")
    assert "order 4 (default; suggest_order: 4; singular values 0.79, 0.772" in out
    assert "fit per output: 96.93 %" in out and "residual whiteness per output: 0.24" in out
    assert "position cannot be recovered from acceleration at low frequency" in out
    assert "warning: the compliance is not trusted for design" in out
    r = cli_here("design", "m.npz", "--out", "d.npz")
    assert r.returncode == 2 and "the compliance cannot be trusted" in r.stderr
    r = cli_here("design", "m.npz", "--out", "d.npz", "--allow-untrusted-compliance")
    assert r.returncode == 0 and "NOT trusted" in r.stdout, r.stderr
    r = cli_here("validate", "m.npz", "val.csv", "--ts", "1", "--figure", "v.png")
    assert r.returncode == 0, r.stderr
    assert "simulation fit per output: 96.73 %" in r.stdout
    assert "one-step prediction: not available (no noise model" in r.stdout
    assert (tmp_path / "v.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    r = cli_here("validate", "m.npz", "val.csv", "--ts", "2")
    assert r.returncode == 2 and "sampled at 2 s; the model m.npz is at 1 s" in r.stderr


def test_cli_order_auto_and_the_stored_provenance(tmp_path, cli_here):
    from workbench import files

    r = cli_here("record", "paper", "--duration", "5", "--out", "r.csv")
    assert r.returncode == 0, r.stderr
    r = cli_here("identify", "r.csv", "--order", "auto", "--out", "m.npz")
    assert r.returncode == 0, r.stderr
    assert "order 4 (given; suggest_order: 4" in r.stdout
    _, _, meta = files.load_model(tmp_path / "m.npz")
    config = meta["provenance"]["config"]
    assert config["columns"]["u"] == ["u1", "u2"] and config["compliance_check"]["trusted"]


def test_help_does_not_import_the_numerical_stack():
    # `workbench --help` under 1 s (issue 12) needs python-control, cvxpy, CasADi, matplotlib
    # and dask left unimported; the time itself is measured in the real-data study.
    code = ("import sys, contextlib, io\nfrom workbench import cli\n"
            "with contextlib.suppress(SystemExit), contextlib.redirect_stdout(io.StringIO()):\n"
            "    cli.main(['--help'])\n"
            "heavy = [m for m in ('control', 'cvxpy', 'casadi', 'matplotlib', 'dask', 'scipy')"
            " if m in sys.modules]\nprint(heavy)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    assert r.stdout.strip() == "[]", r.stdout + r.stderr


# --- time columns printed to their precision -------------------------------------------------

@pytest.mark.parametrize("header, scale, fmt", [("t", 1.0, "{:.6f}"), ("t_ms", 1e3, "{:.3f}")],
                         ids=["s with 6 decimals", "ms with 3 decimals"])
def test_a_time_column_rounded_when_printed_is_read(tmp_path, header, scale, fmt):
    # 48 kHz printed to 1 µs: the rounding (5e-7 s) is 2.4 % of a step, beyond the 1 % rule;
    # it is the printed precision that decides.
    ts = 1 / 48000
    rng = np.random.default_rng(0)
    rows = [f"{header},u1,y1"] + [f"{fmt.format(k * ts * scale)},{a:.6f},{b:.6f}"
                                  for k, (a, b) in enumerate(rng.standard_normal((3000, 2)))]
    path = tmp_path / "r.csv"
    path.write_text("\n".join(rows) + "\n")
    record = wb.records.read_record(path)
    assert record.ts == pytest.approx(ts, rel=1e-5)
    assert record.source == str(path) and repr(record).startswith(f"Record({path}: ")
    # a missing sample is still one
    del rows[1500]  # data row 1499, line 1501: the gap is between lines 1500 and 1501
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(wb.InputError, match="from line 1500 to 1501 it steps .*: a missing"):
        wb.records.read_record(path)


@pytest.mark.parametrize("header, scale", [("t", 1.0), ("t_ms", 1e3)])
def test_jitter_the_printed_precision_shows_is_refused_in_either_unit(tmp_path, header, scale):
    """1 kHz printed to 1 µs (6 decimals in s, 3 in ms): the tolerance is 1 % of a step, since
    the printing is finer; a sample 30 µs (3 %) off is jitter, whatever the column's unit."""
    ts = 1e-3
    t = np.arange(2000) * ts
    t[700] += 30e-6
    digits = 6 if scale == 1.0 else 3
    rows = [f"{header},u1,y1"] + [f"{tk * scale:.{digits}f},{k % 7 - 3}.0,{k % 5 - 2}.0"
                                  for k, tk in enumerate(t)]
    path = tmp_path / "r.csv"
    path.write_text("\n".join(rows) + "\n")
    with pytest.raises(wb.InputError, match=r"from line 701 to 702 it steps 0\.00103 s .*"
                                            r"tolerance 2e-05 s"):
        wb.records.read_record(path)
    t[700] -= 25e-6  # 5 µs off: within 1 % of a step
    rows = [f"{header},u1,y1"] + [f"{tk * scale:.{digits}f},{k % 7 - 3}.0,{k % 5 - 2}.0"
                                  for k, tk in enumerate(t)]
    path.write_text("\n".join(rows) + "\n")
    assert wb.records.read_record(path).ts == pytest.approx(ts, rel=1e-9)


@pytest.mark.parametrize("newline", ["\n", ""])
def test_a_line_of_exactly_max_line_characters_is_read_and_one_more_is_refused(tmp_path,
                                                                                newline):
    """The limit is inclusive, for a line inside the file and for a last line without a
    newline (read in a different place)."""
    from workbench.errors import FileFormatError
    from workbench.records import MAX_LINE, _scan_text

    ok = tmp_path / "ok.csv"
    ok.write_text("t,u,y\n#" + "x" * (MAX_LINE - 1) + newline, encoding="utf-8")
    head, n = _scan_text(ok)
    assert n == 2 and len(head[1]) == MAX_LINE
    long = tmp_path / "long.csv"
    long.write_text("t,u,y\n#" + "x" * MAX_LINE + newline, encoding="utf-8")
    with pytest.raises(FileFormatError, match=f"line 2 is longer than {MAX_LINE}"):
        _scan_text(long)


def test_an_npz_record_of_one_force_and_one_accelerometer_may_hold_1d_arrays(tmp_path):
    """u and y_acc of shape (N,) are one channel each, read as (N, 1), with the file's ts;
    integer samples are read as floats."""
    rng = np.random.default_rng(4)
    u, y = rng.integers(-5, 5, 400), rng.standard_normal(400)
    path = tmp_path / "one.npz"
    np.savez(path, u=u, y_acc=y, ts=np.array(0.01))
    record = wb.records.read_record(path)
    assert record.u.shape == (400, 1) and record.y_acc.shape == (400, 1)
    assert record.u.dtype == np.float64 and np.array_equal(record.u[:, 0], u)
    assert np.array_equal(record.y_acc[:, 0], y) and record.ts == 0.01
    assert record.source == str(path) and record.ts_source == "file"
    assert record.columns["u"] == ["u[:, 0]"] and record.columns["y_acc"] == ["y_acc[:, 0]"]


def test_an_npz_record_without_ts_takes_the_argument_or_says_it_needs_one(tmp_path):
    rng = np.random.default_rng(5)
    path = tmp_path / "no_ts.npz"
    np.savez(path, u=rng.standard_normal((300, 1)), y_acc=rng.standard_normal((300, 2)))
    record = wb.records.read_record(path, ts=0.002)
    assert record.ts == 0.002 and record.ts_source == "ts argument"
    with pytest.raises(wb.InputError, match=rf"^{path}: no sampling time: add a time column "
                                            r"\(t, in s\) or pass ts \(--ts\)\.$"):
        wb.records.read_record(path)
    # with a ts in the file, an argument that agrees is taken, one that does not is refused
    np.savez(path, u=rng.standard_normal((300, 1)), y_acc=rng.standard_normal((300, 2)),
             ts=np.array(0.002))
    assert wb.records.read_record(path, ts=0.002).ts_source == "ts argument"
    with pytest.raises(wb.InputError, match=r"--ts 0\.001 s contradicts the record's file "
                                            r"\(0\.002 s\); drop --ts or fix the record\.$"):
        wb.records.read_record(path, ts=0.001)


def test_a_bad_value_is_quoted_as_the_file_holds_it_line_endings_included(tmp_path):
    """A quoted field with a line break inside, in a CRLF file: the message shows the field's
    own characters (\\r\\n), not a translation of them."""
    path = tmp_path / "crlf.csv"
    path.write_bytes(b't,u1,y1\r\n0.0,1.0,2.0\r\n0.01,"1\r\n2",3.0\r\n0.02,1.0,2.0\r\n')
    with pytest.raises(wb.InputError, match=r"line 3, column 'u1': '1\\r\\n2' is not a real "
                                            r"number\.$"):
        wb.records.read_record(path)
