"""Model quality up front: what ``workbench identify`` and ``workbench validate`` print.

:func:`identification_summary` gathers, for an identified model on its own record, the order
and why (the Hankel singular values and :func:`~workbench.suggest_order`'s choice), the fit
per output, residual whiteness and input correlation, the compliance check of
:mod:`workbench.compliance_check`, and the warnings a control engineer needs before designing:
an order nobody chose, a poor fit, a force with a nonzero mean (the bias estimate then rests on
the static gain G(1), extrapolated to DC where the input has little power), dynamics lost to
decimation, an untrusted compliance.
"""

from __future__ import annotations

import numpy as np

__all__ = ["identification_summary", "summary_text", "POOR_FIT_PERCENT", "MEAN_FORCE_RATIO"]

#: A simulation fit below this (percent) is called poor.
POOR_FIT_PERCENT = 50.0
#: A force whose absolute mean exceeds this share of its standard deviation is flagged.
MEAN_FORCE_RATIO = 0.1
#: Residual whiteness (share of autocorrelations inside the 99 % band) below this is flagged.
WHITENESS_MIN = 0.9


def identification_summary(model, compliance, u, y_acc, *, order_given: bool = True,
                           W_r=None) -> dict:
    """The quality of an identified model on its identification record.

    Parameters
    ----------
    model : InertanceModel
        The identified model, at the record's rate.
    compliance : ComplianceModel or None
        Its compliance (checked when given).
    u, y_acc : (N, m), (N, p) ndarray
        The identification record.
    order_given : bool, keyword-only
        Whether a person chose the order (False: a default was used).
    W_r : control.StateSpace, optional
        The reference model whose band the compliance is checked in (default (5.14)).

    Returns
    -------
    dict
        ``order``, ``suggested_order``, ``singular_values`` (up to 12), ``fit_percent``,
        ``whiteness``, ``input_correlation``, ``compliance`` (the check's numbers and text,
        or None), ``noise_model`` and ``warnings`` (a list of sentences).
    """
    from .compliance_check import check_compliance
    from .multirate import suggest_order, validate_model

    u, y = np.asarray(u, float), np.asarray(y_acc, float)
    sv = np.asarray(model.singular_values, float)
    warnings: list[str] = []
    suggested = None
    if np.sum(sv > 0) >= 2:
        suggested = suggest_order(sv, max_order=min(sv.size - 1, 30))
    if suggested is not None and suggested != model.order:
        shown = ", ".join(f"{x:.3g}" for x in sv[:max(model.order, suggested) + 2])
        warnings.append(f"order {model.order} {'was given' if order_given else 'is the default'}"
                        f"; the largest gap of the singular values ({shown}) is after "
                        f"{suggested} (suggest_order); compare both with `workbench validate`")
    elif not order_given:
        warnings.append(f"order {model.order} is the default; the singular values agree")
    fit = np.asarray(model.fit_percent, float)
    for j in np.nonzero(fit < POOR_FIT_PERCENT)[0]:
        warnings.append(f"output {j + 1} fits only {fit[j]:.1f} % (poor: below "
                        f"{POOR_FIT_PERCENT:g} %); the model does not explain this channel")
    mean, std = u.mean(axis=0), u.std(axis=0)
    for j in np.nonzero(np.abs(mean) > MEAN_FORCE_RATIO * std)[0]:
        warnings.append(f"force {j + 1} has mean {mean[j]:.3g} ({abs(mean[j]) / std[j]:.2f} of "
                        f"its standard deviation): the bias estimate rests on the static gain "
                        f"G(1), extrapolated to DC where the input has little power")
    dec = model.settings.get("decimation_check")
    if dec and dec.get("beyond_bandwidth"):
        warnings.append(dec["message"])
    val = validate_model(model, u, y)
    for j in np.nonzero(val.whiteness < WHITENESS_MIN)[0]:
        warnings.append(f"the residual of output {j + 1} is not white (whiteness "
                        f"{val.whiteness[j]:.2f} < {WHITENESS_MIN:g}): unmodelled dynamics or "
                        f"coloured noise")
    comp = None
    if compliance is not None:
        check = check_compliance(model, compliance, W_r=W_r)
        comp = {**check.as_dict(), "near_dc_mode": check.near_dc_mode,
                "text": check.describe()}
        if not check.trusted:
            warnings.append(f"the compliance is not trusted for design (in-band error "
                            f"{100 * check.band_error:.3g} % > {100 * check.tol:g} %); design "
                            f"refuses it without --allow-untrusted-compliance")
        if check.near_dc_mode:
            warnings.append("a mode close to DC: position cannot be recovered from "
                            "acceleration at low frequency")
    noise = model.settings.get("noise_model")
    return {"order": model.order, "order_given": order_given, "suggested_order": suggested,
            "singular_values": sv[:12].tolist(), "fit_percent": fit.tolist(),
            "whiteness": val.whiteness.tolist(),
            "input_correlation": val.input_correlation.tolist(), "compliance": comp,
            "noise_model": None if noise is None else
            ("Kalman gain K" if "none" not in noise else noise["none"]),
            "warnings": warnings}


def summary_text(summary: dict) -> str:
    """The lines ``workbench identify`` prints for :func:`identification_summary`."""
    sv = ", ".join(f"{x:.3g}" for x in summary["singular_values"][:8])
    order = summary["order"]
    how = "given" if summary["order_given"] else "default"
    lines = [f"order {order} ({how}; suggest_order: {summary['suggested_order']}; singular "
             f"values {sv}, ...)",
             "fit per output: " + ", ".join(f"{f:.2f} %" for f in summary["fit_percent"]),
             "residual whiteness per output: " + ", ".join(f"{w:.2f}"
                                                           for w in summary["whiteness"])
             + " (0.99 expected for white); input correlation: "
             + ", ".join(f"{c:.2f}" for c in summary["input_correlation"])]
    if summary["noise_model"] is not None:
        lines.append(f"noise model: {summary['noise_model']}")
    if summary["compliance"] is not None:
        lines.append(summary["compliance"]["text"])
    lines += [f"warning: {w}" for w in summary["warnings"]]
    return "\n".join(lines)
