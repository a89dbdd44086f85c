"""The report's figures keep every label on the canvas and off the neighbouring panels.

The figures are laid out with fixed margins in inches (``figures.fixed_margins``), not by
``tight_layout``, so nothing adapts to the labels: these tests draw each figure on small
synthetic data chosen to make the widest labels a figure can get (tick labels of 8
characters such as "−0.00015", which a ScalarFormatter writes for values of order 1e-4
before it switches to an offset; "1e12" offsets of a diverged run; log axes spanning less
than a decade, which label their minor ticks) and check, on the drawn figure:

- every axes' tight bounding box (tick labels, axis labels, offset texts, titles,
  legends) and every figure-level text (the suptitle) lies inside the canvas;
- no axes' decorations (its x and y axis with their labels, its titles) overlap another
  axes' frame or decorations, and the suptitle overlaps none of them.

``test_the_check_sees_a_clipped_label`` shows the check failing when a margin shrinks.
"""

from __future__ import annotations

import math
from types import SimpleNamespace

import matplotlib.pyplot as plt
import numpy as np
import pytest
from matplotlib.transforms import Bbox

from rftc.output import figures
from rftc.output.figures import curves, fixed_margins
from rftc.reporting.compare_figures import experiment_figure, sweep_figure, sweep_limits
from rftc.verification.plants.kinds import PLANT_KINDS
from rftc.verification.studies.finite_time import Estimate

pytestmark = pytest.mark.slow  # every figure drawn on its widest labels: seconds of matplotlib

K = 1200  # samples of a synthetic run
TOLERANCE = 0.5  # px: a bounding box may touch the canvas's edge or a neighbour


def _inside(box: Bbox, canvas: Bbox) -> bool:
    return box.x0 >= canvas.x0 - TOLERANCE and box.y0 >= canvas.y0 - TOLERANCE and box.x1 <= canvas.x1 + TOLERANCE and box.y1 <= canvas.y1 + TOLERANCE


def _overlap(a: Bbox, b: Bbox) -> bool:
    return min(a.x1, b.x1) - max(a.x0, b.x0) > TOLERANCE and min(a.y1, b.y1) - max(a.y0, b.y0) > TOLERANCE


def _decorations(ax, renderer) -> list[Bbox]:
    boxes = [axis.get_tightbbox(renderer) for axis in (ax.xaxis, ax.yaxis)]
    boxes += [t.get_window_extent(renderer) for t in (ax.title, ax._left_title, ax._right_title) if t.get_visible() and t.get_text()]
    return [b for b in boxes if b is not None and b.width > 0 and b.height > 0]


