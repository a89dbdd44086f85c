"""The true lumped disturbance ξ of a run, to score ξ̂_0 against.

Eq. (19) in normal form: y^(n) = ψ̂0·u + ξ, and every plant kind's state j = output_state + n − 1
has ẋ_j = y^(n) (``plants.py``), so along a run ξ_k = ẋ_j(x_k, u_k, t_k, load_k) − ψ̂0·u_k
with ẋ from the plant model itself and ψ̂0 the controller's own input gain (ψ0/f in
experiment 3: the disturbance is whatever the controller's model leaves out).
"""

from __future__ import annotations

from fractions import Fraction

import numpy as np

from rftc.verification.plants import Plant, rhs_function
from rftc.verification.reference_loop import Signals, Trajectory


def lumped_disturbance(plant: Plant, signals: Signals, traj: Trajectory, psi_hat: Fraction | float) -> np.ndarray:
    """ξ_k over the run, one value per sample."""
    rhs = rhs_function(plant.model).map(traj.t.size)
    xdot = np.asarray(rhs(traj.x.T, traj.u[None, :], traj.t[None, :], signals.load[None, :], np.asarray(plant.params)))
    return xdot[plant.model.output_state + traj.n - 1].ravel() - float(psi_hat) * traj.u
