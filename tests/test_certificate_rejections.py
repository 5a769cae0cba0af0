"""Every check that can turn a DARE certificate into "rejected" is taken by a test: each test
feeds exactly one defect (a wrong SDP answer injected beside a correct P, no SDP answer, a wrong
dual, a non-PSD M(P), a non-stabilizing P, a P off by a small relative error) and asserts the
verdict and its reason.  A certificate whose check were disabled would pass one of these.
"""

import dataclasses

import numpy as np
import pytest

import workbench as wb
from workbench import certificates
from workbench.certificates import certify_dare


@pytest.fixture(scope="module")
def equation():
    rng = np.random.default_rng(11)
    n, m = 5, 2
    A = rng.standard_normal((n, n))
    A *= 1.1 / max(abs(np.linalg.eigvals(A)))  # unstable: the solution must stabilize it
    B = rng.standard_normal((n, m))
    Q, R = np.eye(n), np.eye(m)
    S = np.zeros((n, m))
    P = wb.solve_dare(A, B, Q, R).X
    return A, B, Q, R, S, P


def test_the_correct_solution_is_certified(equation):
    A, B, Q, R, S, P = equation
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert cert.certified, cert.verdict
    assert cert.sdp_difference < 1e-7
    assert abs(cert.sdp_min_eig_rel) < 1e-7  # the SDP's answer is checked independently


def _inject_sdp(monkeypatch, transform):
    real = certificates.sdp_dare

    def wrong(*args, **kwargs):
        res = real(*args, **kwargs)
        return dataclasses.replace(res, P=transform(res.P))

    monkeypatch.setattr(certificates, "sdp_dare", wrong)


def test_a_wrong_sdp_answer_beside_a_correct_P_is_rejected(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    _inject_sdp(monkeypatch, lambda X: X * (1 + 1e-5))
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert not cert.certified
    assert "the SDP's P differs from P by 1.00e-05" in cert.verdict
    assert cert.verdict.count(";") == 0  # that is the only reason


def test_an_sdp_answer_outside_the_lmi_is_seen_by_the_independent_check(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    _inject_sdp(monkeypatch, lambda X: X + 1e-3 * np.eye(X.shape[0]))
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert not cert.certified
    assert cert.sdp_min_eig_rel < -1e-6  # M(P_sdp) has a negative eigenvalue
    assert cert.sdp_residual > 1e-6


def test_no_sdp_answer_is_rejected(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    real = certificates.sdp_dare
    monkeypatch.setattr(certificates, "sdp_dare", lambda *a, **k: dataclasses.replace(
        real(*a, **k), P=None, status="infeasible"))
    cert = certify_dare(A, B, Q, R, S, P=P)
    assert not cert.certified and "the SDP returned no solution (infeasible)" in cert.verdict


def test_a_wrong_dual_is_rejected(equation, monkeypatch):
    A, B, Q, R, S, P = equation
    real = certificates.solve_stein
    monkeypatch.setattr(certificates, "solve_stein", lambda Acl, Qs: 1.01 * real(Acl, Qs))
    cert = certify_dare(A, B, Q, R, S, P=P, sdp=False)
    assert not cert.certified
    assert "the dual certificate is not accurate" in cert.verdict
    assert cert.dual_residual > 1e-4


def test_a_P_below_the_solution_violates_the_lmi(equation):
    A, B, Q, R, S, P = equation
    cert = certify_dare(A, B, Q, R, S, P=P * (1 + 1e-3), sdp=False)
    assert not cert.certified
    assert "M(P) is not positive semidefinite" in cert.verdict


def test_a_non_stabilizing_P_has_no_dual(equation):
    A, B, Q, R, S, _ = equation
    cert = certify_dare(A, B, Q, R, S, P=np.zeros_like(A), sdp=False)
    assert not cert.certified
    assert "P is not stabilizing" in cert.verdict
    assert cert.spectral_radius >= 1


def test_a_slightly_wrong_P_fails_the_duality_gap(equation):
    """1e-6 below the solution keeps M(P) feasible to the tolerance but not the gap."""
    A, B, Q, R, S, P = equation
    cert = certify_dare(A, B, Q, R, S, P=P * (1 - 1e-6), sdp=False)
    assert not cert.certified
    assert "duality gap" in cert.verdict
    assert cert.relative_gap > certificates.TOLERANCES["gap"]
