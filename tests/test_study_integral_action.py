"""Integral action turns the bias into a position offset; G_bp makes its DC gain zero."""

import numpy as np
import pytest

import workbench as wb
from studies import integral_action as ia


@pytest.fixture(scope="module")
def summary():
    return ia.run(ia.Scenario(duration_s=80.0))


def test_integral_action_converts_bias_into_offset(summary):
    d = summary["designs"]
    assert d["integral"]["stable"] and d["G_bp"]["stable"]
    # Integral design: the DC bias gain is far from zero (measured 8.6e-4 m per m/s²) and the
    # measured offset equals its DC prediction (3.84 mm; 5 % allows the transient left in 80 s).
    assert d["integral"]["G_sens_v_dc_max"] > 1e-4
    np.testing.assert_allclose(d["integral"]["offset_from_bias_m"],
                               d["integral"]["predicted_offset_m"], rtol=5e-2)
    # G_bp: zero DC gain to round-off (Proposition 2.1).
    assert d["G_bp"]["G_sens_v_dc_max"] < 1e-10


def test_integral_design_is_built_from_the_estimator_of_the_plain_design(plant):
    plain = wb.design_lqg(plant, G_bp=wb.identity_filter(2, plant.ts), force_noise=1.0,
                          E_u=1e-6, require_gbp_zero_dc=False)
    integ = ia.integral_design(plain, 1e-2)
    assert integ.controller.nstates == plain.controller.nstates + 2
    np.testing.assert_allclose(integ.controller.B[:plain.L.shape[0]], plain.L, rtol=0, atol=0)
