"""The benchmark's per-tool adapters on a short noise-free record; peers skip when absent."""

import importlib.util

import numpy as np
import pytest

import workbench as wb
from studies import identification_benchmark as ib


@pytest.fixture(scope="module")
def record(plant):
    return wb.simulate_experiment(plant, duration=10.0, seed=5)


@pytest.mark.parametrize("tool, module", [(t, m) for t, _, m in ib.TOOLS])
def test_adapter_returns_a_model(plant, record, tool, module):
    if module is not None and importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (pip install -e '.[bench]')")
    A, B, C, D, v = ib._identify(tool, record.u, record.y_acc, plant.ts, 4, 20, 200)
    assert A.shape == (4, 4) and B.shape == (4, 2) and C.shape == (2, 4) and D.shape == (2, 2)
    assert np.all(np.isfinite(v))
    if tool == "workbench":
        # Noise-free data: exact to round-off (measured 1.6e-11 rad/s on the 20 s record).
        assert wb.pole_error(A, plant.A_ct, plant.ts) < 1e-6
