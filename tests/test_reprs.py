"""What the result objects print, word for word, on objects with fixed fields (so timings do
not vary): a repr is what a user reads in a session, and a garbled one is a defect."""

from dataclasses import replace

import numpy as np

import workbench as wb
from workbench.certificates import DareCertificate, SdpResult
from workbench.riccati import RiccatiSolution
from workbench.stability import LyapunovCertificate


def test_inertance_model_repr(model):
    m = replace(model, v=np.array([5.0, 3.0000004]), fit_percent=np.array([99.5, 98.25]),
                settings={"block_rows": 20, "n_samples": 19961}, elapsed_s=0.0425)
    assert repr(m) == ("InertanceModel(order=4, ts=0.001 s, v_id=[5, 3], fit=[99.5, 98.25] %, "
                       "block_rows=20, N=19961, 42 ms)")


def test_compliance_repr(model):
    c = wb.ComplianceModel(A=np.eye(6), B=np.ones((6, 2)), C_pos=np.ones((2, 6)), ts=0.002,
                           method="zoh", horizon=7, fit_residual=1.25e-5)
    assert repr(c) == ("ComplianceModel(method='zoh', horizon=7, fit_residual=1.250e-05, n=6, "
                       "ts=0.002 s)")
    wide = replace(c, A=np.eye(6), C_pos=np.ones((2, 6)), B=np.ones((6, 3)))
    assert "n=6" in repr(wide)


def test_riccati_solution_repr():
    sol = RiccatiSolution(X=np.eye(3), K=np.zeros((1, 3)), relative_residual=2.5e-15,
                          spectral_radius=0.9995, method="slycot SG02AD (scaled)",
                          refinement_steps=2, name="control", scaling="SLICOT scaling",
                          accuracy_estimate=3e-12)
    assert repr(sol) == ("RiccatiSolution(control: n=3, relative_residual=2.50e-15, "
                         "spectral_radius=0.999500000000, method='slycot SG02AD (scaled)', "
                         "scaling='SLICOT scaling', refinement_steps=2, accuracy_estimate=3.0e-12)")


def _dare_certificate(sdp):
    return DareCertificate(name="control", P=np.eye(2), certified=True, verdict="certified",
                           residual=1e-15,
                           spectral_radius=0.9, min_eig_rel=2e-3, gap=1e-12, relative_gap=3e-14,
                           dual_residual=4e-16, dual_min_eig=0.0, complementarity=0.0,
                           closed_form_time_s=0.0123, sdp=sdp, sdp_difference=5e-10,
                           sdp_min_eig_rel=6e-4, sdp_residual=1e-9)


def test_dare_certificate_repr_with_and_without_sdp():
    head = ("DareCertificate(control: certified\n  residual=1.0e-15, min eig M(P)/|M|=2.0e-03, "
            "gap/tr(P)=3.0e-14, dual residual=4.0e-16, closed form in 12.3 ms")
    assert repr(_dare_certificate(None)) == head + ")"
    sdp = SdpResult(P=np.eye(2), status="optimal", solver="CLARABEL", solve_time_s=0.125,
                    wall_time_s=0.25, iterations=12, formulation="whitened", reduced_states=2)
    assert repr(_dare_certificate(sdp)) == (
        head + "\n  SDP (CLARABEL, whitened): optimal, |P_sdp - P|/|P|=5.0e-10, "
        "min eig M(P_sdp)/|M|=6.0e-04, 0.125 s)")


def test_lyapunov_certificate_repr():
    c = LyapunovCertificate(certified=False, verdict="not certified",
                            n_vertices=16, equation_certified=True, equation_residual=1e-14,
                            margin=-0.0123, min_eig_X=1.5e-3, min_eig_decrease=-2e-9,
                            sdp_status="optimal", sdp_time_s=0.25,
                            spectral_radii=[0.99, 0.999999, 0.5])
    assert repr(c) == ("LyapunovCertificate(not certified; vertices=16, margin t=-0.0123, "
                       "λmin(X)=1.50e-03, λmin(X − AᵀXA)=-2.00e-09, max ρ=0.999999000000, "
                       "SDP optimal in 0.25 s)")


def test_design_certificate_html_is_the_object_rendered(paper_design):
    cert = wb.certify_design(paper_design, sdp=False)
    html = cert._repr_html_()
    assert html.startswith("<") and "DesignCertificate" in html
    assert str(cert.certified) in html
