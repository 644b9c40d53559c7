"""Which run a node belongs to, and the checks that keep two graphs apart.

A graph is the nodes of one namespace on one ROS domain.  Before step 0:

1. Every node looks at the ROS graph (after ``discovery_settle_s`` of discovery) and
   refuses to start when a node of its own name already runs in its namespace, or
   when another node already publishes one of its outputs: two graphs started in
   one namespace never mix, and a stray node of a dead run cannot join a new one.
2. The plant offers the run on ``diagnostics/run_config`` (reliable,
   transient-local): a fresh run id, the scenario, the mode, every physics and
   controller parameter and their SHA-256.  The plant's parameters are the run's
   truth.
3. Every other node takes the offer.  A parameter the node was given explicitly
   (its value differs from the package default) that differs from the plant's makes
   it refuse, naming the keys (exit status 2); otherwise it adopts the plant's
   values (and sets its own ROS parameters to them, so ``ros2 param get`` tells the
   truth).  Two offers (two plants) make it refuse.
4. Each node answers on ``diagnostics/ready`` with the run id: ready, or refused with
   the reason.  The plant counts only answers carrying its run id and stops at once
   on a refusal.

During the run every lockstep node checks now and then that each of its inputs still
has exactly one publisher; a second one voids the run (exit status 1).
"""

from __future__ import annotations

import json
import os
import time
import uuid
from dataclasses import dataclass

from ...errors import BadInput, RunFailed
from ...model.params import Config, load_config
from ...shutdown import check as check_stop
from . import contract as c
from .lockstep import READY_TOPIC, Inbox, deliver_all

#: wall time a node listens to the ROS graph before it decides it is alone; DDS
#: discovery on one host takes a few milliseconds to a few hundred
DISCOVERY_SETTLE_S = float(os.environ.get("ABGS_DISCOVERY_SETTLE_S", "0.5"))

#: keys that describe one node, not the run: never compared
NODE_LOCAL_PREFIXES = (
    "plant.",
    "recorder.",
    "steering_controller.",
    "slip_controller.",
    "use_sim_time",
)


def where(node) -> str:
    """``namespace /x on ROS_DOMAIN_ID 7``: where a graph lives, for messages."""
    return (
        f"namespace {node.get_namespace()} on ROS_DOMAIN_ID {os.environ.get('ROS_DOMAIN_ID', '0')}"
    )


def json_string(payload: dict):
    """A std_msgs/String of ``payload`` as JSON, padded with spaces to a CDR length that
    is a multiple of 4: a reader in the publisher's process gets the bytes padded to that
    length, one in another process unpadded, and a bag (and its replay) should hold the
    same bytes whatever the layout."""
    msg = c.message_class(c.STRING)()
    text = json.dumps(payload)
    # header 4 + length 4 + the UTF-8 text + its NUL
    msg.data = text + " " * (-(9 + len(text.encode())) % 4)
    return msg


def check_alone(node, outputs, settle_s: float = DISCOVERY_SETTLE_S) -> None:
    """RunFailed when this node's name or one of its ``outputs`` is taken here."""
    time.sleep(settle_s)
    check_no_twin(node)
    for topic in outputs:
        name = node.resolve_topic_name(topic)
        count = node.count_publishers(name)
        if count > 0:
            raise RunFailed(
                f"{name} already has {count} publisher(s) in {where(node)} (a graph "
                "running there, or a stray node of an earlier run): stop it, or "
                "use another namespace or domain"
            )


#: how long a node that already passed its start-up check (check_alone) tolerates a
#: node of its own name before it gives up its run: a newcomer sees it within its own
#: discovery settle and refuses, so the node that was there first keeps its run
TWIN_GRACE_S = float(os.environ.get("ABGS_TWIN_GRACE_S", str(max(5.0, 4 * DISCOVERY_SETTLE_S))))


def _twin_error(node) -> RunFailed:
    return RunFailed(
        f"another node {node.get_fully_qualified_name()} is running in "
        f"{where(node)}: stop it, or start this graph in another namespace "
        "(--ros-args -r __ns:=/name) or domain"
    )


def _has_twin(node) -> bool:
    me = (node.get_name(), node.get_namespace())
    return sum(1 for entry in node.get_node_names_and_namespaces() if tuple(entry) == me) > 1


def check_no_twin(node) -> None:
    """RunFailed when another node of this node's name runs in its namespace: a node
    that is starting refuses at once."""
    if _has_twin(node):
        raise _twin_error(node)


class TwinWatch:
    """A node of this node's name, seen while this one waits for step 0 (checked again
    and again: discovery of a node started elsewhere may take longer than one look).

    The node that was there first keeps its run: a twin that stays longer than
    ``grace_s`` (it did not see this one and refuse) makes this one give up too, since
    two graphs in one namespace must never step.  A twin with publishers on this graph's
    topics is caught at once by the publisher counts, whatever the grace."""

    def __init__(self, node, grace_s: float | None = None):
        self.node = node
        self.grace_s = TWIN_GRACE_S if grace_s is None else grace_s
        self._since: float | None = None

    def check(self) -> None:
        if not _has_twin(self.node):
            self._since = None
            return
        now = time.monotonic()
        if self._since is None:
            self._since = now
        if now - self._since >= self.grace_s:
            raise _twin_error(self.node)


