"""Figures of the report (matplotlib, PNG), laid out like the paper's Figs. 3–7.

Every function takes finished trajectories (``verification.reference_loop.Trajectory``:
t, r, output, xhat, u, n, or the ``Curves`` of one) and the plant kind whose channels say
what to call each signal, in which unit and at which display scale; it writes one PNG and
simulates nothing.

Margins are fixed, in inches (``fixed_margins``), never found by ``tight_layout``: that
draws the whole figure once more before the PNG is drawn (a third of a figure's time), and
inches keep room for the labels whatever the number of panels. The margins hold the widest
tick labels a ScalarFormatter writes (8 characters, "−0.00015"); tests/test_figure_layout.py
draws every figure of the reports (all but the sweep's stability map, whose category labels
have any length) on data that make such labels and checks that no text leaves the canvas
or runs into a neighbouring panel.
"""

from __future__ import annotations

import io
from dataclasses import dataclass

import matplotlib

matplotlib.use("Agg")  # files only: never open a window, work without a display
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from rftc.designer.targets import BANNER_MARK  # noqa: E402

SOFTWARE_TAG = BANNER_MARK
_DPI = 110
_MAX_POINTS = 4000  # decimate long runs for plotting only; metrics use every sample
#: zlib level of the PNGs: the same pixels as the default 6 in 10 % fewer instructions per
#: experiment figure (callgrind: 2.42e9 -> 2.17e9), files 10 % larger
PNG_COMPRESSION = 1


def _every(t: np.ndarray) -> slice:
    return slice(None, None, max(1, t.size // _MAX_POINTS))


@dataclass(frozen=True)
class Curves:
    """What the figures draw of a trajectory: the samples ``_every`` keeps of the signals they
    plot (xhat's columns 0 and n only), and whether the whole run stayed finite. A figure job
    sends this to a worker instead of the run (0.2 MB instead of 14 MB for experiment 1);
    ``_every`` of kept samples keeps them all, so the figure is the same."""

    t: np.ndarray
    r: np.ndarray
    output: np.ndarray
    xhat: np.ndarray
    u: np.ndarray
    n: int
    finite: bool


def curves(traj, xi: np.ndarray | None = None) -> tuple[Curves, np.ndarray | None]:
    """``traj`` (and its true ξ) reduced to what a figure draws of it."""
    k = _every(traj.t)
    kept = Curves(traj.t[k], traj.r[k, :1], traj.output[k], traj.xhat[k][:, [0, traj.n]], traj.u[k], 1, bool(np.all(np.isfinite(traj.output))))
    return kept, None if xi is None else xi[k]


def _finite(traj) -> bool:
    return traj.finite if isinstance(traj, Curves) else bool(np.all(np.isfinite(traj.output)))


def fixed_margins(fig, left: float, right: float, top: float, bottom: float, hgap: float = 0.0, wgap: float = 0.0, title: str | None = None) -> None:
    """Place the figure's grid of panels with margins and gaps between panels in inches, and
    its ``title`` (the suptitle) 0.2 in below the top edge: a suptitle placed as a fraction
    of the height would run into the top panels of a tall figure."""
    width, height = fig.get_size_inches()
    if title is not None:
        fig.suptitle(title, y=1 - 0.2 / height)
    rows, cols = fig.axes[0].get_subplotspec().get_topmost_subplotspec().get_gridspec().get_geometry()
    panel_h = (height - top - bottom - (rows - 1) * hgap) / rows
    panel_w = (width - left - right - (cols - 1) * wgap) / cols
    fig.subplots_adjust(left=left / width, right=1 - right / width, top=1 - top / height, bottom=bottom / height, hspace=hgap / panel_h, wspace=wgap / panel_w)


def _png(fig) -> bytes:
    """The figure as PNG bytes, tagged so rftc recognises its own files when rewriting."""
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=_DPI, metadata={"Software": SOFTWARE_TAG}, pil_kwargs={"compress_level": PNG_COMPRESSION})
    plt.close(fig)
    return buf.getvalue()
