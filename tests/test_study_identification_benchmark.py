"""The benchmark's per-tool adapters on a short noise-free record; peers skip when absent."""

import importlib.util

import control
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
    # Accuracy per tool on this 10 s noise-free record, each bound about 10x above the value
    # measured (values in ADAPTER_BOUNDS' comments).
    pole_bound, markov_bound = ADAPTER_BOUNDS[tool]
    sys = control.ss(A, B, C, D, ts_model)
    if pole_bound is not None:
        assert wb.pole_error(A, plant.A_ct, ts_model) < pole_bound
    if markov_bound is not None:
        assert wb.relative_markov_error(sys, plant.inertance, 200) < markov_bound


#: (pole error bound in rad/s, bound on the relative error of the first 200 Markov parameters).
#: SIPPY and ERA are expected to be poor on poles: the modes decay over ~50 s (|λ| = 0.99998)
#: and ERA sees 200 Markov parameters (0.2 s) of it: it matches those (measured 6.3e-3) but its
#: realization has an eigenvalue at 1.0073 (pole error 505 rad/s); SIPPY's N4SID returns a
#: spurious pole at z = 0.054 (pole error 4.3e3 rad/s) while matching the first 200 Markov
#: parameters to 5.6e-4. Their pole errors are the benchmark's finding, not a bound.
ADAPTER_BOUNDS = {
    "workbench": (1e-9, 1e-10),       # measured 8.6e-12 rad/s, 1.2e-13: exact to round-off
    "workbench_dec": (1e-2, 2e-4),    # 9.1e-4 rad/s, 2.1e-5: decimation limits it
    "nfoursid": (5e-2, 2e-5),         # 5.3e-3 rad/s, 2.3e-6
    "sippy": (None, 5e-3),            # (see above), 5.6e-4
    "ctrlsys": (5e-2, 4e-3),          # 5.4e-3 rad/s, 3.8e-4
    "ctrlsys_dec": (1e-1, None),      # 1.1e-2 rad/s, at 20 ms: Markov parameters not comparable
    "era": (None, 5e-2),              # (see above), 6.3e-3
}
