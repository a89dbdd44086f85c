"""The experiments' figures drawn for comparison: the design's column beside its
comparison's on the same axes, the steady part apart from the start-up transient, and a
diverged run as a labelled mark instead of a curve whose axis runs to 1e222.

- Every row's y-axis is shared by both columns (the same scale for design and comparison),
  and so is the x-axis within a part (whole run, steady window, start-up).
- The steady rows (error, input, estimate error) show t in the experiment's band window
  only, at the scale of that window: the start-up spike no longer sets the error axis. The
  start-up rows show t before the window at their own (shared) scale.
- A run that diverged (a non-finite sample, or |h(x)| beyond ``metrics.DIVERGED``) is not
  drawn: its panels carry "diverged" and the time its error first left the amplitude; the
  shared scale is the other column's.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from rftc.output.figures import Curves, _png, fixed_margins, plt
from rftc.verification.plants.model import PlantKind
from rftc.verification.studies.metrics import DIVERGED

_MARK = {"color": "#a00", "fontsize": 10, "ha": "center", "va": "center"}


def diverged(traj: Curves) -> bool:
    with np.errstate(invalid="ignore"):
        return not traj.finite or not bool(np.all(np.abs(traj.output) <= DIVERGED))


def left_at(traj: Curves, amplitude: float) -> float | None:
    """The first time the tracking error left ``amplitude`` (model units), or None."""
    with np.errstate(invalid="ignore"):
        out = ~(np.abs(traj.output - traj.r[:, 0]) < amplitude)
    return float(traj.t[np.argmax(out)]) if np.any(out) else None


def _mark(ax, text: str) -> None:
    """A diverged run's panel: a cross and what happened, no curve (and so no axis to 1e222)."""
    ax.text(0.5, 0.62, "×", transform=ax.transAxes, **{**_MARK, "fontsize": 22})
    ax.text(0.5, 0.3, text, transform=ax.transAxes, **_MARK)


def _share(row: Sequence, drawn: Sequence[bool]) -> None:
    """One y-range for the drawn panels of ``row``, given to all of them."""
    limits = [a.get_ylim() for a, d in zip(row, drawn) if d]
    if not limits:
        return
    lo, hi = min(v[0] for v in limits), max(v[1] for v in limits)
    for a in row:
        a.set_ylim(lo, hi)


def experiment_figure(
    design_run: tuple[Curves, np.ndarray | None],
    comparison_run: tuple[Curves, np.ndarray | None],
    title: str,
    names: tuple[str, str],
    kind: PlantKind,
    window: tuple[float, float],
    amplitude: float,
) -> bytes:
    """Seven rows, design | comparison: output and reference (whole run); error, input and
    estimate error over the steady window; error and input over the start-up; ξ̂_0 with ξ."""
    out, inp = kind.output, kind.input
    sym = out.symbol
    t0, t1 = window
    labels = [
        out.label(out.quantity),
        out.label("error, steady"),
        inp.label(f"{inp.quantity}, steady"),
        out.label(f"{sym}\u0302 − {sym}, steady"),
        out.label("error, start-up"),
        inp.label(f"{inp.quantity}, start-up"),
        f"ξ̂₀ [{kind.xi_unit}]" if kind.xi_unit else "ξ̂₀",
    ]
    fig, axes = plt.subplots(len(labels), 2, figsize=(11, 14))
    drawn = []
    for col, ((traj, xi), name) in enumerate(zip((design_run, comparison_run), names)):
        ax = axes[:, col]
        ax[0].set_title(name, y=1.0)
        if diverged(traj):
            when = left_at(traj, amplitude)
            for a in ax:
                _mark(a, "diverged" + ("" if when is None else f"\n(error left the amplitude at t = {when:.3g} s)"))
                a.set_yticks([])
            drawn.append(False)
            continue
        drawn.append(True)
        t = traj.t
        y, y_r = traj.output * out.scale, traj.r[:, 0] * out.scale
        err = y - y_r
        steady, start = (t >= t0) & (t <= t1), t < t0
        ax[0].plot(t, y_r, "k--", lw=1, label="reference")
        ax[0].plot(t, y, lw=1, label=sym)
        ax[0].axvspan(0, t0, color="#eee", zorder=0)
        ax[0].legend(loc="upper right", fontsize=7)
        ax[1].plot(t[steady], err[steady], lw=0.8)
        ax[2].plot(t[steady], traj.u[steady], lw=0.6)
        ax[3].plot(t[steady], (traj.xhat[steady, 0] - traj.output[steady]) * out.scale, lw=0.6)
        ax[4].plot(t[start], err[start], lw=0.8, color="C1")
        ax[5].plot(t[start], traj.u[start], lw=0.6, color="C1")
        ax[6].plot(t, traj.xhat[:, traj.n], lw=0.6, label="ξ̂₀")
        if xi is not None:
            ax[6].plot(t, xi, "k--", lw=0.6, label="ξ")
            ax[6].legend(loc="upper right", fontsize=7)
    for i, row in enumerate(axes):
        _share(row, drawn)
        row[0].set_ylabel(labels[i])
        for a in row:
            a.grid(alpha=0.3)
            a.set_xlim(*((t0, t1) if i in (1, 2, 3) else (0, t0) if i in (4, 5) else (0, t1)))
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    fixed_margins(fig, left=1.05, right=0.15, top=0.7, bottom=0.55, hgap=0.45, wgap=1.05, title=title)
    return _png(fig)


