"""The command line and the model/design files: same numbers as the Python API, clear errors."""

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb
from workbench import cli, files


@pytest.fixture(scope="module")
def csv_record(tmp_path_factory, plant):
    # The CSV is written by the experiment simulator itself (issue 6).
    d = wb.simulate_experiment(plant, duration=20.0, seed=1)
    path = d.to_csv(tmp_path_factory.mktemp("cli") / "record.csv")
    assert path.read_text().splitlines()[0] == "t,u1,u2,y1,y2"
    return path, d


MODEL_MATRICES = ("A", "B", "C_acc", "D_acc", "v", "x0")
DESIGN_MATRICES = ("K", "L", "P", "Y", "B_cy", "B_cr")  # A_c, B_c, C_c: the controller's A, B, C


def assert_same_model(got, want, atol=1e-12):
    """Every matrix of the model, scaled: a swapped or mis-read column changes B, C_acc or D_acc
    while A and v stay put."""
    for name in MODEL_MATRICES:
        g, w = getattr(got, name), getattr(want, name)
        assert g.shape == w.shape, name
        assert_allclose(g, w, rtol=0, atol=atol * max(1.0, np.abs(w).max()), err_msg=name)
    assert got.ts == pytest.approx(want.ts, rel=1e-12)


def assert_same_design(got, want, rtol=1e-12):
    for name in DESIGN_MATRICES:
        g, w = getattr(got, name), getattr(want, name)
        assert g.shape == w.shape, name
        assert_allclose(g, w, rtol=0, atol=rtol * np.abs(w).max(), err_msg=name)
    for name in ("A", "B", "C", "D"):
        assert_allclose(getattr(got.controller, name), getattr(want.controller, name), rtol=0,
                        atol=rtol * max(1.0, np.abs(getattr(want.controller, name)).max()),
                        err_msg=f"controller {name}")


def _run(capsys, *argv):
    code = cli.main([str(a) for a in argv])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_identify_design_certify_match_the_api(tmp_path, csv_record, capsys):
    path, d = csv_record
    model_f, design_f = tmp_path / "model.npz", tmp_path / "design.npz"
    code, _, err = _run(capsys, "identify", path, "--order", 4, "--out", model_f)
    assert code == 0, err
    api_model = wb.identify_inertance(d.u, d.y_acc, 1e-3, 4, block_rows=20)
    model, comp, meta = files.load_model(model_f)
    # The CSV holds the samples to 17 digits and the time column gives ts to ~1e-16: the CLI's
    # model equals the API's to 1e-12 (measured: identical to round-off).
    assert_same_model(model, api_model)
    api_comp = wb.compliance_from_inertance(api_model, method="zoh")
    assert_allclose(comp.C_pos, api_comp.C_pos, rtol=0, atol=1e-12 * np.abs(api_comp.C_pos).max())
    assert meta["provenance"]["config_sha256"] and meta["provenance"]["packages"]["numpy"]

    cfg = tmp_path / "design.toml"
    cfg.write_text('[design]\nE_u = 1e-6\neps = 1e-3\nvariant = "consistent"\n')
    code, _, err = _run(capsys, "design", model_f, "--config", cfg, "--out", design_f)
    assert code == 0, err
    api_design = wb.design_lqg(api_model, api_comp, E_u=1e-6, eps=1e-3)
    design, *_ = files.load_design(design_f)
    assert_same_design(design, api_design)

    code, out, _ = _run(capsys, "certify", design_f, "--no-sdp", "--json")
    api_cert = wb.certify_design(api_design, sdp=False)  # what certify --no-sdp runs
    assert code == (0 if api_cert.certified else cli.EXIT_NOT_CERTIFIED)
    import json

    result = json.loads(out)
    assert result["checks"] == api_cert.checks
    assert result["control"]["verdict"] == api_cert.control.verdict
    assert result["estimator"]["relative_gap"] == pytest.approx(api_cert.estimator.relative_gap,
                                                                rel=1e-6)


