"""Defaults and choices the command line shows before it imports any numerical module.

They belong to :mod:`workbench.standard_problem` and :mod:`workbench.compliance`, which
re-export them; they live here so that ``workbench --help`` does not import python-control.
"""

#: Default control weighting E_u of (2.11): the paper report's value, used by ``design_lqg`` and
#: the command line alike.
DEFAULT_E_U = 1e-6
#: Default ε of (2.18).
DEFAULT_EPS = 1e-3
#: The standard-problem variants: (2.14)–(2.18) made consistent, as printed, printed ε.
VARIANTS = ("consistent", "as-printed", "printed-eps")
#: Compliance methods of :func:`workbench.compliance_from_inertance`.
COMPLIANCE_METHODS = ("zoh", "printed", "continuous", "casadi")
#: ``workbench identify``'s order when none is given (it warns when the singular values
#: suggest another).
DEFAULT_ORDER = 4
#: Largest in-band relative compliance error :func:`workbench.design_lqg` accepts by default.
DEFAULT_COMPLIANCE_TOL = 0.1

#: Controller realizations of workbench.realization (and ``workbench export-c --form``).
FORMS = ("as-designed", "balanced", "modal", "delta", "delta-compensated", "observer",
         "observer-delta")
