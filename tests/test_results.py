"""Result objects: read-only arrays, equality by value; files written with the user's umask."""

import os
import stat
from dataclasses import replace

import numpy as np
import pytest

import workbench as wb
from workbench import files
from workbench.pem import refine_pem
from workbench.reporting import write_text


def test_result_arrays_are_read_only(plant, model, paper_design):
    with pytest.raises(ValueError, match="read-only"):
        plant.A[0, 0] = 5.0
    with pytest.raises(ValueError, match="read-only"):
        model.v[0] = 0.0
    with pytest.raises(ValueError, match="read-only"):
        paper_design.K[0, 0] = 0.0


def test_results_copy_the_callers_arrays():
    M = np.eye(2)
    plant = wb.mechanical_plant(M, 0.1 * np.eye(2), np.eye(2), np.eye(2), 0.01)
    K = plant.A.copy()
    model = wb.InertanceModel(A=K, B=plant.B, C_acc=plant.C_acc, D_acc=plant.D_acc,
                              v=np.zeros(2), x0=np.zeros(4), ts=0.01, singular_values=np.ones(4))
    K[0, 0] = 99.0  # the caller's array stays writable and the model does not see the change
    assert model.A[0, 0] == plant.A[0, 0]


def test_equality_by_value(plant):
    same = wb.two_mass_plant()
    other = wb.two_mass_plant(m1=1.5)
    assert plant == same and not (plant != same)
    assert plant != other
    assert plant != "a plant"
    with pytest.raises(TypeError, match="unhashable"):
        hash(plant)


def test_a_result_with_nan_fields_equals_itself():
    cert = wb.certify_stability(np.diag([1.01, 0.5]))  # rejected: margin and checks are NaN
    assert np.isnan(cert.margin)
    assert cert == cert and cert == wb.certify_stability(np.diag([1.01, 0.5]))


def test_equality_sees_every_array(model):
    v = np.array(model.v)
    v[1] += 1e-12
    assert replace(model, v=v) != model
    assert replace(model) == model


@pytest.mark.parametrize("umask, expected", [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_written_files_follow_the_umask(tmp_path, model, compliance, umask, expected):
    old = os.umask(umask)
    try:
        path = files.save_model(tmp_path / "model.npz", model, compliance)
        text = write_text(tmp_path / "note.txt", "x")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == expected
    assert stat.S_IMODE(text.stat().st_mode) == expected


def test_rewriting_keeps_an_existing_files_mode(tmp_path):
    path = tmp_path / "report.md"
    path.write_text("old")
    path.chmod(0o640)
    write_text(path, "new")
    assert path.read_text() == "new"
    assert stat.S_IMODE(path.stat().st_mode) == 0o640


def test_design_defaults_agree_with_the_command_line(model, compliance):
    from workbench.cli import DESIGN_DEFAULTS

    design = wb.design_lqg(model, compliance)
    assert design.settings["E_u"] == DESIGN_DEFAULTS["E_u"] == 1e-6
    assert design.settings["eps"] == DESIGN_DEFAULTS["eps"] == 1e-3


def test_refine_pem_reports_the_refined_fit():
    # A record with 2 % sensor noise, identified from too few block rows, then refined: the
    # stored fit, residual and time must be those of the refined model, recomputed here.
    plant = wb.two_mass_plant(ts=0.05)
    data = wb.simulate_experiment(plant, duration=150.0, seed=4, noise_std=0.02)
    start = wb.identify_inertance(data.u, data.y_acc, plant.ts, 4, block_rows=10)
    refined = refine_pem(start, data.u, data.y_acc, max_iter=30)
    fit = wb.validate_model(refined, data.u, data.y_acc).fit_percent
    # validate_model re-fits x0 and v by least squares for the refined (A, B, C, D), so its fit
    # bounds the stored one from above; measured 2.2e-3 / 5.6e-4 points apart. The subspace
    # estimate's fit (97.97 / 97.97 %) is 3e-2 points below: a stale value would fail.
    assert np.all(refined.fit_percent <= fit + 1e-9)
    assert np.all(fit - refined.fit_percent < 1e-2)
    assert np.all(refined.residual_rms <= start.residual_rms * (1 + 1e-9))
    np.testing.assert_allclose(refined.settings["pem"]["fit_percent_before"], start.fit_percent)
    assert refined.elapsed_s > start.elapsed_s
