"""Shared fixtures: the default plant and one noise-free identification, computed once."""

import matplotlib
import pytest

matplotlib.use("Agg")

import workbench as wb  # noqa: E402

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
