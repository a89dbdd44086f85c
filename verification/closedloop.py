"""The sampled-data closed loop of DESIGN.md §3, the whole horizon as one CasADi function.

One sample k: y_k = h(x_k); u_k = law(x̂_k, r_k) (saturated); x̂_{k+1} = Φ(x̂_k, y_k, u_k);
x_{k+1} = plant step from x_k with u_k and load_k held over Ts. The per-sample function
is wrapped by ``mapaccum`` over K samples; both are cached by structure (plant model,
controller structure, K), so repeated runs only pay for the numeric evaluation.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from verification.plants import Plant, PlantModel, plant_functions
from verification.reference import ControllerStructure, ReferenceController, controller_functions


@dataclass(frozen=True)
class Signals:
    """Per-sample inputs: t_k (K,), r_k = r, ṙ, …, r^(n) (K, n+1), load_k (K,)."""

    t: np.ndarray
    r: np.ndarray
    load: np.ndarray

    def __post_init__(self) -> None:
        k = self.t.shape[0]
        if self.r.ndim != 2 or self.r.shape[0] != k or self.load.shape != (k,):
            raise ValueError("Signals: t, r and load must cover the same K samples")

    @property
    def samples(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run, one row per sample k = 0..K−1.

    ``x`` is the plant state at t_k, ``xhat`` the estimate x̂_k used to compute u_k
    (before the update), ``y`` the measurement, ``u`` the applied input.
    """

    t: np.ndarray
    r: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    y: np.ndarray
    u: np.ndarray
    n: int
    seconds: float = 0.0  # wall time of the simulation proper

    @property
    def q(self) -> np.ndarray:
        """The plant output (the joint angle for the manipulator), rad."""
        return self.x[:, 0]

    @property
    def q_r(self) -> np.ndarray:
        return self.r[:, 0]

    @property
    def error(self) -> np.ndarray:
        """Tracking error q − q_r, rad."""
        return self.q - self.q_r

    @property
    def xi_hat(self) -> np.ndarray:
        """ξ̂_0..ξ̂_{m−1}, (K, m)."""
        return self.xhat[:, self.n :]


@lru_cache(maxsize=16)
def loop_step(model: PlantModel, s: ControllerStructure) -> ca.Function:
    """One sample of the loop: (z_k, sig_k, p_plant, p_ctrl) -> (z_{k+1}, out_k).

    z = [x; x̂]; sig_k = [r_k; t_k; load_k]; out_k = [x_k; x̂_k; y_k; u_k].
    """
    plant_step, sensor = plant_functions(model)
    z = ca.SX.sym("z", model.nx + s.N)
    sig_k = ca.SX.sym("sig", s.n + 3)
    pp, pc = ca.SX.sym("pp", model.n_params), ca.SX.sym("pc", s.n_params)
    x, xhat = z[: model.nx], z[model.nx :]
    r, t, load = sig_k[: s.n + 1], sig_k[s.n + 1], sig_k[s.n + 2]
    y = sensor(x, pp)
    u, xhat_next = controller_functions(s)["step"](xhat, y, r, pc)
    x_next = plant_step(x, u, t, load, pp)
    step = ca.Function("loop_step", [z, sig_k, pp, pc], [ca.vertcat(x_next, xhat_next), ca.vertcat(x, xhat, y, u)])
    # Expand the calls into one flat SX graph: the VM then runs a single instruction list.
    return step.expand()


@lru_cache(maxsize=16)
def loop_horizon(model: PlantModel, s: ControllerStructure, samples: int) -> ca.Function:
    """``loop_step`` accumulated over ``samples`` samples (one CasADi function)."""
    return loop_step(model, s).mapaccum("loop", samples)


def simulate(controller: ReferenceController, plant: Plant, signals: Signals) -> Trajectory:
    """Run the reference closed loop over ``signals``; x̂ starts at (y_0, 0, …, 0)."""
    s = controller.structure
    if signals.r.shape[1] != s.n + 1:
        raise ValueError(f"reference needs r..r^({s.n}), got {signals.r.shape[1]} columns")
    y0 = plant.output(np.asarray(plant.x0))
    z0 = np.array([*plant.x0, *controller.initial_state(y0)])
    horizon = loop_horizon(plant.model, s, signals.samples)
    columns = np.vstack([signals.r.T, signals.t[None, :], signals.load[None, :]])
    start = time.perf_counter()
    _, out = horizon(z0, columns, np.asarray(plant.params), np.asarray(controller.params))
    seconds = time.perf_counter() - start
    out = np.asarray(out).T
    nx = plant.model.nx
    return Trajectory(
        t=signals.t,
        r=signals.r,
        x=out[:, :nx],
        xhat=out[:, nx : nx + s.N],
        y=out[:, nx + s.N],
        u=out[:, nx + s.N + 1],
        n=s.n,
        seconds=seconds,
    )