def layout_faults(fig) -> list[str]:
    """What of the drawn figure leaves the canvas or runs into another panel."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    canvas = fig.bbox
    faults = []
    axes = fig.axes
    for i, ax in enumerate(axes):
        if not _inside(ax.get_tightbbox(renderer), canvas):
            faults.append(f"axes {i} ({ax.get_ylabel()!r}): {ax.get_tightbbox(renderer)} leaves the canvas {canvas}")
    texts = [t for t in fig.texts if t.get_visible() and t.get_text()]
    for t in texts:
        if not _inside(t.get_window_extent(renderer), canvas):
            faults.append(f"figure text {t.get_text()!r} leaves the canvas")
    decorations = [_decorations(ax, renderer) for ax in axes]
    for i, a in enumerate(axes):
        for j, b in enumerate(axes):
            if i == j:
                continue
            for box in decorations[i]:
                if _overlap(box, b.bbox) or any(_overlap(box, other) for other in decorations[j]):
                    faults.append(f"axes {i} ({a.get_ylabel()!r}): a label at {box} runs into axes {j} ({b.get_ylabel()!r})")
    for t in texts:
        box = t.get_window_extent(renderer)
        if any(_overlap(box, ax.bbox) or any(_overlap(box, d) for d in decorations[i]) for i, ax in enumerate(axes)):
            faults.append(f"figure text {t.get_text()!r} runs into a panel")
    return faults


@pytest.fixture
def drawn(monkeypatch):
    """Calls a figure function and returns the matplotlib figure it drew (not closed)."""
    close = plt.close
    monkeypatch.setattr(plt, "close", lambda *_: None)

    def draw(fn, *args):
        before = set(plt.get_fignums())
        png = fn(*args)
        assert png.startswith(b"\x89PNG")
        (num,) = set(plt.get_fignums()) - before
        return plt.figure(num)

    yield draw
    close("all")


def _run(scale_out: float, scale_u: float, n: int = 2, m: int = 3, diverge: bool = False):
    """A trajectory-like run whose panels get labels of about these magnitudes (model units)."""
    t = np.linspace(0.0, 6.0, K)
    r = scale_out * np.sin(2 * np.pi * t)
    out = r + 0.05 * scale_out * np.sin(40 * t)
    if diverge:
        out = out + 5e10 * np.exp(t) * np.sin(30 * t)
    xhat = np.column_stack([out, *(np.cos(t) for _ in range(n - 1)), *(-1.5e-4 * np.sin(t + j) for j in range(m))])
    u = scale_u * np.sin(7 * t)
    traj = SimpleNamespace(t=t, r=np.column_stack([r, 0 * r, 0 * r]), output=out, xhat=xhat, u=u, n=n)
    return traj, 1.4e-4 * np.cos(3 * t)


KINDS = [PLANT_KINDS["manipulator"], PLANT_KINDS["chain"]]


@pytest.mark.parametrize("kind, scale", [(KINDS[0], 1.5e-4), (KINDS[1], 2.6e-6), (KINDS[0], 1e12)], ids=["8-char ticks", "chain, offset 1e-6", "offset 1e12"])
def test_experiment_figure_fits(drawn, kind, scale):
    design = curves(*_run(scale / kind.output.scale, 1.5e-4))
    baseline = curves(*_run(1.5e-4 / kind.output.scale, scale))
    fig = drawn(experiment_figure, design, baseline, "Experiment 1: offload (5°, 1 Hz, 6 s), ideal sensor", ("paper", "paper_gpic"), kind, (2.0, 6.0), 1.0)
    assert layout_faults(fig) == []


def test_compared_panels_share_their_axes_and_a_diverged_run_is_a_mark(drawn):
    kind = KINDS[0]
    design = curves(*_run(1.5e-4 / kind.output.scale, 1.5e-4))
    gone = curves(*_run(1.5e-4 / kind.output.scale, 1.5e-4, diverge=True))
    fig = drawn(experiment_figure, design, design, "shared", ("a", "b"), kind, (2.0, 6.0), 1.0)
    rows = np.array(fig.axes).reshape(-1, 2)
    assert all(left.get_ylim() == right.get_ylim() for left, right in rows)
    assert rows[1][0].get_xlim() == (2.0, 6.0) and rows[4][0].get_xlim() == (0.0, 2.0)  # steady part and start-up apart
    fig = drawn(experiment_figure, design, gone, "one diverged", ("a", "b"), kind, (2.0, 6.0), 1.0)
    rows = np.array(fig.axes).reshape(-1, 2)
    assert not rows[0][1].lines and any("diverged" in t.get_text() for t in rows[0][1].texts)
    assert max(abs(v) for left, _ in rows for v in left.get_ylim()) < 1e3  # the scale is the run that stayed, not 1e10
    assert layout_faults(fig) == []


@pytest.mark.parametrize("rows", [1, 7])
def test_sweep_figure_fits(drawn, rows):
    kind = KINDS[0]
    runs = [(0.85 + 0.05 * i, curves(*_run(1.5e-4 / kind.output.scale, 1.5e-4, diverge=i == rows - 1))[0]) for i in range(rows)]
    runs.append((9.0, None))  # a run that diverged before it ended
    limits = sweep_limits([traj for _, traj in runs], (2.0, 6.0), kind.output.scale)
    fig = drawn(sweep_figure, runs, "paper: f-sweep (cf. Fig. 7)", kind, (2.0, 6.0), 1.0, limits)
    assert layout_faults(fig) == []
    if rows > 1:  # the diverged row is a mark, and no axis runs to its 1e10
        assert all(max(abs(v) for v in a.get_ylim()) < 1e3 for a in fig.axes)


def _rob(bits, peak, rough, kind):
    from rftc.reporting.robustness import BitsRow, Robustness

    def stats(v):
        return {"peak_error": {"median": v[0], "q1": 0.9 * v[0], "q3": 1.1 * v[0]}, "roughness": {"median": v[1], "q1": 0.9 * v[1], "q3": 1.1 * v[1]}}

    rows = tuple(BitsRow(b, stats((p, q)), stats((2 * p, 0.5 * q)), b < 14, 1.5, 180 / 2**b) for b, p, q in zip(bits, peak, rough))
    return Robustness(rows, 8, 1.0, 16 * len(rows), kind, 2 * math.pi)


@pytest.mark.parametrize("span", ["decades", "within a decade"])
def test_robustness_figure_fits(drawn, span):
    from rftc.reporting.robustness import robustness_figure

    bits = list(range(12, 21))
    peak = [0.3 * 2.0 ** -(b - 12) for b in bits] if span == "decades" else [0.21 + 0.01 * (b - 12) for b in bits]
    rough = [0.2 + 0.04 * (b - 12) for b in bits]
    fig = drawn(robustness_figure, _rob(bits, peak, rough, KINDS[0]), ("paper", "paper_gpic"))
    assert layout_faults(fig) == []


@pytest.mark.parametrize("joints", [1, 3])
def test_joints_robustness_figure_fits(drawn, joints):
    from rftc.reporting.robustness import JointsRobustness, joints_robustness_figure

    bits = list(range(12, 17))
    tables = tuple(_rob(bits, [0.3 * 2.0 ** -(b - 12) for b in bits], [0.2 + 0.04 * (b - 12) for b in bits], PLANT_KINDS["arm"]) for _ in range(joints))
    fig = drawn(joints_robustness_figure, JointsRobustness(tables, [], tuple(bits)), ("arm", "arm_gpic"))
    assert layout_faults(fig) == []


@pytest.mark.parametrize("n, m", [(1, 1), (3, 3)])
def test_claim_figure_fits(drawn, n, m):
    from rftc.reporting.finite_time import claim_figure
    from rftc.verification.studies.finite_time import estimate_labels

    count = n + m
    t = np.linspace(0.0, 4.0, 8000)
    decay = np.exp(-30 * t)[:, None]
    estimates = [Estimate(label, 1e-3, 0.15, 0.2, 1e-10 * 10**j, 1e-9, 1e-11, 1e-10, 4.0) for j, label in enumerate(estimate_labels(n, m))]
    ft = SimpleNamespace(t=t, error=decay * np.logspace(0, count, count) + 1e-12)
    linear = SimpleNamespace(t=t, error=decay * np.logspace(-2, count, count) + 1e-11)
    study = SimpleNamespace(estimates=estimates, ft=ft, linear=linear, design=SimpleNamespace(name="paper"), baseline=SimpleNamespace(name="paper_gpic"))
    fig = drawn(claim_figure, study)
    assert layout_faults(fig) == []


@pytest.mark.parametrize("experiments", [1, 2])
def test_joint_figure_fits(drawn, experiments):
    from rftc.reporting.compare_figures import joint_figure as _figure

    t = np.arange(6000) * 1e-3

    def run(scale):
        return SimpleNamespace(error=np.column_stack([scale * np.sin(9 * t), scale * np.cos(5 * t)]) / (180 / math.pi))

    names = ["offload", "onload", "offload_encoder16", "onload_encoder16"][:experiments]
    # the example's arm: the decentralised design and the decentralised baseline leave the amplitude (named in the title)
    runs = {label: {e: run(s) for e in names} for label, s in (("design", 1.5e-4), ("decentralised", 5.0), ("linear", 0.2), ("linear_decentralised", 9.0))}
    joints = [SimpleNamespace(reference=SimpleNamespace(amplitude=2.0))] * 2
    design = SimpleNamespace(spec=SimpleNamespace(ts=1e-3, rig=SimpleNamespace(joints=joints)))
    study = SimpleNamespace(runs=runs, window=(2.0, 6.0))
    fig = drawn(_figure, study, design, 0)
    assert layout_faults(fig) == []


def test_the_check_sees_a_clipped_label(drawn, monkeypatch):
    """A left margin too small for the y labels, and a gap too small between the columns."""
    kind = KINDS[0]
    run = curves(*_run(1.5e-4 / kind.output.scale, 1.5e-4))
    from rftc.reporting import compare_figures

    real = figures.fixed_margins
    monkeypatch.setattr(compare_figures, "fixed_margins", lambda fig, **kw: real(fig, **{**kw, "left": 0.5, "wgap": 0.5}))
    fig = drawn(experiment_figure, run, run, "title", ("a", "b"), kind, (2.0, 6.0), 1.0)
    faults = layout_faults(fig)
    assert any("leaves the canvas" in f for f in faults)
    assert any("runs into axes" in f for f in faults)
    fixed_margins(fig, left=1.1, right=0.15, top=0.7, bottom=0.55, hgap=0.45, wgap=1.1)
    assert layout_faults(fig) == []


def _sweep_rows(axis_a, axis_b):
    rng = np.random.default_rng(0)
    rows, overrides = [], {}
    for p, (a, b) in enumerate((a, b) for a in axis_a.values for b in axis_b.values):
        overrides[p] = {axis_a.keys[0]: a, axis_b.keys[0]: b}
        for _ in range(3):
            rows.append(
                {
                    "point": p,
                    "peak_error": float(rng.uniform(2e-3, 9e-3)),
                    "roughness": float(rng.uniform(0.06, 0.5)),
                    "diverged": False,
                    "certified": True,
                    "stable": True,
                }
            )
    return rows, overrides


@pytest.mark.parametrize("values", [("-1/5", "-1/4", "-1/3"), ("0.00015", "0.00025", "0.0005")], ids=["fractions", "8-char values"])
def test_sweep_metric_figure_fits(drawn, values):
    from rftc.sweeps.figures import metric_figure
    from rftc.sweeps.plan import Axis

    a, b = Axis(("observer.iota",), values), Axis(("rig.sensor.bits",), (12, 14, 16, 18))
    rows, overrides = _sweep_rows(a, b)
    fig = drawn(metric_figure, a, [b], rows, overrides)
    assert layout_faults(fig) == []


def test_sweep_scatter_figure_fits(drawn):
    from fractions import Fraction

    from rftc.sweeps.figures import scatter_figure
    from rftc.sweeps.plan import Axis

    a = Axis(("observer.bandwidth",), law="uniform", low=Fraction(20), high=Fraction(60))
    b = Axis(("rig.sensor.bits",), (12, 14))
    rows, overrides = _sweep_rows(Axis(a.keys, ("21.5", "33", "58.25")), b)
    fig = drawn(scatter_figure, a, rows, overrides)
    assert layout_faults(fig) == []


def test_tune_pareto_figure_fits(drawn):
    from rftc.tuning.report import pareto_figure
    from rftc.tuning.search import Design

    rng = np.random.default_rng(1)

    def design(family, peak, rough):
        rows = [
            {
                "realisation": k,
                "stable": True,
                "diverged": False,
                "certified": True,
                "peak_error": peak * (1 + 0.1 * k),
                "roughness": rough,
                "max_abs_u": 1e-3,
                "band_width": peak,
                "rms_error": peak,
            }
            for k in range(4)
        ]
        return Design(family, 0, {}, {}, rows, rows)

    trials = {f: [design(f, float(p), float(r)) for p, r in zip(rng.uniform(1e-3, 5e-2, 40), rng.uniform(1e-3, 0.6, 40))] for f in ("finite-time", "linear")}
    fronts = {f: sorted(t[:8], key=lambda d: d.median("roughness")) for f, t in trials.items()}
    result = SimpleNamespace(
        trials=trials,
        fronts=fronts,
        chosen={f: fr[2] for f, fr in fronts.items()},
        given=trials["linear"][9],
        baseline=trials["linear"][10],
        settings=SimpleNamespace(max_roughness=0.35),
    )
    fig = drawn(pareto_figure, result, 3e-3, "2^14-count encoder")
    assert layout_faults(fig) == []
