"""The public names of :mod:`workbench`, imported on first use (lazy_loader reads this file;
type checkers read it as the package's interface)."""

from . import (
    certificates,
    cli,
    closed_loop,
    codegen,
    compliance,
    compliance_check,
    compliance_fit,
    errors,
    experiment,
    files,
    filters,
    fixed_point,
    frequency,
    hinf,
    identification,
    limit_bound,
    limits,
    lmi_synthesis,
    lyapunov,
    multirate,
    noise_model,
    pem,
    plant,
    quality,
    realization,
    records,
    reporting,
    resources,
    riccati,
    robust,
    robust_synthesis,
    simulation,
    stability,
    synthesis,
)
from .certificates import DareCertificate, certify_dare
from .closed_loop import ClosedLoop, SlowMode, close_loop
from .codegen import export_c
from .compliance import (
    ComplianceModel,
    compliance_from_inertance,
    continuous_model,
    double_integrator,
)
from .compliance_check import ComplianceCheck, check_compliance
from .errors import (
    AssumptionError,
    FileFormatError,
    InputError,
    NumericalError,
    ResourceError,
    SolverError,
    TimeLimitError,
    WorkbenchError,
    WorkbenchWarning,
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
    smoothed_reference_filter,
)
from .frequency import frequency_response, magnitude_db
from .hinf import HinfCertificate, certify_hinf, hinf_norm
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
from .limit_bound import BiasDisturbanceBound, bias_disturbance_lower_bound
from .limits import BiasDisturbanceLimit, bias_disturbance_frontier, bias_disturbance_identity
from .lmi_synthesis import LMIDesign, design_lmi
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
from .robust import (
    GridCheck,
    HullSample,
    RobustStabilityCertificate,
    certify_robust_stability,
    grid_stability,
    sample_hull,
)
from .robust_synthesis import RobustDesign, design_multi_model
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

__version__: str

__all__ = [
    "AssumptionError", "BiasDisturbanceBound", "BiasDisturbanceLimit", "ClosedLoop",
    "ComplianceCheck", "ComplianceModel",
    "DEFAULT_EPS", "DEFAULT_E_U", "DareCertificate", "DesignCertificate", "ExperimentData",
    "FileFormatError", "GridCheck", "H2Certificate", "HinfCertificate", "HullSample",
    "InertanceModel", "InputError", "LMIDesign",
    "LQGDesign", "LyapunovCertificate", "NumericalError", "PAPER_BIAS", "PAPER_COMMANDS", "Plant",
    "ResourceError", "RiccatiSolution", "RobustDesign", "RobustStabilityCertificate", "Sinusoid",
    "SlowMode",
    "SolverError", "StandardProblem", "TimeLimitError", "TrackingRun", "VARIANTS",
    "ValidationResult", "WorkbenchError", "WorkbenchWarning", "as_inertance_model",
    "bias_disturbance_frontier", "bias_disturbance_identity", "bias_disturbance_lower_bound",
    "bias_signal", "certificates",
    "certify_dare", "certify_design", "certify_h2", "certify_hinf", "certify_robust_stability",
    "certify_stability", "chain_plant", "check_compliance", "cli", "close_loop", "closed_loop",
    "codegen", "compliance", "compliance_check", "compliance_fit", "compliance_from_inertance",
    "continuous_model", "continuous_poles", "dc_gain", "default_bias", "default_bias_filter",
    "default_commands", "design_lmi", "design_lqg", "design_multi_model",
    "double_integration_estimate",
    "double_integrator", "errors", "experiment", "export_c", "files", "filters", "fixed_point",
    "frequency", "frequency_response", "grid_stability", "hankel_singular_values", "hinf",
    "hinf_norm",
    "identification", "identify_decimated", "identify_inertance", "identify_multirate",
    "identity_filter", "limit_bound", "limits", "lmi_synthesis", "lyapunov", "magnitude_db",
    "markov_parameters",
    "mechanical_plant", "model_matrices", "multirate", "noise_model", "paper_backward_path_filter",
    "paper_reference_filter", "pem", "perturbed_plant", "plant", "plant_polytope", "pole_error",
    "quality", "realization", "records", "refine_pem", "relative_markov_error", "reporting",
    "resample_model", "resources", "riccati", "robust", "robust_synthesis", "sample_hull",
    "simulate_experiment",
    "simulate_tracking",
    "simulation", "smoothed_reference_filter", "solve_dare", "solve_stein", "stability",
    "standard_problem", "suggest_order", "synthesis", "two_mass_plant", "validate_model",
    "__version__",
]
