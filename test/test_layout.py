"""The kernels' array layouts (abgs_ros/model/layout.py): every slot declared once, every
index in range, every name packed, and the generated constants what numba compiles in."""

import dis
import math
from pathlib import Path

import numpy as np
import pytest

from abgs_ros import jit
from abgs_ros.control import slip_kernel
from abgs_ros.control.estimator import CurveFits
from abgs_ros.control.modes import Mode
from abgs_ros.control.slip import SlipController, controller_parameters
from abgs_ros.model import kernel
from abgs_ros.model.layout import Layout, Slots
from abgs_ros.model.params import load_config
from abgs_ros.model.vehicle import Road, VehicleModel, plant_parameters

MODULES = (kernel, slip_kernel)
LAYOUTS = [
    (m, name) for m in MODULES for name, value in vars(m).items() if isinstance(value, Layout)
]


@pytest.fixture(scope="module")
def config():
    return load_config()


def test_the_kernels_declare_their_layouts():
    names = {name for _, name in LAYOUTS}
    assert {"STATE", "PARAMETERS", "SURFACE", "ROAD"} <= names
    assert {"CONFIG", "WHEEL_STATE", "SCALAR_STATE", "TWIST"} <= names
    sizes = {
        "STATE_SIZE": kernel.STATE,
        "P_SIZE": kernel.PARAMETERS,
        "ROAD_SIZE": kernel.ROAD,
        "SURFACE_SIZE": kernel.SURFACE,
    }
    assert {k: getattr(kernel, k) for k in sizes} == {k: v.size for k, v in sizes.items()}
    sk = slip_kernel
    sizes_read = (sk.CONFIG.size, sk.WHEEL_STATE.size, sk.SCALAR_STATE.size)
    assert sizes_read == (sk.C_SIZE, sk.W_ROWS, sk.G_SIZE)


@pytest.mark.parametrize("module, name", LAYOUTS, ids=[f"{m.__name__}.{n}" for m, n in LAYOUTS])
def test_every_slot_is_declared_once_and_in_range(module, name):
    layout = getattr(module, name)
    assert len(set(layout.names)) == len(layout.names), "a name declared twice"
    covered = np.zeros(layout.size, dtype=int)
    for field in layout.names:
        index = getattr(module, layout.prefix + field)  # the constant the kernels read
        size = layout.sizes[field]
        assert type(index) is int and index == layout.offsets[field]
        assert index >= 0 and index + size <= layout.size, f"{layout.prefix}{field} out of range"
        covered[index : index + size] += 1
    assert covered.tolist() == [1] * layout.size, "slots shared or skipped"


def test_a_name_declared_twice_is_refused():
    with pytest.raises(ValueError, match="declared twice"):
        Layout("P_", ("M", "G", "M"))
    namespace: dict = {}
    slots = Slots(namespace)
    namespace["P_M"], namespace["P_G"] = slots.take(2)
    namespace["P_M"] = slots.block(4)  # the same name again: its first slot has no name
    with pytest.raises(ValueError):
        slots.layout("P_")
    namespace = {}
    slots = Slots(namespace)
    namespace["P_M"], namespace["Q_G"] = slots.take(2)  # not of this layout
    with pytest.raises(ValueError):
        slots.layout("P_")


def test_slots_give_consecutive_indices():
    namespace: dict = {"BEFORE": 7}
    slots = Slots(namespace)
    namespace["slots"] = slots
    namespace["P_A"], namespace["P_B"] = slots.take(2)
    namespace["P_W"] = slots.block(4)
    namespace["P_C"] = slots.block(1)
    layout = slots.layout("P_")
    assert layout.names == ("A", "B", "W", "C")
    assert layout.constants() == {"P_A": 0, "P_B": 1, "P_W": 2, "P_C": 6}
    assert layout.size == 7 and layout.slot("W") == slice(2, 6)


def test_packing_refuses_a_missing_or_unknown_name():
    layout = Layout("P_", ("A", ("W", 2)))
    assert layout.pack({"A": 1.0, "W": [2.0, 3.0]}).tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(KeyError, match="missing"):
        layout.pack({"W": [2.0, 3.0]})
    with pytest.raises(KeyError, match="unknown"):
        layout.pack({"A": 1.0, "W": [2.0, 3.0], "B": 4.0})
    with pytest.raises(ValueError):
        layout.pack({"A": 1.0, "W": [2.0]})
    with pytest.raises(ValueError):
        layout.pack({"A": 1.0, "W": 2.0})


