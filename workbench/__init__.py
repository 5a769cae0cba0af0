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
- :mod:`workbench.closed_loop` — the loop with the true plant, sensitivities (4.2)–(4.8)
- :mod:`workbench.simulation` — tracking runs of Figs. 9–10 and baselines

Sign convention, once: ``u = K x̂`` as in the paper; closed loops are ``A + B K``.
"""

from .certificates import DareCertificate, certify_dare
from .closed_loop import ClosedLoop, SlowMode, close_loop
from .compliance import (
    ComplianceModel,
    compliance_from_inertance,
    continuous_model,
    double_integrator,
)
from .errors import (
    AssumptionError,
    FileFormatError,
    InputError,
    NumericalError,
    ResourceError,
    SolverError,
    TimeLimitError,
    WorkbenchError,
)
from .experiment import (
    PAPER_BIAS,
    ExperimentData,
    bias_signal,
    default_bias,
    simulate_experiment,
)
from .filters import (
    dc_gain,
    default_bias_filter,
    identity_filter,
    paper_backward_path_filter,
    paper_reference_filter,
)
from .frequency import frequency_response, magnitude_db
from .identification import (
    InertanceModel,
    as_inertance_model,
    continuous_poles,
    hankel_singular_values,
    identify_inertance,
    markov_parameters,
    pole_error,
    relative_markov_error,
)
from .lyapunov import solve_stein
from .multirate import (
    ValidationResult,
    identify_decimated,
    identify_multirate,
    resample_model,
    suggest_order,
    validate_model,
)
from .pem import refine_pem
from .plant import Plant, chain_plant, mechanical_plant, perturbed_plant, two_mass_plant
from .riccati import RiccatiSolution, solve_dare
from .simulation import (
    PAPER_COMMANDS,
    Sinusoid,
    TrackingRun,
    default_commands,
    double_integration_estimate,
    simulate_tracking,
)
from .stability import (
    DesignCertificate,
    H2Certificate,
    LyapunovCertificate,
    certify_design,
    certify_h2,
    certify_stability,
    plant_polytope,
)
from .standard_problem import VARIANTS, StandardProblem, standard_problem
from .synthesis import DEFAULT_E_U, DEFAULT_EPS, LQGDesign, design_lqg, model_matrices

__version__ = "0.1.0"

__all__ = [
    "AssumptionError", "ClosedLoop", "ComplianceModel", "DEFAULT_EPS", "DEFAULT_E_U",
    "DareCertificate", "DesignCertificate", "ExperimentData", "FileFormatError", "H2Certificate",
    "InertanceModel", "InputError", "LQGDesign", "LyapunovCertificate", "NumericalError",
    "PAPER_BIAS", "PAPER_COMMANDS", "Plant", "ResourceError", "RiccatiSolution", "Sinusoid",
    "SlowMode", "SolverError", "StandardProblem", "TimeLimitError", "TrackingRun", "VARIANTS",
    "ValidationResult", "WorkbenchError", "as_inertance_model", "bias_signal", "certify_dare",
    "certify_design", "certify_h2", "certify_stability", "chain_plant", "close_loop",
    "compliance_from_inertance", "continuous_model", "continuous_poles", "dc_gain",
    "default_bias", "default_bias_filter", "default_commands", "design_lqg",
    "double_integration_estimate", "double_integrator", "frequency_response",
    "hankel_singular_values", "identify_decimated", "identify_inertance", "identify_multirate",
    "identity_filter", "magnitude_db", "markov_parameters", "mechanical_plant",
    "model_matrices", "paper_backward_path_filter", "paper_reference_filter",
    "perturbed_plant", "plant_polytope", "pole_error", "refine_pem", "relative_markov_error",
    "resample_model", "simulate_experiment", "simulate_tracking", "solve_dare", "solve_stein",
    "standard_problem", "suggest_order", "two_mass_plant", "validate_model",
]