def check_outputs_alone(node, publishers: dict) -> None:
    """RunFailed when a topic this node publishes has a second publisher (a node of
    another graph that started while this one waited)."""
    crowded = {name: node.count_publishers(node.resolve_topic_name(name)) for name in publishers}
    crowded = {name: n for name, n in crowded.items() if n > 1}
    if crowded:
        name, n = next(iter(crowded.items()))
        raise RunFailed(
            f"{name} has {n} publishers in {where(node)}: another graph is "
            "starting there; stop it, or use another namespace or domain"
        )


class ReadyBoard:
    """The answers on diagnostics/ready, per run id."""

    def __init__(self, node):
        self.node = node
        self.publisher = node.create_publisher(
            c.message_class(c.STRING), READY_TOPIC.name, c.status_qos()
        )
        self.inbox = Inbox(node, (), status=(READY_TOPIC,))
        self._seen: list = []

    def announce(self, run_id: str, error: str | None = None) -> None:
        payload = {"node": self.node.get_name(), "run_id": run_id, "ready": error is None}
        if error is not None:
            payload["error"] = error
        self.publisher.publish(json_string(payload))

    def refuse(self, run_id: str, error: str) -> None:
        """Say why, and make sure the plant heard it before this node leaves."""
        self.announce(run_id, error)
        deliver_all([self.publisher], 2.0)

    def collect(self, run_id: str) -> tuple[set[str], dict[str, str]]:
        """(nodes ready for ``run_id``, {node: reason} of those that refused it)."""
        self.inbox.poll()
        ready, refused = set(), {}
        queue = self.inbox.queues[READY_TOPIC.name]
        while queue:
            try:
                self._seen.append(json.loads(queue.popleft().data))
            except ValueError:
                continue
        for payload in self._seen:
            if not isinstance(payload, dict) or payload.get("run_id") != run_id:
                continue
            name = str(payload.get("node"))
            if payload.get("ready") is True:
                ready.add(name)
            else:
                refused[name] = str(payload.get("error", "refused"))
        return ready, refused


def run_parameters(config: Config, scenario: str, mode: str) -> dict:
    """What the plant offers: every validated parameter plus the run's scenario and mode."""
    return {**config.flat, "run.scenario": scenario, "run.mode": mode}


#: the nodes a plant waits for by default (plant.wait_for), and those an offer without
#: the list names
AWAITED = ("recorder", "slip_controller", "steering_controller")


def awaited(offer: dict) -> set[str]:
    """The nodes the run's step 0 waits for, the plant among them: the readers every
    node must have matched before it is ready (a recorder the plant does not wait for
    may come or not)."""
    return {"plant", *offer.get("wait_for", AWAITED)}


def readers_to_match(topics, nodes: set[str]) -> dict[str, int]:
    """Readers each of ``topics`` must have matched before its publisher is ready: its
    consumers in the schedule and the recorder, those of them among ``nodes`` (the
    nodes the run waits for)."""
    recorder = 1 if "recorder" in nodes else 0
    return {
        name: sum(1 for n in c.CONSUMERS.get(name, ()) if n in nodes) + recorder for name in topics
    }


class RunOffer:
    """The plant's side: publish the offer, wait for the answers."""

    def __init__(self, node, config: Config, scenario: str, mode: str, wait_for=AWAITED):
        self.run_id = uuid.uuid4().hex[:12]
        self.payload = {
            "run_id": self.run_id,
            "plant": node.get_fully_qualified_name(),
            "scenario": scenario,
            "mode": mode,
            "wait_for": sorted(wait_for),
            "parameters_sha256": config.sha256(),
            "parameters": run_parameters(config, scenario, mode),
        }
        self.publisher = node.create_publisher(
            c.message_class(c.STRING), c.RUN_CONFIG.name, c.status_qos()
        )
        self.board = ReadyBoard(node)
        self.node = node

    def publish(self) -> None:
        self.publisher.publish(json_string(self.payload))

    def answers(self) -> set[str]:
        """Nodes ready for this run; RunFailed as soon as one refused it."""
        ready, refused = self.board.collect(self.run_id)
        if refused:
            name, reason = next(iter(refused.items()))
            raise RunFailed(f"{name} refused the run: {reason}")
        return ready


