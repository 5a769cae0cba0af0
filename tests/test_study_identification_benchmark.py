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
    # Decimation by 20 here (the study uses 50 on longer records): 500 slow samples.
    A, B, C, D, v, ts_model = ib._identify(tool, record.u, record.y_acc, plant.ts, 4, 20, 200,
                                           20)
    assert A.shape == (4, 4) and B.shape == (4, 2) and C.shape == (2, 4) and D.shape == (2, 2)
    assert np.all(np.isfinite(v))
    assert ts_model == pytest.approx(plant.ts * (20 if tool == "ctrlsys_dec" else 1))
    if tool == "workbench":
        # Noise-free data: exact to round-off (measured 1.6e-11 rad/s on the 20 s record).
        assert wb.pole_error(A, plant.A_ct, plant.ts) < 1e-6
    if tool == "workbench_dec":
        # Decimation limits noise-free accuracy (measured 3.3e-4 rad/s on 20 s, see
        # test_multirate_pem); it returns the model at the control rate.
        assert wb.pole_error(A, plant.A_ct, plant.ts) < 1e-2
