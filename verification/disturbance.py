"""The true lumped disturbance ξ of a manipulator run, to score ξ̂_0 against.

Eq. (19): q̈ = M0⁻¹·τ + ξ, so along a run ξ_k = q̈(x_k, τ_k, t_k) − ψ̂0·u_k, with q̈
from the plant model itself, τ = u + load, and ψ̂0 the controller's own input gain (ψ0/f
in experiment 3: the disturbance is whatever the controller's model leaves out).
"""

from __future__ import annotations

from fractions import Fraction

import casadi as ca
import numpy as np

from rftc.verification.plants import ManipulatorModel, Plant
from rftc.verification.reference_loop import Signals, Trajectory


def lumped_disturbance(plant: Plant, signals: Signals, traj: Trajectory, psi_hat: Fraction | float) -> np.ndarray:
    model = plant.model
    if not isinstance(model, ManipulatorModel):
        raise TypeError("the lumped disturbance is defined here for the manipulator model only")
    x, tau, t = ca.SX.sym("x", 2), ca.SX.sym("tau"), ca.SX.sym("t")
    p = ca.SX.sym("p", model.n_params)
    qdd = model.rhs(x, tau, model.disturbance(t, p), p)[1]
    accel = ca.Function("qdd", [x, tau, t, p], [qdd]).map(traj.t.size)
    out = accel(traj.x.T, (traj.u + signals.load)[None, :], traj.t[None, :], np.asarray(plant.params))
    return np.asarray(out).ravel() - float(psi_hat) * traj.u
