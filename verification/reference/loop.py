"""The sampled-data closed loop of DESIGN.md §3, evaluated CHUNK samples per CasADi call.

One sample k: m_k = sensor(h(x_k), ν_k); y_k = m_{max(k−d, 0)} (d the sensor's delay);
the controller's sample in its scheme's order (predictor: u_k = law(x̂_k, r_k),
x̂_{k+1} = Φ(x̂_k, y_k, u_k); current: x̂_k = Φ(x̂_{k−1}, y_k, u_{k−1}), u_k = law(x̂_k, r_k)),
u saturated; x_{k+1} = plant step from x_k with u_k and load_k held over Ts. CHUNK samples
are unrolled into one SX function, cached by structure (plant model, controller
structure); a run calls it once per chunk on numpy memory (``casadi_buffers.ZeroCopy``),
carrying the state from one chunk to the next. Nothing is built per horizon, so the cost
of a run is linear in its length and a repeated structure only pays for the numeric
evaluation.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from rftc.verification.plants.model import Plant, PlantModel
from rftc.verification.reference.buffers import ZeroCopy, flat
from rftc.verification.reference.compiled import compiled_loop
from rftc.verification.reference.law import ControllerStructure, ReferenceController
from rftc.verification.reference.step import loop_step


@dataclass(frozen=True)
class Signals:
    """Per-sample inputs: t_k (K,), r_k = r, ṙ, …, r^(n) (K, n+1), load_k (K,), and the
    sensor's standard normal draws ν_k (K,; zeros when omitted or the sensor is noiseless)."""

    t: np.ndarray
    r: np.ndarray
    load: np.ndarray
    noise: np.ndarray | None = None

    def __post_init__(self) -> None:
        k = self.t.shape[0]
        if self.r.ndim != 2 or self.r.shape[0] != k or self.load.shape != (k,):
            raise ValueError("Signals: t, r and load must cover the same K samples")
        if self.noise is not None and self.noise.shape != (k,):
            raise ValueError("Signals: the noise must cover the same K samples")

    @property
    def nu(self) -> np.ndarray:
        """ν_k, zeros when the signals carry none."""
        return np.zeros(self.samples) if self.noise is None else self.noise

    @property
    def samples(self) -> int:
        return int(self.t.shape[0])


@dataclass(frozen=True)
class Trajectory:
    """A closed-loop run, one row per sample k = 0..K−1.

    ``x`` is the plant state at t_k, ``output`` the plant's controlled output h(x_k)
    (model units, before the sensor), ``xhat`` the estimate x̂_k used to compute u_k
    (predictor order: before the update; current order: after the update with y_k),
    ``y`` the measurement, ``u`` the applied input.
    """

    t: np.ndarray
    r: np.ndarray
    x: np.ndarray
    xhat: np.ndarray
    y: np.ndarray
    u: np.ndarray
    output: np.ndarray
    n: int
    seconds: float = 0.0  # wall time of the simulation proper

    @property
    def reference(self) -> np.ndarray:
        """r_k, the reference the output tracks."""
        return self.r[:, 0]

    @property
    def error(self) -> np.ndarray:
        """Tracking error h(x) − r, model units."""
        return self.output - self.reference

    @property
    def xi_hat(self) -> np.ndarray:
        """ξ̂_0..ξ̂_{m−1}, (K, m)."""
        return self.xhat[:, self.n :]


CHUNK = 100  # samples unrolled into one SX function: ~50k instructions, built in ~0.05 s


@lru_cache(maxsize=16)
def loop_chunk(model: PlantModel, s: ControllerStructure) -> ca.Function:
    """CHUNK samples unrolled: (w, S) -> (w⁺, O), w = [z; p_plant; p_ctrl].

    The parameters ride in the state (passed through unchanged) so that one chunk's
    w⁺ is the next chunk's w as it stands; S and O hold CHUNK samples each, sample-major.
    """
    step = loop_step(model, s)
    nz, ns, no = model.nx + s.N + 1 + model.sensor.delay, s.n + 4, model.nx + s.N + 2
    w = ca.SX.sym("w", nz + model.n_params + s.n_params)
    sig = ca.SX.sym("S", ns * CHUNK)
    z, pp, pc = w[:nz], w[nz : nz + model.n_params], w[nz + model.n_params :]
    outs = []
    for i in range(CHUNK):
        z, out = step(z, sig[i * ns : (i + 1) * ns], pp, pc)
        outs.append(out)
    assert outs[0].shape[0] == no
    return ca.Function("loop_chunk", [w, sig], [ca.vertcat(z, pp, pc), ca.vertcat(*outs)])


