"""The true lumped disturbance ξ of a run, to score ξ̂_0 against.

Eq. (19) in normal form: y^(n) = ψ̂0·u + ξ, and every plant kind's state j = output_state + n − 1
has ẋ_j = y^(n) (``plants.py``), so along a run ξ_k = ẋ_j(x_k, u_k, t_k, load_k) − ψ̂0·u_k
with ẋ from the plant model itself and ψ̂0 the controller's own input gain (ψ0/f in
experiment 3: the disturbance is whatever the controller's model leaves out). The rhs is
mapped over BLOCK samples once per model and evaluated block by block on the run's own
memory: a map over the whole horizon would be rebuilt for each length and copied twice.
"""

from __future__ import annotations

from fractions import Fraction
from functools import lru_cache

import casadi as ca
import numpy as np

from rftc.verification.plants.model import Plant, PlantModel, rhs_function
from rftc.verification.reference.buffers import ZeroCopy, flat
from rftc.verification.reference.loop import Signals, Trajectory

BLOCK = 1000


@lru_cache(maxsize=32)
def _rhs_block(model: PlantModel) -> ca.Function:
    return rhs_function(model).map("rftc_rhs_block", "serial", BLOCK, [4], [])  # p is shared, not mapped


def state_derivative(plant: Plant, signals: Signals, traj: Trajectory) -> np.ndarray:
    """ẋ(x_k, u_k, t_k, load_k) of every sample of the run, (K, nx)."""
    samples, nx = traj.t.size, plant.model.nx
    padded = -(-samples // BLOCK) * BLOCK

    def column(a: np.ndarray, width: int) -> np.ndarray:  # sample-major, padded with the last sample
        a = np.asarray(a, float).reshape(samples, width)
        return flat(np.vstack([a, np.repeat(a[-1:], padded - samples, axis=0)]))

    x, u, t, load = column(traj.x, nx), column(traj.u, 1), column(traj.t, 1), column(signals.load, 1)
    params = flat(np.asarray(plant.params))
    xdot = np.empty(padded * nx)
    rhs = ZeroCopy(_rhs_block(plant.model))
    for j in range(padded // BLOCK):
        a, b = j * BLOCK, (j + 1) * BLOCK
        rhs((x[a * nx : b * nx], u[a:b], t[a:b], load[a:b], params), (xdot[a * nx : b * nx],))
    return xdot.reshape(padded, nx)[:samples]


def lumped_disturbance(plant: Plant, signals: Signals, traj: Trajectory, psi_hat: Fraction | float) -> np.ndarray:
    """ξ_k over the run, one value per sample."""
    xdot = state_derivative(plant, signals, traj)
    return xdot[:, plant.model.output_state + traj.n - 1] - float(psi_hat) * traj.u