def test_load_design_rejects_a_tampered_file(tmp_path, paper_design, model, compliance):
    import json

    path = files.save_design(tmp_path / "d.npz", paper_design, model, compliance)
    z = dict(np.load(path))
    z["controller_A"] = z["controller_A"] * (1 + 1e-6)
    np.savez(path, **z)
    with pytest.raises(wb.FileFormatError, match="content hash does not match"):
        files.load_design(path)
    # with the hash recomputed, the comparison with the rebuilt design still refuses it
    meta = json.loads(str(z.pop("__meta__")))
    meta["content_sha256"] = files.content_hash(z, meta)
    np.savez(path, __meta__=np.array(json.dumps(meta)), **z)
    with pytest.raises(wb.FileFormatError, match="stored A_c does not match"):
        files.load_design(path)


def test_interrupted_write_keeps_the_previous_model(tmp_path, model, compliance, monkeypatch):
    import os

    path = files.save_model(tmp_path / "m.npz", model, compliance)
    before = path.read_bytes()

    def boom(*a, **k):
        raise OSError("killed")

    monkeypatch.setattr(os, "replace", boom)
    with pytest.raises(OSError, match="killed"):
        files.save_model(path, model, None)
    assert path.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


@pytest.mark.parametrize("content, argv_extra, fragment", [
    (None, [], "no such file"),
    ("", [], "the file is empty"),
    ("t,u1,u2,y1,y2\n0,1,2,3\n", [], "header names 5 columns"),
    ("t,u1,y1\n0,a,2\n0.1,1,2\n", [], "line 2, column 'u1': 'a' is not a real number"),
    ("a,b\n1,2\n2,3\n", [], "unrecognized column(s) ['a', 'b']"),
    ("t,u1,y1\n0,1,2\n0.1,1,2\n0.3,1,2\n", [], "equal steps"),
    ("u1,y1\n1,2\n1,2\n", [], "no sampling time"),
])
def test_identify_bad_data(tmp_path, capsys, content, argv_extra, fragment):
    path = tmp_path / "data.csv"
    if content is not None:
        path.write_text(content)
    code, out, err = _run(capsys, "identify", path, *argv_extra)
    assert code == cli.EXIT_INPUT
    assert fragment in err and "Traceback" not in err and err.count("\n") == 1


@pytest.mark.parametrize("toml, fragment", [
    ("[design\nE_u = 1", "malformed TOML"),
    ("[design]\nEu = 1e-6\n", "unknown key"),
    ('[design]\nvariant = "typo"\n', "variant"),
])
def test_design_bad_config(tmp_path, capsys, model, compliance, toml, fragment):
    model_f = files.save_model(tmp_path / "m.npz", model, compliance)
    cfg = tmp_path / "c.toml"
    cfg.write_text(toml)
    code, _, err = _run(capsys, "design", model_f, "--config", cfg, "--out", tmp_path / "d.npz")
    assert code == cli.EXIT_INPUT and fragment in err and "Traceback" not in err


def test_model_file_of_the_wrong_kind(tmp_path, capsys, model, compliance):
    model_f = files.save_model(tmp_path / "m.npz", model, compliance)
    code, _, err = _run(capsys, "certify", model_f)
    assert code == cli.EXIT_INPUT and "holds a model, expected a design" in err


@pytest.mark.parametrize("make", [
    lambda f: f["plant"], lambda f: f["model"], lambda f: f["compliance"],
    lambda f: f["design"], lambda f: f["loop"],
    lambda f: wb.certify_dare(np.eye(2) * 0.5, np.ones((2, 1)), np.eye(2), np.eye(1), sdp=False),
])
def test_results_render_in_a_notebook(plant, model, compliance, paper_design, paper_loop, make):
    obj = make(dict(plant=plant, model=model, compliance=compliance, design=paper_design,
                    loop=paper_loop))
    html = obj._repr_html_()
    assert html.startswith("<pre") and type(obj).__name__ in html


