"""One sample of the reference's closed loop as one flat CasADi SX function (DESIGN.md §3):
what ``reference_loop`` unrolls on the VM and ``reference_c`` compiles, in a module of its
own so that neither imports the other."""

from __future__ import annotations

from functools import lru_cache

import casadi as ca

from rftc.verification.plants.model import PlantModel, plant_functions
from rftc.verification.reference.law import ControllerStructure, controller_functions, reference_scheme


@lru_cache(maxsize=16)
def loop_step(model: PlantModel, s: ControllerStructure) -> ca.Function:
    """One sample of the loop: (z_k, sig_k, p_plant, p_ctrl) -> (z_{k+1}, out_k).

    z = [x; x̂; u_prev; m_{k−d}..m_{k−1}] (what plant, controller and the sensor's delay
    line, d = its delay, hold before sample k); sig_k = [r_k; t_k; load_k; ν_k];
    out_k = [x_k; x̂ the law used; y_k; u_k].
    """
    plant_step, sensor = plant_functions(model)
    delay = model.sensor.delay
    z = ca.SX.sym("z", model.nx + s.N + 1 + delay)
    sig_k = ca.SX.sym("sig", s.n + 4)
    pp, pc = ca.SX.sym("pp", model.n_params), ca.SX.sym("pc", s.n_params)
    x, xhat, u_prev = z[: model.nx], z[model.nx : model.nx + s.N], z[model.nx + s.N]
    line = z[model.nx + s.N + 1 :]
    r, t, load, nu = sig_k[: s.n + 1], sig_k[s.n + 1], sig_k[s.n + 2], sig_k[s.n + 3]
    m = sensor(x, nu, pp)
    y = line[0] if delay else m
    u, xhat_next = controller_functions(s)["step"](xhat, u_prev, y, r, pc)
    used = xhat_next if reference_scheme(s).law_after_observe else xhat
    x_next = plant_step(x, u, t, load, pp)
    line_next = ca.vertcat(*(line[i] for i in range(1, delay)), m) if delay else ca.SX(0, 1)
    step = ca.Function("loop_step", [z, sig_k, pp, pc], [ca.vertcat(x_next, xhat_next, u, line_next), ca.vertcat(x, used, y, u)])
    # Expand the calls into one flat SX graph: the VM then runs a single instruction list.
    # Merging identical subexpressions (the parameters' products, a sample's repeated
    # terms) leaves every value bit for bit as it was and saves ~9 % of the instructions.
    flat_step = step.expand()
    args = flat_step.sx_in()
    return ca.Function("loop_step", args, ca.cse(flat_step.call(args)))