@dataclass
class Membership:
    """A node's place in one run: the plant's offer, the adopted configuration."""

    run_id: str
    offer: dict
    config: Config
    board: ReadyBoard
    scenario: str
    mode: str
    offers: Inbox  # keeps the plant's offer matched: its publisher count tells the plant lives

    def ready(self) -> None:
        self.board.announce(self.run_id)

    def check(self) -> None:
        """RunFailed when the run is off before step 0: a peer refused it, or the plant left."""
        _, refused = self.board.collect(self.run_id)
        if refused:
            name, reason = next(iter(refused.items()))
            raise RunFailed(f"{name} refused run {self.run_id}: {reason}")
        if self.offers.publisher_counts()[c.RUN_CONFIG.name] == 0:
            raise RunFailed(f"the plant of run {self.run_id} ({self.offer['plant']}) left")


def differences(own: dict, defaults: dict, theirs: dict) -> list[str]:
    """Keys set on this node (not at their default) whose value differs from the plant's."""
    out = []
    for key in sorted(own):
        if key.startswith(NODE_LOCAL_PREFIXES) or key not in theirs:
            continue
        mine = own[key]
        if key in defaults and mine == defaults[key]:
            continue  # not given to this node: adopted silently
        if not _same(mine, theirs[key]):
            out.append(f"{key} = {mine!r} here, {theirs[key]!r} in the plant")
    return out


def _same(a, b) -> bool:
    if isinstance(a, (int, float)) and isinstance(b, (int, float)) and not isinstance(a, bool):
        return float(a) == float(b)
    return a == b


def join_run(
    node, own: dict, defaults: dict, timeout_s: float, settle_s: float = DISCOVERY_SETTLE_S
) -> Membership:
    """Wait for the plant's offer and take it (see the module docstring).

    ``own`` are this node's declared values (parameters and run keys), ``defaults``
    the package's.  After the first offer it listens ``settle_s`` more for a second
    plant.  BadInput when given parameters differ; RunFailed when there is no plant
    or more than one."""
    board = ReadyBoard(node)
    inbox = Inbox(node, (), status=(c.RUN_CONFIG,))
    queue = inbox.queues[c.RUN_CONFIG.name]
    offers: dict[str, dict] = {}
    deadline = time.monotonic() + timeout_s
    first_at = None
    while first_at is None or time.monotonic() < first_at + settle_s:
        check_stop()
        inbox.poll()
        while queue:
            try:
                payload = json.loads(queue.popleft().data)
                offers[str(payload["run_id"])] = payload
            except (ValueError, KeyError, TypeError):
                continue
        if offers and first_at is None:
            first_at = time.monotonic()
        if first_at is None and time.monotonic() > deadline:
            raise RunFailed(f"no plant offered a run in {where(node)} within {timeout_s:g} s")
        if first_at is None or settle_s > 0:
            time.sleep(0.01)
    plants = inbox.publisher_counts()[c.RUN_CONFIG.name]
    if len(offers) > 1 or plants > 1:
        raise RunFailed(
            f"{max(len(offers), plants)} plants offer a run in {where(node)} "
            f"(run ids {', '.join(sorted(offers))}): one graph per namespace"
        )
    offer = next(iter(offers.values()))
    theirs = offer["parameters"]
    diff = differences(own, defaults, theirs)
    if diff:
        text = (
            f"parameters differ from the plant's ({offer['plant']}): "
            + "; ".join(diff[:6])
            + (f"; and {len(diff) - 6} more" if len(diff) > 6 else "")
            + ". Give this node the plant's values, or none (it adopts the plant's)"
        )
        board.refuse(offer["run_id"], text)
        raise BadInput(text)
    try:
        config = load_config(flat=theirs)
    except BadInput as exc:
        board.refuse(offer["run_id"], str(exc))
        raise
    _adopt_parameters(node, theirs)
    # a node started by hand says which run it is in (and a test can tell a node that
    # joined from one still waiting for a plant)
    node.get_logger().info(f"joined run {offer['run_id']} of {offer['plant']}")
    return Membership(
        offer["run_id"], offer, config, board, theirs["run.scenario"], theirs["run.mode"], inbox
    )


def _adopt_parameters(node, values: dict) -> None:
    """Set this node's declared parameters to the run's values (best effort: a key
    declared with another type keeps its declared value; the run uses ``values``)."""
    from rclpy.parameter import Parameter

    params = [Parameter(k, value=v) for k, v in values.items() if node.has_parameter(k)]
    for param in params:
        try:
            node.set_parameters([param])
        except Exception:  # noqa: BLE001 - rclpy raises several types for a type mismatch
            continue


def check_inputs(inbox: Inbox, names, node) -> None:
    """RunFailed when one of ``names`` has more than one publisher (another graph or a
    stray node is talking on it: the run would mix their messages with ours)."""
    counts = inbox.publisher_counts()
    crowded = {n: counts[n] for n in names if counts.get(n, 0) > 1}
    if crowded:
        listing = ", ".join(f"{n} has {k}" for n, k in crowded.items())
        raise RunFailed(
            f"more than one publisher in {where(node)}: {listing} (expected 1; "
            "another graph or a stray node): the run is void"
        )
