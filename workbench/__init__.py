"""Bias-rejecting position control from acceleration-based identification.

A reference implementation of Chandrasekar & Bernstein, "Position Control Using
Acceleration-Based Identification and Feedback With Unknown Measurement Bias", J. Dyn. Sys.,
Meas., Control 130(1), 014501, 2008, doi:10.1115/1.2807180.

The pipeline, one module per stage (equation numbers are the paper's):

- :mod:`workbench.plant` — the true plant (5.1)–(5.13)
- :mod:`workbench.experiment` — seeded identification experiments
- :mod:`workbench.identification` — inertance and bias by subspace identification (3.1)–(3.6)
- :mod:`workbench.multirate` — identification at the hold rate, order selection, validation
- :mod:`workbench.pem` — prediction-error refinement with CasADi + IPOPT
- :mod:`workbench.compliance` — compliance from the inertance (3.11)–(3.24), exact and CasADi fits
- :mod:`workbench.filters` — W_r (5.14), W_b, G_bp (5.15)
- :mod:`workbench.standard_problem` — the augmented plant (2.14)–(2.18)
- :mod:`workbench.riccati` — the DARE path with diagnostics
- :mod:`workbench.synthesis` — the LQG controller (4.1)
- :mod:`workbench.certificates` — DARE certificates: dual closed form and primal SDP
- :mod:`workbench.stability` — design certificates: stability, H2, quadratic stability
- :mod:`workbench.hinf` — H∞ norm and its bounded-real LMI certificate
- :mod:`workbench.closed_loop` — the loop with the true plant, sensitivities (4.2)–(4.8)
- :mod:`workbench.simulation` — tracking runs of Figs. 9–10 and baselines
- :mod:`workbench.limits` — the bias–disturbance trade-off of every linear controller
- :mod:`workbench.limit_bound` — proved lower bounds of that trade-off (what no controller does)

Sign convention, once: ``u = K x̂`` as in the paper; closed loops are ``A + B K``.
"""

import lazy_loader as _lazy

# The submodules are imported when a name is first used (the list is in __init__.pyi), so
# ``import workbench`` and the command line start in a fraction of a second instead of the
# ~3 s that python-control, cvxpy and CasADi take to import.
__getattr__, __dir__, __all__ = _lazy.attach_stub(__name__, __file__)

__version__ = "0.1.0"