def test_statespace_accepted_where_a_model_is(plant, model):
    # A control.StateSpace (force → acceleration) works wherever an identified model does.
    ss = model.inertance
    c1 = wb.compliance_from_inertance(ss, method="zoh")
    c2 = wb.compliance_from_inertance(model, method="zoh")
    assert_allclose(c1.C_pos, c2.C_pos, rtol=0, atol=0)
    d = wb.simulate_experiment(plant, duration=5.0, seed=2)
    v1 = wb.validate_model(ss, d.u, d.y_acc)
    v2 = wb.validate_model(model, d.u, d.y_acc)
    assert_allclose(v1.fit_percent, v2.fit_percent, rtol=1e-12)
    with pytest.raises(wb.InputError, match="discrete-time"):
        wb.as_inertance_model(__import__("control").ss([[-1.0]], [[1.0]], [[1.0]], [[0.0]]))


def test_identify_reads_columns_by_name_not_position(tmp_path, csv_record, capsys):
    """The same record with its columns in another order gives the same model: a reader that
    took columns by position would swap B's columns (A and v would not show it)."""
    path, d = csv_record
    rows = np.loadtxt(path, delimiter=",", skiprows=1)
    shuffled = tmp_path / "shuffled.csv"
    np.savetxt(shuffled, rows[:, [0, 4, 2, 1, 3]], delimiter=",", fmt="%.17g",
               header="t,y2,u2,u1,y1", comments="")
    out_a, out_b = tmp_path / "a.npz", tmp_path / "b.npz"
    assert _run(capsys, "identify", path, "--order", 4, "--out", out_a)[0] == 0
    assert _run(capsys, "identify", shuffled, "--order", 4, "--out", out_b)[0] == 0
    assert_same_model(files.load_model(out_b)[0], files.load_model(out_a)[0])
    # and the check itself sees a swap of the input columns
    swapped = tmp_path / "swapped.csv"
    np.savetxt(swapped, rows[:, [0, 2, 1, 3, 4]], delimiter=",", fmt="%.17g",
               header="t,u1,u2,y1,y2", comments="")
    out_c = tmp_path / "c.npz"
    assert _run(capsys, "identify", swapped, "--order", 4, "--out", out_c)[0] == 0
    with pytest.raises(AssertionError):
        assert_same_model(files.load_model(out_c)[0], files.load_model(out_a)[0])


def test_identify_decimate_matches_the_api(tmp_path, csv_record, capsys):
    path, d = csv_record
    out = tmp_path / "model.npz"
    code, _, err = _run(capsys, "identify", path, "--order", 4, "--decimate", 20,
                        "--block-rows", 40, "--out", out)
    assert code == 0, err
    api = wb.identify_decimated(d.u, d.y_acc, 1e-3, 4, factor=20, block_rows=40)
    model, _, meta = files.load_model(out)
    # Same samples to 17 digits, same arithmetic: equal to round-off.
    assert_same_model(model, api, atol=1e-10)


def test_identify_hold_and_decimate_exclude_each_other(tmp_path, csv_record, capsys):
    path, _ = csv_record
    code, _, err = _run(capsys, "identify", path, "--hold", 10, "--decimate", 20,
                        "--out", tmp_path / "m.npz")
    assert code == cli.EXIT_INPUT
    assert "exclude each other" in err and "Traceback" not in err


CHAIN_TOML = """[plant]
M = [[1.0, 0, 0], [0, 2.0, 0], [0, 0, 1.5]]
K = [[4.0, -1, 0], [-1, 2.5, -1.5], [0, -1.5, 1.5]]
C = [[0.2, -0.05, 0], [-0.05, 0.125, -0.075], [0, -0.075, 0.075]]
F = [[1.0, 0], [0, 0], [0, 1.0]]
ts = 0.002
"""


