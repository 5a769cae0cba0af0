"""The mass-chain pipeline on the smallest chain (the full study, N up to 10, takes minutes)."""

from studies import mass_chain


def test_chain_of_two_runs_the_whole_pipeline():
    row = mass_chain._one(mass_chain.Scenario(), 2)
    # Noise-free identification is exact to round-off (measured 1.7e-11 rad/s).
    assert row["pole_error_rad_s"] < 1e-8
    assert row["control_certified"] and row["estimator_certified"]
    assert row["stability_equation_certified"] and row["closed_loop_rho"] < 1
    assert row["G_sens_v_dc"] <= 1e-10
    assert row["worse_steady_rms"] <= 0.03
    assert set(row["times_s"]) == set(mass_chain.STAGES)


def test_chain_plant_shape():
    p = mass_chain.chain_plant(5)
    assert p.A.shape == (10, 10) and p.B.shape == (10, 5) and p.C_acc.shape == (5, 10)