def sweep_figure(
    runs: Sequence[tuple[float, Curves | None]],
    title: str,
    kind: PlantKind,
    window: tuple[float, float],
    amplitude: float,
    limits: dict[str, tuple[float, float]] | None = None,
) -> bytes:
    """Fig. 7: one row per gain factor f; reference and output, error and input over the
    steady window. ``limits`` (``sweep_limits`` of both designs' runs) gives the error and
    input panels one scale across the rows and across the design's and comparison's figures."""
    out, inp = kind.output, kind.input
    t0, t1 = window
    fig, axes = plt.subplots(len(runs), 3, figsize=(12, 2.6 * len(runs)), squeeze=False)
    for row, (f, traj) in zip(axes, runs):
        row[0].set_ylabel(f"f = {f:g}\n{out.label(out.quantity)}")
        if traj is None or diverged(traj):
            when = None if traj is None else left_at(traj, amplitude)
            for a, lim in zip(row, ((0, t1), (t0, t1), (t0, t1))):
                _mark(a, f"f = {f:g}: diverged" + ("" if when is None else f"\nleft the amplitude at t = {when:.3g} s"))
                a.set_yticks([])
                a.set_xlim(*lim)
            continue
        steady = (traj.t >= t0) & (traj.t <= t1)
        t = traj.t
        row[0].plot(t, traj.r[:, 0] * out.scale, "k--", lw=1)
        row[0].plot(t, traj.output * out.scale, lw=1)
        row[0].set_xlim(0, t1)
        row[1].plot(t[steady], (traj.output[steady] - traj.r[steady, 0]) * out.scale, lw=0.8)
        row[1].set_ylabel(out.label("error, steady"))
        row[2].plot(t[steady], traj.u[steady], lw=0.6)
        row[2].set_ylabel(inp.label(f"{inp.quantity}, steady"))
        for a in row[1:]:
            a.set_xlim(t0, t1)
        if limits is not None:
            row[1].set_ylim(*limits["error"])
            row[2].set_ylim(*limits["input"])
        for a in row:
            a.grid(alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    fixed_margins(fig, title=title, left=1.2, right=0.12, top=0.58, bottom=0.55, hgap=0.55, wgap=1.0)
    return _png(fig)


def sweep_limits(runs: Sequence[Curves | None], window: tuple[float, float], scale: float) -> dict[str, tuple[float, float]] | None:
    """One error and one input range over the steady window of every run that did not
    diverge (with a 5 % margin), or None when none is left."""
    errs, us = [], []
    for traj in runs:
        if traj is None or diverged(traj):
            continue
        steady = (traj.t >= window[0]) & (traj.t <= window[1])
        errs.append((traj.output[steady] - traj.r[steady, 0]) * scale)
        us.append(traj.u[steady])
    if not errs:
        return None

    def span(parts: list[np.ndarray]) -> tuple[float, float]:
        lo, hi = min(float(p.min()) for p in parts if p.size), max(float(p.max()) for p in parts if p.size)
        pad = 0.05 * (hi - lo) or 1e-12
        return lo - pad, hi + pad

    return {"error": span(errs), "input": span(us)}


#: the arm study's variants as the figures and tables name them
ARM_LABELS = {
    "design": "design, M0 as stated",
    "decentralised": "design, M0 = diag M(0)",
    "linear": "linear baseline (eq. 21)",
    "linear_decentralised": "linear, M0 = diag M(0)",
}


def joint_figure(study, design, j: int) -> bytes:  # type: ignore[no-untyped-def]
    """Joint ``j`` of the arm: its tracking error in every experiment, for every variant of
    the study (a run that left the amplitude is named in the title, not drawn)."""
    experiments = list(study.runs["design"])
    fig, axes = plt.subplots(len(experiments), 1, figsize=(8, 3 * len(experiments)), squeeze=False)
    ts = float(design.spec.ts)
    amplitude = float(design.spec.rig.joints[j].reference.amplitude)
    lo, hi = study.window
    for ax, exp in zip(axes[:, 0], experiments):
        peaks, lost = [], []
        for label, runs in study.runs.items():
            e = runs[exp].error[:, j] * (180 / np.pi)
            t = np.arange(e.size) * ts
            peak = float(np.max(np.abs(e[(t >= lo) & (t <= hi)])))
            if not peak < amplitude:
                lost.append(ARM_LABELS[label])
                continue
            k = slice(None, None, max(1, e.size // 4000))
            ax.plot(t[k], e[k], lw=0.8, label=ARM_LABELS[label])
            peaks.append(peak)
        ax.set_xlim(0, t[-1])
        if peaks:
            ax.set_ylim(-1.2 * max(peaks), 1.2 * max(peaks))
        ax.set_ylabel(f"q{j} - q{j},r [deg]")
        ax.set_title(f"joint {j}, {exp}" + (f"; not drawn (error beyond the amplitude): {', '.join(lost)}" if lost else ""), fontsize=9)
        ax.legend(loc="upper right", fontsize=7)
    axes[-1, 0].set_xlabel("t [s]")
    fixed_margins(fig, left=1.0, right=0.15, top=0.35, bottom=0.55, hgap=0.6)
    return _png(fig)
