"""Shared fixtures: the default plant and one noise-free identification, computed once."""

import dataclasses
import functools
import json
import os
import time
from pathlib import Path

import matplotlib
import numpy as np
import pytest

matplotlib.use("Agg")

import workbench as wb  # noqa: E402
from workbench._results import Result  # noqa: E402

_APPROX = pytest.approx


def _approx_with_teeth(expected, rel=None, abs=None, nan_ok=False):  # noqa: A002 - pytest's names
    """pytest.approx, refusing a comparison its default absolute tolerance (1e-12) would decide
    loosely: with ``rel`` given and no ``abs``, a non-zero expected value so small that ±1e-12 is
    more than max(rel, 1 %) of it (below 1e-10) passes whatever is of its size (a test that
    cannot fail). Such a test must say ``abs=0`` (or the absolute tolerance it means)."""
    if rel is not None and abs is None:
        try:
            vals = np.abs(np.asarray(expected, dtype=float)).ravel()
        except (TypeError, ValueError):
            vals = np.zeros(0)
        small = vals[(vals > 0) & np.isfinite(vals)]
        if small.size and float(small.min()) * max(rel, 1e-2) < 1e-12:
            raise AssertionError(
                f"pytest.approx(..., rel={rel}) of a value {small.min():.3g}: the default "
                "abs=1e-12 decides this comparison; pass abs=0 (or the absolute tolerance "
                "meant)")
    return _APPROX(expected, rel=rel, abs=abs, nan_ok=nan_ok)


pytest.approx = _approx_with_teeth

#: Every result the suite builds is checked for its durations (below): none can be negative or
#: longer than this process has run. Fields ending in ``_s`` that are not durations of work:
NOT_DURATIONS = frozenset({"time_constant_s", "steady_window_s", "settle_s"})
_PROCESS_START = time.perf_counter()  # conftest is imported before any test runs
_unchecked_post_init = Result.__post_init__


def _durations_checked(self):
    """Result.__post_init__, then every duration field (a solve, wall or elapsed time, in s)
    is checked: NaN (not run) or 0 <= t <= the time since this test process started. A wrong
    clock expression (``perf_counter() + start``, a sign, a dropped subtraction) gives a value
    of the machine's uptime or a negative one, which no test asserting on the result would see."""
    _unchecked_post_init(self)
    limit = time.perf_counter() - _PROCESS_START + 1e-3
    for f in dataclasses.fields(self):
        if not f.name.endswith("_s") or f.name in NOT_DURATIONS:
            continue
        values = getattr(self, f.name)
        for t in values if isinstance(values, list) else [values]:
            if not (np.isnan(t) or 0.0 <= t <= limit):
                raise AssertionError(f"{type(self).__name__}.{f.name} = {t!r} s is not a "
                                     f"duration of this process (0 to {limit:.3g} s)")


Result.__post_init__ = _durations_checked

#: The identification record of the paper study (studies/paper_two_mass.py, Scenario defaults).
ID_DURATION_S = 20.0
ID_SEED = 1


@pytest.fixture(scope="session")
def plant():
    return wb.two_mass_plant()


@pytest.fixture(scope="session")
def id_data(plant):
    return wb.simulate_experiment(plant, duration=ID_DURATION_S, seed=ID_SEED)


@pytest.fixture(scope="session")
def model(plant, id_data):
    return wb.identify_inertance(id_data.u, id_data.y_acc, plant.ts, 4, block_rows=20)


@pytest.fixture(scope="session")
def compliance(model):
    return wb.compliance_from_inertance(model, method="zoh")


@pytest.fixture(scope="session")
def paper_design(model, compliance):
    """The paper study's design: identified model, consistent variant, E_u = 1e-6."""
    return wb.design_lqg(model, compliance, E_u=1e-6, eps=1e-3)


@pytest.fixture(scope="session")
def paper_loop(plant, paper_design):
    return wb.close_loop(plant, paper_design)


#: Test files that take longest (measured with --durations), scheduled first: `make test` runs
#: pytest-xdist with --dist loadfile, which hands out files in collection order, so a long
#: file collected last would run alone at the end.
SLOW_FIRST = ("test_lmi_synthesis.py", "test_study_feedback_design.py", "test_cli.py",
              "test_hostile_inputs.py", "test_study_paper.py", "test_real_records.py",
              "test_study_monte_carlo.py", "test_any_plant.py", "test_stability.py",
              "test_study_implementation.py", "test_readme_examples.py", "test_tutorial.py",
              "test_multirate_pem.py")


def pytest_collection_modifyitems(config, items):
    if os.environ.get("MUTANT_UNDER_TEST"):
        # `make mutation` (mutmut) runs each mutant with -x: the fastest tests first kill it
        # soonest. mutmut's own stats file has every test's duration.
        items.sort(key=lambda item: _mutmut_durations().get(item.nodeid, 0.0))
        return
    rank = {name: i for i, name in enumerate(SLOW_FIRST)}
    items.sort(key=lambda item: rank.get(item.path.name, len(rank)))  # stable: order kept


@functools.cache
def _mutmut_durations():
    try:
        stats = Path(__file__).resolve().parent.parent / "mutmut-stats.json"  # in mutants/
        return json.loads(stats.read_text())["duration_by_test"]
    except (OSError, ValueError, KeyError):
        return {}
