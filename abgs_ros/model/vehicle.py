"""The plant: planar four-wheel body, wheel spin, normal loads, suspension and brake actuator.

One implementation of the physics, used by the in-process engine and by the plant
node alike (so the two agree bit for bit): the equations below, compiled from
:mod:`.kernel`; this module gives them their parameters by name.  Equations (docs/model.md
sections 3-6):

Body, base_link axes (x forward, y left), Eq. 9 generalised to four wheels::

    m (v_x' - r v_y) = sum F_x,i          m (v_y' + r v_x) = sum F_y,i
    I_zz r'          = sum (x_i F_y,i - y_i F_x,i)      (Eq. 16 with I_yy -> I_zz)

Wheel spin (Eq. 22/24 with the inertia the paper leaves out)::

    I_w omega_i' = -F_x,i(wheel frame) r_w - T_b,i     while omega_i > 0

and a locked wheel (omega_i = 0) stays locked while the brake holds the tyre torque.

Tyres (docs/model.md section 3): combined-slip Burckhardt with, each switchable,
load-sensitive lateral stiffness and friction (lateral slip scaled by f_K / f_D, the
lateral force by f_D), first-order relaxation of the slips
(sigma ds'/dt = max(v_w, v_eps) (s - s'), states ``SLIP_X``, ``SLIP_Y``), and front
lateral-force compliance steer (delta_c' = (-c_f F_yf - delta_c) / tau_c, ``DELTA_C``).

Normal loads, quasi-static (Eq. 25 with a_x in place of V_x)::

    F_zf = (m g l_r - m a_x h) / L,   F_zr = (m g l_f + m a_x h) / L

split left/right by the lateral transfer m a_y h / t_w.  a_x, a_y are passed through
a first-order lag (``suspension.load_transfer_filter_s``): the lag is a state, so the
loop a_x -> F_z -> a_x has no algebraic part and the ODE stays explicit.

Half-car (Eq. 18-20 replaced by the standard vertical half-car): sprung heave z and
pitch theta (positive nose down), unsprung z_uf, z_ur; the braking pitch moment
-m_s a_x h and the road profile z_r(x) drive it; axle loads are the static share plus
the tyre deflection force K_t (z_r - z_u).

Brake actuator (section 6): T' = clip((T_cmd - T) / tau_b, -dT_max, dT_max) with the
command saturated to [0, T_b].

The ODE is integrated with an explicit Runge-Kutta method, Heun's two-stage
(default) or the classical four-stage (``sim.integrator``), inputs held over the
control period; the substep is the smaller of ``sim.max_substep_s`` and
``sim.stiffness_step_factor`` over an upper bound of the fastest rolling wheel's
spin eigenvalue r_w^2 F_z k (C1 C2 - C3) / (I_w max(v_w, v_eps)), or with relaxation of
the bounds of the relaxed modes (kernel ``_relaxed_eigenvalue``): both methods are
stable for h |lambda| <= 2.  Halving the step moves the straight_dry stopping
distance by about 1e-6 (relative), see test/test_accuracy.py.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from . import kernel

# the state's indices (declared in kernel.STATE), for the plant and the tests to import here
from .kernel import (  # noqa: F401
    AX_F,
    AY_F,
    DELTA_C,
    OMEGA,
    PSI,
    SLIP_X,
    SLIP_Y,
    STATE_SIZE,
    TH,
    THD,
    TORQUE,
    VX,
    VY,
    ZD,
    ZUF,
    ZUFD,
    ZUR,
    ZURD,
    R,
    X,
    Y,
    Z,
)
from .params import Config, Scenario
from .tyre import Surface

WHEELS = ("FL", "FR", "RL", "RR")


@dataclass(frozen=True)
class Road:
    """What is under each wheel: surfaces left/right, an optional change at X, a step bump."""

    left: Surface
    right: Surface
    after: Surface | None
    change_x_m: float
    bump_height_m: float
    bump_position_m: float

    @classmethod
    def for_scenario(cls, config: Config, scenario: Scenario) -> Road:
        def surface(name: str) -> Surface:
            return Surface.from_params(config.surfaces[name])

        after = surface(scenario.surface_after) if scenario.surface_after else None
        return cls(
            surface(scenario.surface_left),
            surface(scenario.surface_right),
            after,
            scenario.surface_change_x_m,
            scenario.bump_height_m,
            scenario.bump_position_m,
        )

    @cached_property
    def max_slope(self) -> float:
        """The steepest small-slip slope k (C1 C2 - C3) of any surface on this road."""
        return max(s.slope_at_zero() for s in (self.left, self.right, self.after) if s is not None)

    def as_array(self) -> np.ndarray:
        """The kernel's road layout (:data:`.kernel.ROAD`)."""

        def surface(s: Surface | None) -> np.ndarray:
            if s is None:  # no change of surface: never read
                return np.zeros(kernel.SURFACE.size)
            return kernel.SURFACE.pack(
                {"SCALE": s.scale, "C1": s.c1, "C2": s.c2, "C3": s.c3, "C4": s.c4}
            )

        return kernel.ROAD.pack(
            {
                "LEFT": surface(self.left),
                "RIGHT": surface(self.right),
                "AFTER": surface(self.after),
                "HAS_AFTER": 1.0 if self.after is not None else 0.0,
                "CHANGE_X": self.change_x_m,
                "BUMP_HEIGHT": self.bump_height_m,
                "BUMP_X": self.bump_position_m,
                "MAX_SLOPE": self.max_slope,
            }
        )

    def surface_at(self, wheel: int, x_m: float) -> Surface:
        if self.after is not None and x_m >= self.change_x_m:
            return self.after
        return self.left if wheel % 2 == 0 else self.right


