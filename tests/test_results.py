"""Result objects: read-only arrays, equality by value; files written with the user's umask."""

import os
import pickle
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


# -- declared field types (workbench._results.check_fields) ------------------------------------

def _result_classes():
    import dataclasses
    import importlib
    import pkgutil

    from workbench._results import Result
    out = []
    for info in pkgutil.iter_modules(wb.__path__):
        mod = importlib.import_module(f"workbench.{info.name}")
        out += [v for v in vars(mod).values() if isinstance(v, type) and issubclass(v, Result)
                and dataclasses.is_dataclass(v) and v.__module__ == mod.__name__]
    return out


@pytest.mark.parametrize("cls", _result_classes(), ids=lambda c: c.__name__)
def test_every_declared_field_type_is_one_the_check_resolves(cls):
    """A name the check cannot resolve is skipped silently, so none may be left: every field's
    declared type is a scalar kind, an array, a StateSpace or a class of the package."""
    import sys

    from workbench._results import _SCALARS, _declared
    module = sys.modules[cls.__module__]
    for name, (kinds, _optional) in _declared(cls).items():
        for kind in kinds:
            assert (kind in _SCALARS or kind == "control.StateSpace"
                    or isinstance(getattr(module, kind, None), type)), (cls.__name__, name, kind)


def test_a_field_of_the_wrong_type_is_refused_where_the_result_is_built(model):
    fields = dict(A=model.A, B=model.B, C_acc=model.C_acc, D_acc=model.D_acc, v=model.v,
                  x0=model.x0, ts=model.ts, singular_values=model.singular_values)
    # numpy scalars and ints are numbers of their kind
    ok = wb.InertanceModel(**{**fields, "ts": np.float32(0.01), "elapsed_s": np.int64(0)})
    assert ok.ts == np.float32(0.01)
    for field, value, declared in [("ts", None, "float"), ("ts", True, "float"),
                                   ("A", model.A.tolist(), "np.ndarray"),
                                   ("elapsed_s", "0.1", "float")]:
        with pytest.raises(TypeError, match=rf"InertanceModel\.{field} should be {declared}; "
                                            rf"got {type(value).__name__}"):
            wb.InertanceModel(**{**fields, field: value})


def test_an_optional_field_takes_none_and_a_package_class_is_checked(paper_design):
    from workbench.robust import GridCheck
    grid = GridCheck(True, 1, 0.5, {"m1": 1.0}, 0.5 + 0j, 0, 0.1, ["m1"], 0.0)
    assert grid.stable
    with pytest.raises(TypeError, match=r"GridCheck\.worst should be dict; got NoneType"):
        GridCheck(True, 1, 0.5, None, 0.5 + 0j, 0, 0.1, ["m1"], 0.0)
    assert replace(paper_design, W_r=None).W_r is None  # declared StateSpace | None
    with pytest.raises(TypeError, match=r"LQGDesign\.problem should be StandardProblem; "
                                        r"got RiccatiSolution"):
        replace(paper_design, problem=paper_design.control_riccati)


# -- the exception classes' messages -----------------------------------------------------------

@pytest.mark.parametrize("build, what", [
    (lambda: wb.InputError(None), "a message"),
    (lambda: wb.NumericalError("   "), "a message"),
    (lambda: wb.FileFormatError(3), "a message"),
    (lambda: wb.AssumptionError(None, "M should be symmetric."), "the name of the assumption"),
    (lambda: wb.AssumptionError("M symmetric", ""), "a message"),
    (lambda: wb.SolverError(None, "infeasible", "no solution."), "the solver's name"),
    (lambda: wb.SolverError("clarabel", None, "no solution."), "the solver's status"),
])
def test_an_error_without_its_text_is_a_bug_caught_where_it_is_built(build, what):
    with pytest.raises(TypeError, match=f"a workbench error needs {what} as a non-empty"):
        build()


def test_an_error_keeps_its_message_and_attributes():
    err = wb.SolverError("clarabel", "infeasible", "the LMIs have no solution.")
    assert (str(err), err.solver, err.status) == ("the LMIs have no solution.", "clarabel",
                                                  "infeasible")
    assert str(wb.AssumptionError("M > 0", "M should be positive definite.")) == \
        "M should be positive definite."
    assert wb.InputError("bad ts", "extra").args == ("bad ts", "extra")


@pytest.mark.parametrize("err", [
    wb.WorkbenchError("base"), wb.InputError("bad ts", "extra"), wb.NumericalError("no root"),
    wb.AssumptionError("G_bp(1) = 0", "G_bp(1) is 0.3."), wb.ResourceError("too large"),
    wb.SolverError("clarabel", "infeasible", "the LMIs have no solution."),
    wb.FileFormatError("not a workbench file"), wb.TimeLimitError("ran out of 5 s"),
], ids=lambda e: type(e).__name__)
def test_an_error_crosses_a_process_boundary_whole(err):
    """A process pool (multiprocessing, concurrent.futures) pickles what a worker raised: the
    error arrives with its class, message and attributes (before, an AssumptionError or a
    SolverError failed to unpickle, and the pool reported a TypeError instead)."""
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and back.args == err.args and str(back) == str(err)
    assert vars(back) == vars(err)


def test_the_suites_duration_check_sees_a_wrong_clock(model):
    """conftest checks every duration field of every result the suite builds (0 to the
    process's own run time): a clock expression gone wrong cannot pass unseen."""
    fields = dict(A=model.A, B=model.B, C_acc=model.C_acc, D_acc=model.D_acc, v=model.v,
                  x0=model.x0, ts=model.ts, singular_values=model.singular_values)
    import time
    for bad in (-1e-3, time.perf_counter() + 1.0):
        with pytest.raises(AssertionError, match=r"InertanceModel\.elapsed_s = .* is not a "
                                                 r"duration of this process"):
            wb.InertanceModel(**fields, elapsed_s=bad)
    assert np.isnan(wb.InertanceModel(**fields, elapsed_s=float("nan")).elapsed_s)