STOP_CHECK = 40  # chunks between two calls of simulate's ``stop`` (a call costs ~0.2 ms, a chunk ~0.1 ms)


def simulate(controller: ReferenceController, plant: Plant, signals: Signals, stop: Callable[[Trajectory], bool] | None = None) -> Trajectory:
    """Run the reference closed loop over ``signals``; x̂ starts at (y_0, 0, …, 0).

    ``stop``, when given, sees each new block of STOP_CHECK chunks as a Trajectory; when it
    returns True the run ends there and the trajectory stops at that block's last sample
    (for a caller that only needs to know whether something happens, such as a loss of
    stability: the samples after it cannot change the answer).
    """
    s = controller.structure
    if signals.r.shape[1] != s.n + 1:
        raise ValueError(f"reference needs r..r^({s.n}), got {signals.r.shape[1]} columns")
    nu = signals.nu
    y0 = plant.output(np.asarray(plant.x0), float(nu[0]))  # m_0: the first reading, and the delay line's fill
    line = [y0] * plant.model.sensor.delay
    z0 = np.array([*plant.x0, *controller.initial_state(y0), 0.0, *line])  # u_prev = 0 after init
    pp, pc = np.array(plant.params, dtype=float), np.array(controller.params, dtype=float)
    samples = signals.samples
    nx, width = plant.model.nx, plant.model.nx + s.N + 2
    compiled = compiled_loop(plant.model, s, samples)
    chunks = -(-samples // CHUNK)
    rows = np.column_stack([signals.r, signals.t, signals.load, nu])
    if compiled is None:  # the VM: pad to whole chunks by repeating the last sample; the padded outputs are dropped
        rows = np.vstack([rows, np.repeat(rows[-1:], chunks * CHUNK - samples, axis=0)])
    rows = flat(rows)
    out = np.empty(chunks * CHUNK * width)
    rows_out = out.reshape(chunks * CHUNK, width)

    def trajectory(a: int, b: int, seconds: float = 0.0) -> Trajectory:
        block = rows_out[a:b]
        x = block[:, :nx]
        return Trajectory(
            t=signals.t[a:b],
            r=signals.r[a:b],
            x=x,
            xhat=block[:, nx : nx + s.N],
            y=block[:, nx + s.N],
            u=block[:, nx + s.N + 1],
            output=plant.true_output(x),
            n=s.n,
            seconds=seconds,
        )

    end, checked, ins = samples, 0, s.n + 4
    if compiled is not None:
        start = time.perf_counter()
        block = samples if stop is None else STOP_CHECK * CHUNK  # stop sees the blocks the VM's chunks make
        for a in range(0, samples, block):
            done = min(a + block, samples)
            compiled.run(z0, rows[a * ins : done * ins], pp, pc, out[a * width : done * width])
            if stop is not None and stop(trajectory(checked, done)):
                end = done
                break
            checked = done
    else:
        chunk = ZeroCopy(loop_chunk(plant.model, s))  # built before the clock starts
        start = time.perf_counter()
        # The parameters ride in the chunk's state: w = [z; p_plant; p_ctrl]
        state = np.concatenate([z0, pp, pc])
        state_next = np.empty_like(state)
        for j in range(chunks):
            chunk((state, rows[j * CHUNK * ins : (j + 1) * CHUNK * ins]), (state_next, out[j * CHUNK * width : (j + 1) * CHUNK * width]))
            state, state_next = state_next, state
            done = min((j + 1) * CHUNK, samples)
            if stop is not None and ((j + 1) % STOP_CHECK == 0 or done == samples):
                if stop(trajectory(checked, done)):
                    end = done
                    break
                checked = done
    return trajectory(0, end, time.perf_counter() - start)