def plant_parameters(config: Config, half_car: bool) -> dict:
    """The values of the kernel's parameters (:data:`.kernel.PARAMETERS`) by name."""
    v, t, s, a = config.vehicle, config.tyre, config.suspension, config.actuator
    positions = v.wheel_positions()
    return {
        "M": v.mass_kg,
        "G": v.gravity_mps2,
        "H": v.cg_height_m,
        "LF": v.cg_to_front_axle_m,
        "LR": v.cg_to_rear_axle_m,
        "L": v.wheelbase_m,
        "TW": v.track_width_m,
        "IZZ": v.yaw_inertia_kgm2,
        "IYY": v.pitch_inertia_kgm2,
        "IW": v.wheel_inertia_kgm2,
        "RW": v.wheel_radius_m,
        "MS": v.sprung_mass_kg,
        "MUF": v.unsprung_mass_front_kg,
        "MUR": v.unsprung_mass_rear_kg,
        "DRAG": v.drag_coefficient_ns2pm2,
        "FROLL": v.rolling_resistance,
        "KY": t.lateral_force_factor,
        "VEPS": t.min_slip_speed_mps,
        "CAF": t.cornering_stiffness_front_npr,
        "CAR": t.cornering_stiffness_rear_npr,
        "KSF": s.stiffness_front_npm,
        "KSR": s.stiffness_rear_npm,
        "CSF": s.damping_front_nspm,
        "CSR": s.damping_rear_nspm,
        "KTF": s.tyre_stiffness_front_npm,
        "KTR": s.tyre_stiffness_rear_npm,
        "TAU_LT": s.load_transfer_filter_s,
        "ROLL_F": s.front_roll_share,
        "TAU_B": a.time_constant_s,
        "RATE_B": a.rate_limit_nmps,
        "TMAX": a.max_torque_nm,
        # static axle loads m g l_r / L and m g l_f / L (Eq. 25 at a_x = 0)
        "STATIC_F": v.mass_kg * v.gravity_mps2 * v.cg_to_rear_axle_m / v.wheelbase_m,
        "STATIC_R": v.mass_kg * v.gravity_mps2 * v.cg_to_front_axle_m / v.wheelbase_m,
        "MAX_SUBSTEP": config.sim.max_substep_s,
        "STIFFNESS": config.sim.stiffness_step_factor,
        "HEUN": float(config.sim.integrator == "heun"),
        "HALF_CAR": float(half_car),
        "LINEAR": float(t.lateral_model == "linear"),
        "WHEEL_X": [xi for xi, _ in positions],
        "WHEEL_Y": [yi for _, yi in positions],
        "LOAD_SENS": float(t.load_sensitivity),
        "FZ0": t.nominal_load_n,
        "PKY2": t.stiffness_peak_load_ratio,
        "PDY2": t.friction_load_slope,
        "SIGMA_X": t.relaxation_length_x_m,
        "SIGMA_Y": t.relaxation_length_y_m,
        "V_LOW": t.relaxation_fade_speed_mps,
        "COMPLIANCE": s.front_compliance_steer_radpn,
        "TAU_C": s.compliance_steer_lag_s,
    }


