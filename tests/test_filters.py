import numpy as np
import pytest
from numpy.testing import assert_allclose

import workbench as wb


def test_backward_path_filter_blocks_dc_exactly():
    g = wb.paper_backward_path_filter(2, 1e-3)
    # scipy's canonical form keeps (z - 1) exact: G_bp(1) is 0 to the last bit here.
    assert np.abs(wb.dc_gain(g)).max() == 0.0
    assert_allclose(np.linalg.eigvals(g.A), [0.99, 0.99], rtol=0, atol=1e-15)


def test_reference_filter_is_5_14():
    w = wb.paper_reference_filter(2, 1e-3)
    assert np.abs(wb.dc_gain(w)).max() == 0.0
    assert_allclose(np.sort(np.linalg.eigvals(w.A).real), [0.995, 0.995, 0.9995, 0.9995],
                    rtol=0, atol=1e-12)
    z = np.exp(2j * np.pi * 0.25e-3)
    expected = (z - 1) / ((z - 0.995) * (z - 0.9995))
    H = w.C @ np.linalg.solve(z * np.eye(4) - w.A, w.B) + w.D
    # z is 5e-4 from the pole 0.9995 and the companion form has entries ~2: the solve loses
    # about five digits, so 1e-9 relative.
    assert_allclose(H, expected * np.eye(2), rtol=1e-9, atol=1e-9)


def test_bias_filter_and_identity():
    wb_ = wb.default_bias_filter(2, 1e-3)
    assert_allclose(wb.dc_gain(wb_), 101 * np.eye(2), rtol=1e-12)  # 1 + 0.1 / 0.001
    assert_allclose(wb.dc_gain(wb.identity_filter(3, 1e-3)), np.eye(3), rtol=0, atol=0)


@pytest.mark.parametrize("factory", [wb.paper_backward_path_filter, wb.default_bias_filter])
def test_unstable_filter_pole_rejected(factory):
    with pytest.raises(wb.InputError, match="inside the unit circle"):
        factory(2, 1e-3, pole=1.0)