@pytest.mark.parametrize("plant_spec, order, commands", [
    ("paper", 4, []),
    ("chain.toml", 6, ["--command", "0.5:0.25", "--command", "0:0", "--command", "1:0.125"]),
])
def test_round_trip_record_identify_design_certify_simulate(tmp_path, capsys, plant_spec, order,
                                                            commands):
    # The README's round trip on the paper's plant and on a 3-mass chain with two forces and
    # three accelerometers, with the true plant passed to certify and simulate.
    (tmp_path / "chain.toml").write_text(CHAIN_TOML)
    spec = plant_spec if plant_spec == "paper" else str(tmp_path / plant_spec)
    rec, model_f, design_f = tmp_path / "rec.csv", tmp_path / "m.npz", tmp_path / "d.npz"
    traj = tmp_path / "traj.csv"
    assert _run(capsys, "record", spec, "--duration", 20, "--out", rec)[0] == 0
    code, out, err = _run(capsys, "identify", rec, "--order", order, "--compliance",
                          "continuous", "--out", model_f)
    assert code == 0, err
    code, out, err = _run(capsys, "design", model_f, "--out", design_f)
    assert code == 0, err
    assert "continuous compliance" in out  # identify's choice is kept, not replaced by zoh
    code, out, err = _run(capsys, "certify", design_f, "--plant", spec)
    assert code == 0, out + err
    assert "certified=True" in out and "loop with the true plant" in out
    # Without the SDP the Stein H2 alone must agree with the 40-digit doubling to 1e-6: the
    # chain design's loop (a pole at 1 − 2.5e-9) was refused while the Stein equation was
    # refined on a double-precision residual (2.8e-6 off; below 2e-10 now).
    code, out, err = _run(capsys, "certify", design_f, "--no-sdp")
    assert code == 0, out + err
    assert "Lyapunov equation agree(s) with the 40-digit doubling" in out
    code, out, err = _run(capsys, "simulate", design_f, "--plant", spec, "--out", traj,
                          *commands)
    assert code == 0, err
    header = traj.read_text().splitlines()[0].split(",")
    plant = cli.read_plant(spec)
    p, m = plant.n_outputs, plant.n_inputs
    names = [f"{k}{i + 1}" for k in ("r", "y_pos", "y_acc") for i in range(p)]
    assert header == ["t"] + names + [f"u{i + 1}" for i in range(m)]
    data = np.loadtxt(traj, delimiter=",", skiprows=1)
    assert data.shape == (round(40.0 / plant.ts), 1 + 3 * p + m)  # default 40 s
    assert np.all(np.isfinite(data))
    # The simulated bias is the default one, on the raw accelerometers at t = 0.
    assert_allclose(data[0, 1 + 2 * p:1 + 3 * p], np.resize([5.0, 3.0], p))


def test_simulate_needs_the_true_plant(tmp_path, capsys, paper_design, model, compliance):
    design_f = files.save_design(tmp_path / "d.npz", paper_design, model, compliance)
    with pytest.raises(SystemExit) as info:
        cli.main(["simulate", str(design_f)])
    assert info.value.code == 2 and "--plant" in capsys.readouterr().err
    (tmp_path / "chain.toml").write_text(CHAIN_TOML)
    code, _, err = _run(capsys, "simulate", design_f, "--plant", tmp_path / "chain.toml")
    assert code == cli.EXIT_INPUT and "the design is for 2 force(s) and 2 accelerometer" in err