class VehicleModel:
    """The plant's equations: ``derivative(state, brake_command_nm, steer_rad)`` and ``advance``.

    Parameters by name from the configuration, packed once into the kernel's arrays
    (:mod:`.kernel`, where the equations are); states and commands are lists of floats."""

    def __init__(self, config: Config, road: Road, suspension_model: str | None = None):
        v, t, s, a = config.vehicle, config.tyre, config.suspension, config.actuator
        self.half_car = (suspension_model or s.model) == "half_car"
        self.positions = v.wheel_positions()
        self.rw, self.v_eps = v.wheel_radius_m, t.min_slip_speed_mps
        self.t_max = a.max_torque_nm
        self.parameters = kernel.PARAMETERS.pack(plant_parameters(config, self.half_car))
        self.road_array = road.as_array()
        self._loads = np.empty(4)
        self._slip = np.empty(4)
        self._last_state: tuple[list[float], np.ndarray] | None = None  # advance_diagnosed's
        kernel.warm_up()

    # ------------------------------------------------------------------ loads
    def normal_loads(self, y: Sequence[float]) -> tuple[float, float, float, float]:
        """F_z of FL, FR, RL, RR (N), never negative (a lifted wheel carries nothing)."""
        kernel.normal_loads(
            np.asarray(y, dtype=np.float64), self.parameters, self.road_array, self._loads
        )
        fl, fr, rl, rr = self._loads.tolist()
        return fl, fr, rl, rr

    # ------------------------------------------------------------- derivative
    def derivative(
        self,
        y: Sequence[float],
        brake_command_nm: Sequence[float],
        steer_rad: float,
        out_forces: list | None = None,
    ) -> list[float]:
        """dy/dt.  ``brake_command_nm`` is already saturated to [0, T_b]; ``steer_rad`` is the
        front road-wheel angle delta = delta_driver + delta_correction.  If ``out_forces`` is
        a list, the wheel-frame (F_x, F_y) of each tyre and the body (a_x, a_y) are appended."""
        dy = np.empty(STATE_SIZE)
        forces = np.empty((kernel.FORCE_ROWS, 2))
        kernel.derivative(
            np.asarray(y, dtype=np.float64),
            np.asarray(brake_command_nm, dtype=np.float64),
            float(steer_rad),
            self.parameters,
            self.road_array,
            dy,
            forces,
        )
        if out_forces is not None:
            out_forces.extend(tuple(row) for row in forces.tolist())
        return dy.tolist()

    # ------------------------------------------------------------- integrate
    def substeps(self, y: Sequence[float], period_s: float) -> int:
        """How many substeps ``period_s`` needs at this state for stable wheel spin."""
        return int(
            kernel.substeps(
                np.asarray(y, dtype=np.float64), period_s, self.parameters, self.road_array
            )
        )

    def advance(
        self,
        y: Sequence[float],
        brake_command_nm: Sequence[float],
        steer_rad: float,
        period_s: float,
    ) -> list[float]:
        """Integrate from t to t + period_s with the inputs held (zero-order hold)."""
        t_max = self.t_max
        command = np.array([min(max(float(c), 0.0), t_max) for c in brake_command_nm])
        return kernel.advance(
            np.asarray(y, dtype=np.float64),
            command,
            float(steer_rad),
            period_s,
            self.parameters,
            self.road_array,
        ).tolist()

    def advance_diagnosed(
        self,
        y: Sequence[float],
        brake_command_nm: Sequence[float],
        steer_rad: float,
        period_s: float,
    ) -> tuple[list[float], tuple[float, float, float, float], list[float]]:
        """:meth:`advance`, and the new state's :meth:`normal_loads` and
        :meth:`true_slip` at ``steer_rad``, in one call (the same numbers).  The
        state list this returned last is not converted again (states are replaced,
        never changed in place)."""
        last = self._last_state
        y_array = last[1] if last is not None and last[0] is y else np.asarray(y, np.float64)
        y_new = kernel.advance_diagnosed(
            y_array,
            np.asarray(brake_command_nm, dtype=np.float64),
            float(steer_rad),
            period_s,
            self.parameters,
            self.road_array,
            self.t_max,
            self._loads,
            self._slip,
        )
        fl, fr, rl, rr = self._loads.tolist()
        state = y_new.tolist()
        self._last_state = (state, y_new)
        return state, (fl, fr, rl, rr), self._slip.tolist()

    # --------------------------------------------------------------- helpers
    def initial_state(
        self, speed_mps: float, lateral_mps: float = 0.0, yaw_rate_rps: float = 0.0
    ) -> list[float]:
        """Rolling freely at the given body velocities, loads and suspension at equilibrium."""
        y = [0.0] * STATE_SIZE
        y[VX], y[VY], y[R] = speed_mps, lateral_mps, yaw_rate_rps
        for i, (_, yi) in enumerate(self.positions):
            y[OMEGA + i] = (speed_mps - yaw_rate_rps * yi) / self.rw
        y[AY_F] = speed_mps * yaw_rate_rps  # steady turn: a_y = v r
        return self.steady_slip_state(y, 0.0)

    def steady_slip_state(self, y: Sequence[float], steer_rad: float) -> list[float]:
        """``y`` with the transient slips (``SLIP_X``, ``SLIP_Y``) at their steady state, the
        slips of the wheels' motion at road-wheel angle ``steer_rad`` (plus ``DELTA_C``): the
        tyre forces are then those of the tyre without relaxation."""
        slips = np.empty((4, 2))
        kernel.instant_slips(
            np.asarray(y, dtype=np.float64), float(steer_rad), self.parameters, slips
        )
        y = list(y)
        y[SLIP_X : SLIP_X + 4] = slips[:, 0].tolist()
        y[SLIP_Y : SLIP_Y + 4] = slips[:, 1].tolist()
        return y

    def hold_speed(self, y: Sequence[float], speed_mps: float) -> list[float]:
        """The speed governor of the turn settling and the circular test (docs/model.md
        section 8.1): ``y`` with v_x, v_y and the wheel spins scaled by V / |v|, so that the
        speed is ``speed_mps`` and the sideslip and every slip are kept, and the lagged a_x
        zeroed.  It stands for the drive torque the model has not: a car held at constant
        speed has no net longitudinal ground force, hence no pitch load transfer."""
        y = list(y)
        scale = speed_mps / math.hypot(y[VX], y[VY])
        y[VX] *= scale
        y[VY] *= scale
        for i in range(4):
            y[OMEGA + i] *= scale
        y[AX_F] = 0.0
        return y

    def true_slip(self, y: Sequence[float], steer_rad: float) -> list[float]:
        """Longitudinal slip s_x of each wheel (the physics' own value, for diagnostics)."""
        kernel.true_slip(
            np.asarray(y, dtype=np.float64), float(steer_rad), self.parameters, self._slip
        )
        return self._slip.tolist()
