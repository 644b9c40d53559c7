"""The lockstep schedule is the one both engines run: check its promises as data."""

from abgs_ros.model.params import load_config
from abgs_ros.ros.transport import contract as c
from abgs_ros.ros.transport.messages import CODECS, controller_messages
from abgs_ros.sim import schedule as sched
from abgs_ros.sim.plant import PlantSession


def test_every_current_input_was_written_earlier_in_the_same_step():
    written = set()
    for stage in sched.STAGES:
        for i in stage.inputs:
            if i.lag == 0:
                assert i.topic in written, (stage.node, i.topic)
        written |= set(stage.outputs)


def test_the_controllers_compute_in_parallel():
    """No controller reads another controller's output of the same step, so both can
    start as soon as the plant's sensors are out (two message hops per step)."""
    controllers = {s.node for s in sched.CONTROLLER_STAGES}
    for stage in sched.CONTROLLER_STAGES:
        for i in stage.current:
            assert c.PRODUCERS[i] not in controllers, (stage.node, i)


def test_the_contract_follows_the_schedule():
    for name, node in c.PRODUCERS.items():
        assert c.BY_NAME[name].publisher == node
    assert set(c.CONSUMERS[sched.BRAKE_TORQUE]) == {"plant", "steering_controller"}
    assert set(CODECS) == set(c.PRODUCERS)


def test_the_plant_publishes_the_sense_stage_in_its_order():
    config = load_config()
    sensors = PlantSession(config, "straight_dry").sensors()
    assert tuple(controller_messages(sensors, 1_000_000)) == sched.SENSE.outputs


def test_lagged_inputs_read_the_step_before():
    values = sched.StepValues()
    seen = []
    stage = sched.Stage(
        "probe", (sched.Input("x"), sched.Input("y", lag=1, before_start=-1)), ("z",)
    )
    probe = sched.Stepper(stage, lambda got: seen.append(dict(got)) or {"z": 0})
    for k in range(3):
        values.begin({"x": k, "y": 10 * k})
        values.run(probe)
    assert seen == [{"x": 0, "y": -1}, {"x": 1, "y": 0}, {"x": 2, "y": 10}]
