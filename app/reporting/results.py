"""results.json: every metric of the report, keyed by experiment and by design/baseline."""

from __future__ import annotations

import json
import math
from typing import Any

import numpy as np

from rftc.designer.joints import JointsDesign
from rftc.designer.serialize import design_to_dict
from rftc.designer.targets import BANNER_MARK
from rftc.verification.checks.verify import VerificationReport
from rftc.verification.studies.finite_time import FiniteTimeStudy
from rftc.verification.studies.stability_interval import Interval
from rftc.verification.studies.suite import Comparison, Suite

SCHEMA_VERSION = 1


def _clean(value: Any) -> Any:
    """JSON has no NaN or inf: a diverged run's numbers become null; numpy scalars become Python's."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: _clean(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_clean(v) for v in value]
    return value


def _interval(iv: Interval | None) -> dict[str, Any] | None:
    return None if iv is None else {"low": iv.low, "high": iv.high, "probes": iv.probes}


def _comparison(comp: Comparison) -> dict[str, Any]:
    """One experiment; output metrics in the display unit of the kind's output, which their keys name."""
    exp = comp.experiment
    channel = exp.channel
    return {
        "title": comp.title,
        f"amplitude{channel.key_suffix}": float(exp.amplitude),
        "duration_s": float(exp.duration),
        "load": exp.load,
        "gain_factor": float(exp.gain_factor),
        "design": comp.design.metrics.as_dict(channel),
        "baseline": comp.baseline.metrics.as_dict(channel),
        "band_width_ratio_baseline_over_design": comp.band_ratio,
    }


def _finite_time(study: FiniteTimeStudy) -> dict[str, Any]:
    """The finite-time claim's numbers: settling times in s, floors relative to max|truth|."""
    return {
        "ts_s": study.ts,
        "xi_coefficients": list(study.xi_coefficients),
        "settle_s": {
            "design_law_estimates": study.settle(False, True),
            "baseline_law_estimates": study.settle(True, True),
            "design_all": study.settle(False, False),
            "baseline_all": study.settle(True, False),
        },
        "estimates": [
            {
                "estimate": e.label,
                "threshold": e.threshold,
                "design_settle_s": e.ft_settle,
                "baseline_settle_s": e.linear_settle,
                "design_floor": e.ft_floor,
                "design_floor_half_ts": e.ft_floor_half,
                "design_floor_factor": e.ft_floor_factor,
                "design_homogeneity_factor": e.ft_bound,
                "baseline_floor": e.linear_floor,
                "baseline_floor_half_ts": e.linear_floor_half,
                "baseline_floor_factor": e.linear_floor_factor,
            }
            for e in study.estimates
        ],
    }


def results_document(
    suite: Suite, reports: list[VerificationReport], c_facts: dict[str, Any], timings: dict[str, float], finite_time: FiniteTimeStudy | None = None
) -> dict[str, Any]:
    sw = suite.sweep
    doc = {
        "generator": BANNER_MARK,
        "schema_version": SCHEMA_VERSION,
        "design": design_to_dict(suite.design),
        "baseline": design_to_dict(suite.baseline),
        # what "baseline" is: the spec's [comparison] (a linear design rftc tune tuned for the
        # sensor) or the paper-gains linear design with the spec's poles (never tuned for it)
        "comparison": "tuned-linear" if suite.design.compared_with_tuned_peer else "paper-gains",
        "experiments": {c.key: _comparison(c) for c in (*suite.comparisons, *sw.comparisons)},
        "stable_gain_interval": {
            "design": _interval(sw.design_interval),
            "baseline": _interval(sw.baseline_interval),
            "baseline_linear_prediction": _interval(sw.linear_interval),
            "baseline_linear_margins_at_f1": None
            if sw.linear_margins is None
            else {
                "gain_margin_down": sw.linear_margins[0][0],
                "gain_margin_up": sw.linear_margins[0][1],
                "phase_margin_deg": sw.linear_margins[1],
            },
        },
        "verification": _checks(reports),
        "generated_c": c_facts,
        "timings_s": timings,
    }
    if finite_time is not None:
        doc["finite_time"] = _finite_time(finite_time)
    return _clean(doc)


def _checks(reports: list[VerificationReport]) -> list[dict[str, Any]]:
    return [
        {"design": c.design, "check": c.name, "deviation": c.value, "tolerance": c.tolerance, "passed": c.passed, "info": c.info, "note": c.note}
        for r in reports
        for c in r.checks
    ]


def joints_results_document(
    design: JointsDesign,
    window: tuple[float, float],
    tables: tuple[list[dict], list[dict]],
    gain_errors: dict[str, tuple[float, float]],
    reports: list[VerificationReport],
    c_facts: dict[str, Any],
    timings: dict[str, float],
    finite_time: list[tuple[list[int], FiniteTimeStudy]],
) -> dict[str, Any]:
    """results.json of a multi-joint design: the experiments per joint (``report_sections.arm_tables``),
    every verification check, the C's facts, the finite-time claim per group of joints that share
    an observer and a law."""
    rows, gain = tables
    return _clean(
        {
            "generator": BANNER_MARK,
            "schema_version": SCHEMA_VERSION,
            "name": design.name,
            "joints": design.J,
            "window_s": list(window),
            "experiments": rows,
            "gain": gain,
            "gain_errors": {k: list(v) for k, v in gain_errors.items()},
            "verification": _checks(reports),
            "passed": all(c.passed for r in reports for c in r.checks),
            "generated_c": c_facts,
            "timings_s": timings,
            "finite_time": [{"joints": joints, **_finite_time(study)} for joints, study in finite_time],
        }
    )


def dumps(doc: dict[str, Any]) -> str:
    return json.dumps(doc, indent=2, ensure_ascii=False) + "\n"