@pytest.mark.parametrize("half_car", [False, True])
def test_the_plant_packs_every_parameter(config, half_car):
    assert set(plant_parameters(config, half_car)) == set(kernel.PARAMETERS.names)
    road = Road.for_scenario(config, config.scenario("split_mu"))
    model = VehicleModel(config, road, "half_car" if half_car else "quasi_static")
    assert model.parameters.shape == (kernel.P_SIZE,) and np.isfinite(model.parameters).all()
    assert model.parameters[kernel.P_HALF_CAR] == float(half_car)
    assert model.parameters[kernel.P_WHEEL_Y : kernel.P_WHEEL_Y + 4].tolist() == [
        yi for _, yi in config.vehicle.wheel_positions()
    ]
    assert road.as_array().shape == (kernel.ROAD_SIZE,)
    assert road.as_array()[kernel.R_RIGHT + kernel.S_C1] == road.right.c1


@pytest.mark.parametrize("mode", ["abs", "integrated"])
def test_the_slip_controller_packs_every_parameter(config, mode):
    values = controller_parameters(config, Mode(mode), CurveFits(config))
    assert set(values) == set(slip_kernel.CONFIG.names)
    vector = SlipController(config, mode).config_vector
    assert vector.shape == (slip_kernel.C_SIZE,) and np.isfinite(vector).all()
    assert vector[slip_kernel.C_INTEGRATED] == float(mode == "integrated")


def _globals_read(function):
    return {i.argval for i in dis.get_instructions(function) if i.opname == "LOAD_GLOBAL"}


@pytest.mark.parametrize("module", MODULES, ids=[m.__name__ for m in MODULES])
def test_every_global_a_kernel_reads_is_defined(module):
    """A constant renamed in a declaration but not where a kernel reads it fails here,
    not only when numba compiles (or, interpreted, when that line first runs)."""
    import builtins

    for name, value in vars(module).items():
        function = getattr(value, "py_func", value)
        if callable(function) and getattr(function, "__module__", None) == module.__name__:
            missing = {
                g
                for g in _globals_read(function)
                if g not in vars(module) and not hasattr(builtins, g)
            }
            assert not missing, f"{name} reads undefined {missing}"


def test_numba_compiles_the_generated_constants_in():
    """numba freezes a global int when it compiles: the compiled kernels read the slots
    the layouts name (each slot holds its own index + 0.5 here, so any mix-up shows)."""
    c = np.arange(slip_kernel.C_SIZE) + 0.5
    c[slip_kernel.C_HAS_REFERENCE] = 0.0  # unscheduled: the reference gains as they are
    out = np.zeros((slip_kernel.W_ROWS, 1))
    slip_kernel.scheduled_gains(c, 10.0, 0.0, out, 0)
    assert [out[slip_kernel.W_KP, 0], out[slip_kernel.W_KI, 0], out[slip_kernel.W_KD, 0]] == [
        slip_kernel.C_KP + 0.5,
        slip_kernel.C_KI + 0.5,
        slip_kernel.C_KD + 0.5,
    ]
    road = np.arange(kernel.ROAD_SIZE) + 0.5
    assert kernel.height_at(road, math.inf) == kernel.R_BUMP_HEIGHT + 0.5
    assert kernel.surface_offset(road, 1, -math.inf) == kernel.R_RIGHT
    if jit.JIT:
        assert slip_kernel.scheduled_gains.signatures and kernel.height_at.signatures
    assert "model/layout.py" in jit.KERNEL_SOURCES  # it makes the constants: it keys the cache


def test_the_slip_step_takes_arrays_and_refuses_short_inputs(config):
    controller = SlipController(config, "integrated")
    imu, ground = (0.0, 0.0, 0.0), (25.0, 0.0)
    slip, torque = controller.step([80.0] * 4, imu, ground, [500.0] * 4, 0.0)
    assert len(slip) == len(torque) == 4
    with pytest.raises(ValueError):
        controller.step([80.0] * 3, imu, ground, [500.0] * 4, 0.0)
    with pytest.raises(ValueError):
        controller.step([80.0] * 4, imu, ground, [500.0] * 3, 0.0)
    with pytest.raises((ValueError, IndexError)):
        controller.step([80.0] * 4, (0.0, 0.0), ground, [500.0] * 4, 0.0)


def test_the_launch_file_loads_every_config_file():
    """launch/abgs.launch.py keeps its own list (it must not import the package); it is
    the loader's, or the launched nodes would miss a section's keys."""
    import ast

    from abgs_ros.model.params import CONFIG_FILES

    source = (Path(__file__).resolve().parents[1] / "launch" / "abgs.launch.py").read_text()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", "") == "CONFIG_FILES":
            assert ast.literal_eval(node.value) == CONFIG_FILES
            return
    raise AssertionError("no CONFIG_FILES in the launch file")