@pytest.mark.parametrize("text, match", [
    ('[desgin]\nE_u = 1e-6\n', "unknown table"),
    ('E_u = 1e-6\n', "unknown table"),
    ('[design]\nE_u = "small"\n', "should be a number"),
    ('[design]\ncompliance = "exact"\n', "compliance should be one of"),
    ('[design]\nmethod = "hinf"\n', "method should be one of"),
    ('[design]\nmethod = "lmi"\ntau_max = -3\n', "tau_max should be a finite number > 0"),
    ('[design]\nbias_pole = 1.0\n', "bias_pole should be a finite number in"),
    ('[design]\nhinf = 2.0\n', "\\[design.hinf\\]: hinf should be a dict with a 'bound'"),
    ('[design.hinf]\noutputs = ["z_pos"]\n', "hinf should be a dict with a 'bound'"),
    ('[design.hinf]\nbound = 2.0\nchannel = "z"\n', "got \\{'bound': 2.0, 'channel': 'z'\\}"),
    ('[design.hinf]\nbound = -1.0\n', "hinf\\['bound'\\] should be finite and > 0"),
    ('[design.hinf]\nbound = true\n', "hinf\\['bound'\\] should be a real number"),
    ('[design.hinf]\nbound = 1.0\ninputs = "w_d"\n', "hinf\\['inputs'\\] should be a non-empty"),
    ('[design.hinf]\nbound = 1.0\noutputs = []\n', "hinf\\['outputs'\\] should be a non-empty"),
])
def test_design_config_is_read_strictly(tmp_path, text, match):
    path = tmp_path / "design.toml"
    path.write_text(text)
    with pytest.raises(wb.InputError, match=match):
        cli.read_config(path)


@pytest.mark.parametrize("text, match", [
    ("[plant]\nM = [[1.0]]\nC = [[0.1]]\nK = [[1.0]]\nF = [[1.0]]\n", "missing \\['ts'\\]"),
    ("[plant]\nM = [[1.0]]\nC = [[0.1]]\nK = [[1.0]]\nF = [[1.0]]\nts = 0.01\nq = 1\n",
     "unknown \\['q'\\]"),
    ("[plant]\nM = [[1.0]]\nC = [[0.1]]\nK = [[1.0, 2.0]]\nF = [[1.0]]\nts = 0.01\n",
     "Incompatible dimensions of K"),
    ("[plant]\nM = [[1.0]]\nC = [[0.0]]\nK = [[1.0]]\nF = [[1.0]]\nts = 0.01\n",
     "asymptotically stable"),
])
def test_plant_file_is_read_strictly(tmp_path, text, match):
    path = tmp_path / "plant.toml"
    path.write_text(text)
    with pytest.raises(wb.WorkbenchError, match=match):
        cli.read_plant(path)


def test_help_lists_defaults_exit_codes_and_keys(capsys):
    with pytest.raises(SystemExit):
        cli.main(["identify", "--help"])
    out = capsys.readouterr().out
    assert "(default: 4)" in out and "(default: 20)" in out and "(default: zoh)" in out
    assert "exit codes:" in out and "u1, u2" in out and "E_u = 1e-06" in out
    assert "certified = both Riccati solutions" in out
    with pytest.raises(SystemExit):
        cli.main(["--version"])
    assert capsys.readouterr().out.strip() == f"workbench {wb.__version__}"


@pytest.mark.parametrize("argv", [
    ["identify", "x.csv", "--hold", "-5"], ["identify", "x.csv", "--decimate", "0"],
    ["identify", "x.csv", "--order", "0"], ["record", "paper", "--duration", "nan"],
    ["simulate", "d.npz", "--plant", "paper", "--command", "1"],
])
def test_option_ranges_are_checked(capsys, argv):
    with pytest.raises(SystemExit) as info:
        cli.main(argv)
    assert info.value.code == 2 and "error: argument" in capsys.readouterr().err


ONE_MASS_TOML = """[plant]
M = [[2.0]]
C = [[0.2]]
K = [[3.0]]
F = [[1.0]]
ts = 0.001
"""


