"""PNG figures of one or more runs: the paper's Fig. 8-13 and the controller's inner signals.

Every figure function takes a list of :class:`RunData` (overlaid, one colour per run)
or a single run, and returns a :class:`matplotlib.figure.Figure` built without
pyplot (no global state, no display: the Agg canvas only), so a caller can add
reference lines to ``fig.axes`` before :func:`save`.

Figures (file names used by ``abgs report`` and ``scripts/reproduce.py``):

=====================  ===============================================================
``fig08_motion``       distance travelled, speed and acceleration against time (Fig. 8)
``fig09_braking``      speed, deceleration and braking force against time (Fig. 9/10)
``fig11_sprung``       sprung-mass heave velocity and displacement (Fig. 11)
``fig12_unsprung``     unsprung-mass velocity and displacement, both axles (Fig. 12)
``fig13_steering``     steering correction, road-wheel and steering-wheel angle (Fig. 13)
``slip``               per-wheel slip against the controller's target
``brake_torque``       per-wheel driver request, commanded and applied brake torque
``path``               X-Y path with the driver's intended path, and the deviation
=====================  ===============================================================

This module is the public face; the figures live in one module per kind:

=======================  ===========================================================
:mod:`.figures_common`   :class:`RunData`, :func:`new_figure`, :func:`save`, style
:mod:`.figures_time`     the panels against time (Fig. 8-13, slip, brake torque)
:mod:`.figures_path`     the X-Y path against the intended path
:mod:`.figures_compare`  the bar charts of ``abgs compare``
=======================  ===========================================================
"""

from __future__ import annotations

from .figures_common import (
    DPI,
    MODE_COLOURS,
    RUN_COLOURS,
    STYLE,
    WHEEL_NAMES,
    WHEELS,
    RunData,
    colour_of,
    new_figure,
    save,
    thin,
)
from .figures_compare import compare_figures
from .figures_path import fig_path, intended_path
from .figures_time import (
    fig_braking,
    fig_motion,
    fig_slip,
    fig_steering,
    fig_suspension,
    fig_torque,
    steering_peak,
)

__all__ = [
    "DPI",
    "MODE_COLOURS",
    "RUN_COLOURS",
    "STYLE",
    "WHEEL_NAMES",
    "WHEELS",
    "RunData",
    "colour_of",
    "compare_figures",
    "fig_braking",
    "fig_motion",
    "fig_path",
    "fig_slip",
    "fig_steering",
    "fig_suspension",
    "fig_torque",
    "intended_path",
    "new_figure",
    "save",
    "steering_peak",
    "thin",
]
