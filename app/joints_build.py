"""``rftc build`` / ``rftc report`` for a multi-joint spec: C, verification, experiments, report.

A compact report (``templates/report/joints.*.jinja``): the design per joint, the
verification of the C against the independent reference, each joint's peak error and
roughness for the design, its decentralised twin and the linear baseline, the gain
factor, one figure per joint. Written in one move like the single-joint build.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import sys
import time

from rftc.build_output import finish, precheck
from rftc.designer.errors import SpecError
from rftc.designer.joints import JointsDesign
from rftc.designer.targets import BANNER_MARK
from rftc.designer.templating import render
from rftc.document import as_context
from rftc.joints_command import inertia_words
from rftc.pipeline import CFiles

DEG = 180 / math.pi
LABELS = {
    "design": "design, M0 as stated",
    "decentralised": "design, M0 = diag M(0)",
    "linear": "linear baseline (eq. 21)",
    "linear_decentralised": "linear, M0 = diag M(0)",
}


def _figure(study, design: JointsDesign, j: int) -> bytes:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from rftc.figures import PNG_COMPRESSION, fixed_margins

    experiments = list(study.runs["design"])
    fig, axes = plt.subplots(len(experiments), 1, figsize=(8, 3 * len(experiments)), squeeze=False)
    ts = float(design.spec.ts)
    amplitude = float(design.spec.rig.joints[j].reference.amplitude)
    lo, hi = study.window
    for ax, exp in zip(axes[:, 0], experiments):
        peaks, lost = [], []
        for label, runs in study.runs.items():
            e = runs[exp].error[:, j] * DEG
            t = np.arange(e.size) * ts
            peak = float(np.max(np.abs(e[(t >= lo) & (t <= hi)])))
            # a run that left the amplitude is drawn, but the axis is scaled to the others
            if not peak < amplitude:  # a run that left the amplitude is named, not drawn
                lost.append(LABELS[label])
                continue
            k = slice(None, None, max(1, e.size // 4000))
            ax.plot(t[k], e[k], lw=0.8, label=LABELS[label])
            peaks.append(peak)
        ax.set_xlim(0, t[-1])
        if peaks:
            ax.set_ylim(-1.2 * max(peaks), 1.2 * max(peaks))
        ax.set_ylabel(f"q{j} - q{j},r [deg]")
        ax.set_title(f"joint {j}, {exp}" + (f"; not drawn (error beyond the amplitude): {', '.join(lost)}" if lost else ""), fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    fixed_margins(fig, left=1.0, right=0.15, top=0.35, bottom=0.55, hgap=0.6)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, metadata={"Software": BANNER_MARK}, pil_kwargs={"compress_level": PNG_COMPRESSION})
    plt.close(fig)
    return buf.getvalue()


def _tables(study, design: JointsDesign) -> tuple[list[dict], list[dict], list[dict]]:
    from rftc.verification.joints_experiments import joint_metrics

    ts = float(design.spec.ts)
    rows = []
    for exp in study.runs["design"]:
        metrics = {label: joint_metrics(runs[exp], ts, study.window) for label, runs in study.runs.items()}
        for j in range(design.J):
            d, c, lin, lc = metrics["design"][j], metrics["decentralised"][j], metrics["linear"][j], metrics["linear_decentralised"][j]
            rows.append(
                {
                    "experiment": exp,
                    "joint": j,
                    "design_deg": d.peak_error * DEG,
                    "decentralised_deg": c.peak_error * DEG,
                    "linear_deg": lin.peak_error * DEG,
                    "linear_decentralised_deg": lc.peak_error * DEG,
                    "ratio": d.peak_error / lin.peak_error if lin.peak_error > 0 else math.nan,
                    "design_roughness": d.roughness,
                    "decentralised_roughness": c.roughness,
                    "linear_roughness": lin.roughness,
                }
            )
    gain = []
    for f, run in study.gain.items():
        ms = joint_metrics(run, ts, study.window)
        amplitude = [float(jt.reference.amplitude) for jt in design.spec.rig.joints]
        gain.append(
            {
                "f": f,
                "peaks_deg": [m.peak_error * DEG for m in ms],
                "stable": all(m.finite and m.peak_error * DEG < a for m, a in zip(ms, amplitude)),
            }
        )
    verifications = [
        {
            "name": v.name,
            "replay_tau": v.replay_tau,
            "replay_xhat": v.replay_xhat,
            "closed_loop_dq": v.closed_loop_dq,
            "bound_dq": v.bound_dq,
            "passed": v.passed,
        }
        for v in study.verifications
    ]
    return rows, gain, verifications


def joints_build(args: argparse.Namespace, command: str, with_c: bool, design: JointsDesign, spec_text: str, c_files: CFiles) -> int:
    """Run everything and write DIR in one move; exit 1 when a verification check failed.
    ``design`` is certified and not linear (``build_command``); ``c_files`` its C and its
    baseline's (``build_command.generate_both``)."""
    if design.spec.rig is None or getattr(design.spec.rig, "kind", None) != "arm":
        raise SpecError("rig.kind", 'a multi-joint build runs on [rig] kind = "arm"', getattr(design.spec.rig, "kind", None))
    from rftc.robustness import REALISATIONS  # the single-joint section's default, per joint here

    realisations = REALISATIONS if args.sensor_realisations is None else args.sensor_realisations
    if realisations < 0:
        raise SpecError("--sensor-realisations", "must be >= 0", realisations)
    # the multi-joint report has no sample-period study: refuse, not ignore
    if args.period_study:
        raise SpecError("--period-study", "is single-joint for now: the multi-joint report has no sample-period study")
    start = time.perf_counter()
    from rftc.joints_robustness import FIGURE

    figure_names = [f"figures/joint{j}.png" for j in range(design.J)] + ([FIGURE] if realisations else [])
    precheck(args.output, figure_names, c_files if with_c else None, args.force)
    from rftc.verification.joints_experiments import CLOSED_LOOP_S, GAIN_FACTORS, REPLAY_TOL, check_run, run_study

    check_run(design)  # a bad duration or period is exit 2 before the first step
    extra = f", sensor robustness on the workers ({realisations} realisations per row)" if realisations else ""
    print(f"rftc {command}: [1/2] C, verification and experiments (C in the loop on the arm){extra} ...", file=sys.stderr, flush=True)

    from rftc.joints_robustness import Pending, joints_robustness_results
    from rftc.verification.pool import Pool

    # the robustness runs (two tasks, one per variant) go to the workers while this process runs the study
    with Pool() as pool:
        pending = Pending(pool, design, realisations, (design.name, design.baseline().name)) if realisations else None
        study = run_study(design, c_files)
        robustness, section, figures = pending.result() if pending is not None else (None, None, {})
    print(f"rftc {command}: [2/2] report and figures ...", file=sys.stderr, flush=True)
    rows, gain, verifications = _tables(study, design)
    passed = all(v["passed"] for v in verifications)
    files: dict[str, str | bytes] = {f"figures/joint{j}.png": _figure(study, design, j) for j in range(design.J)}
    files.update(figures)
    sections = [section] if section is not None else []
    from rftc.joints_headline import joints_headline

    lead, headline, warnings = joints_headline(study, design)
    for warning in warnings:
        print(f"rftc {command}: warning: {warning}", file=sys.stderr, flush=True)
    context = {
        "lead": as_context([lead]),
        "name": design.name,
        "J": design.J,
        "inertia": inertia_words(design),
        "sensor": design.spec.rig.sensor.describe(),
        "sensor_words": design.spec.rig.sensor.kind,
        "joints": [
            {"index": j, "c": [str(v) for v in d.c], "ell": [str(v) for v in d.ell], "rho": [str(v) for v in d.rho], "iota": str(d.spec.observer.iota)}
            for j, d in enumerate(design.joints)
        ],
        "rows": rows,
        "gain": gain,
        "gain_factors": list(GAIN_FACTORS),
        "verifications": verifications,
        "passed": passed,
        "gain_errors": {LABELS[k]: v for k, v in study.gain_errors.items()},
        "window": study.window,
        "replay_tol": REPLAY_TOL,
        "closed_loop_s": CLOSED_LOOP_S,
        "banner_mark": BANNER_MARK,
        "spec_sha256": design.spec.source_sha256,
        "spec_text": spec_text,
        "sections": as_context(sections),
    }
    files["report.md"] = render("report/joints.md.jinja", template="joints.md.jinja", **context)
    files["report.html"] = render("report/joints.html.jinja", template="joints.html.jinja", **context)
    files["results.json"] = (
        json.dumps(
            {
                "generator": BANNER_MARK,
                "name": design.name,
                "joints": design.J,
                "window_s": list(study.window),
                "experiments": rows,
                "gain": gain,
                "gain_errors": {k: list(v) for k, v in study.gain_errors.items()},
                "verification": verifications,
                "passed": passed,
                "headline": headline,
                **({"sensor_robustness": joints_robustness_results(robustness)} if robustness is not None else {}),
            },
            indent=2,
        )
        + "\n"
    )
    return finish(command, args, files, study.c_files if with_c else None, passed, start)
