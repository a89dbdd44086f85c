"""Figures of the report (matplotlib, PNG), laid out like the paper's Figs. 3–7.

Every function takes finished trajectories (``verification.reference_loop.Trajectory``:
t, r, output, xhat, u, n) and the plant kind whose channels say what to call each signal,
in which unit and at which display scale; it writes one PNG and simulates nothing.
"""

from __future__ import annotations

import io
from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")  # files only: never open a window, work without a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rftc.designer.targets import BANNER_MARK  # noqa: E402
from rftc.verification.plants import PlantKind  # noqa: E402

SOFTWARE_TAG = BANNER_MARK
_DPI = 110
_MAX_POINTS = 4000  # decimate long runs for plotting only; metrics use every sample


def _every(t: np.ndarray) -> slice:
    return slice(None, None, max(1, t.size // _MAX_POINTS))


def _panels(ax_col, traj, xi, title: str, kind: PlantKind) -> None:
    out, inp = kind.output, kind.input
    k = _every(traj.t)
    t = traj.t[k]
    y, y_r = traj.output[k] * out.scale, traj.r[k, 0] * out.scale
    ax_col[0].plot(t, y_r, "k--", lw=1, label="reference")
    ax_col[0].plot(t, y, lw=1, label=out.symbol)
    ax_col[0].set_ylabel(out.label(out.quantity))
    ax_col[0].set_title(title)
    ax_col[0].legend(loc="upper right", fontsize=7)
    ax_col[1].plot(t, y - y_r, lw=0.8)
    ax_col[1].set_ylabel(out.label("error"))
    ax_col[2].plot(t, traj.u[k], lw=0.6)
    ax_col[2].set_ylabel(inp.label(inp.quantity))
    ax_col[3].plot(t, y, lw=1, label=out.symbol)
    ax_col[3].plot(t, traj.xhat[k, 0] * out.scale, "--", lw=1, label=f"{out.symbol}\u0302")
    ax_col[3].set_ylabel(out.label(f"{out.symbol}, {out.symbol}\u0302"))
    ax_col[3].legend(loc="upper right", fontsize=7)
    ax_col[4].plot(t, traj.xhat[k, traj.n], lw=0.6, label="ξ̂₀")
    if xi is not None:
        ax_col[4].plot(t, xi[k], "k--", lw=0.6, label="ξ")
        ax_col[4].legend(loc="upper right", fontsize=7)
    ax_col[4].set_ylabel(f"ξ̂₀ [{kind.xi_unit}]" if kind.xi_unit else "ξ̂₀")
    ax_col[4].set_xlabel("t [s]")


def _png(fig) -> bytes:
    """The figure as PNG bytes, tagged so rftc recognises its own files when rewriting."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, metadata={"Software": SOFTWARE_TAG})
    plt.close(fig)
    return buf.getvalue()


def experiment_figure(design_run, baseline_run, title: str, names: tuple[str, str], kind: PlantKind) -> bytes:
    """Five panels (reference and output, error, input, output and its estimate, ξ̂_0 with ξ),
    design | baseline. ``*_run`` are (trajectory, true ξ or None)."""
    fig, axes = plt.subplots(5, 2, figsize=(11, 11), sharex=True)
    _panels(axes[:, 0], *design_run, names[0], kind)
    _panels(axes[:, 1], *baseline_run, names[1], kind)
    for i, row in enumerate(axes):
        if i in (0, 3):  # outputs share a scale; errors and inputs differ by orders of magnitude
            lo = min(a.get_ylim()[0] for a in row)
            hi = max(a.get_ylim()[1] for a in row)
            for a in row:
                a.set_ylim(lo, hi)
        for a in row:
            a.grid(alpha=0.3)
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)


def sweep_figure(runs: Sequence[tuple[float, object | None]], title: str, kind: PlantKind) -> bytes:
    """Fig. 7: one row per gain factor f, panels reference and output, error, input."""
    out, inp = kind.output, kind.input
    fig, axes = plt.subplots(len(runs), 3, figsize=(12, 2.6 * len(runs)), squeeze=False)
    for row, (f, traj) in zip(axes, runs):
        if traj is None or not np.all(np.isfinite(traj.output)):
            for a in row:
                a.text(0.5, 0.5, f"f = {f:g}: unstable (diverged)", ha="center", va="center", transform=a.transAxes)
            continue
        k = _every(traj.t)
        t = traj.t[k]
        row[0].plot(t, traj.r[k, 0] * out.scale, "k--", lw=1)
        row[0].plot(t, traj.output[k] * out.scale, lw=1)
        row[0].set_ylabel(f"f = {f:g}\n{out.label(out.quantity)}")
        row[1].plot(t, (traj.output[k] - traj.r[k, 0]) * out.scale, lw=0.8)
        row[1].set_ylabel(out.label("error"))
        row[2].plot(t, traj.u[k], lw=0.6)
        row[2].set_ylabel(inp.label(inp.quantity))
        for a in row:
            a.grid(alpha=0.3)
    for a in axes[-1]:
        a.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return _png(fig)