def test_lmi_design_from_the_command_line(tmp_path, capsys):
    # record → identify → design (method = "lmi") → certify → simulate, on a one-mass plant.
    (tmp_path / "one.toml").write_text(ONE_MASS_TOML)
    (tmp_path / "lmi.toml").write_text('[design]\nmethod = "lmi"\ntau_max = 5.0\n'
                                       'E_u = 1e-2\neps = 1e-2\nforce_noise = 1.0\n')
    spec = str(tmp_path / "one.toml")
    rec, model_f, design_f = tmp_path / "rec.csv", tmp_path / "m.npz", tmp_path / "d.npz"
    assert _run(capsys, "record", spec, "--duration", 20, "--out", rec)[0] == 0
    code, _, err = _run(capsys, "identify", rec, "--order", 2, "--out", model_f)
    assert code == 0, err
    code, out, err = _run(capsys, "design", model_f, "--config", tmp_path / "lmi.toml",
                          "--out", design_f)
    assert code == 0, err
    assert "LMI design" in out and "region" in out
    free_out = out
    design, *_ = files.load_design(design_f)
    assert isinstance(design, wb.LMIDesign) and design.in_region
    code, out, err = _run(capsys, "certify", design_f, "--plant", spec)
    assert code == 0, out + err
    assert "region: certified" in out and "h2_bound: certified" in out
    code, _, err = _run(capsys, "simulate", design_f, "--plant", spec, "--out",
                        tmp_path / "traj.csv")
    assert code == 0, err
    # tau_max belongs to the LMI method
    (tmp_path / "bad.toml").write_text('[design]\ntau_max = 5.0\n')
    code, _, err = _run(capsys, "design", model_f, "--config", tmp_path / "bad.toml", "--out",
                        tmp_path / "d2.npz")
    assert code == cli.EXIT_INPUT and 'needs method = "lmi"' in err
    # an H∞ bound on the force disturbance → position channel, 0.8 of this design's own norm
    from workbench.hinf import hinf_norm
    from workbench.stability import design_closed_loop

    loop = design_closed_loop(design)
    free = hinf_norm(np.asarray(loop.A), np.asarray(loop.B)[:, -1:], np.asarray(loop.C)[:1],
                     np.zeros((1, 1)), 1e-3)
    # without a bound, design says the force → position norm (to choose a bound from)
    assert f"H∞ of w_d → z_pos {free:.6g} (no bound asked)" in free_out
    (tmp_path / "hinf.toml").write_text((tmp_path / "lmi.toml").read_text() + "[design.hinf]\n"
                                        f'bound = {0.8 * free!r}\noutputs = ["z_pos"]\n'
                                        'inputs = ["w_d"]\n')
    hinf_f = tmp_path / "d_hinf.npz"
    code, out, err = _run(capsys, "design", model_f, "--config", tmp_path / "hinf.toml",
                          "--out", hinf_f, "--json")
    assert code == 0, err
    reply = json.loads(out)
    assert reply["hinf_bound"] == 0.8 * free and reply["hinf"] <= 0.8 * free * (1 + 1e-6)
    assert reply["hinf_w_d_to_z_pos"] is None  # (a bound was asked: its value is "hinf")
    assert design.channel_hinf(["z_pos"], ["w_d"]) == pytest.approx(free, rel=1e-12)
    assert reply["config"]["hinf"] == {"bound": 0.8 * free, "outputs": ["z_pos"],
                                       "inputs": ["w_d"]}
    code, out, err = _run(capsys, "certify", hinf_f, "--plant", spec)
    assert code == 0 and "hinf_bound: certified" in out and "bounded-real LMI holds" in out, out
    code, out, err = _run(capsys, "certify", hinf_f, "--plant", spec, "--no-sdp")
    assert code == 0 and "not checked: hinf_bound" in out, out
    # the H∞ table belongs to the LMI method too
    (tmp_path / "bad2.toml").write_text('[design.hinf]\nbound = 1.0\n')
    code, _, err = _run(capsys, "design", model_f, "--config", tmp_path / "bad2.toml", "--out",
                        tmp_path / "d3.npz")
    assert code == cli.EXIT_INPUT and '[design.hinf] needs method = "lmi"' in err
    # a channel label the standard problem does not have is named
    (tmp_path / "bad3.toml").write_text((tmp_path / "lmi.toml").read_text()
                                        + '[design.hinf]\nbound = 1.0\noutputs = ["z_vel"]\n')
    code, _, err = _run(capsys, "design", model_f, "--config", tmp_path / "bad3.toml", "--out",
                        tmp_path / "d4.npz")
    assert code == cli.EXIT_INPUT and "'z_vel' is not one of" in err, err
