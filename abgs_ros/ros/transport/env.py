"""Process environment for ROS 2 nodes: keep DDS discovery on this host.

Everything here is plain ``os``/``sys``; importing this module does not import
rclpy, so it can run before ``rclpy.init()`` (the discovery range is read then).

* :func:`ensure_localhost_discovery` sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``
  unless the user chose a discovery setup of their own (docs/design.md section 7).
* :func:`ensure_transport_defaults` sets the Fast DDS settings the nodes run with
  unless the user chose their own (docs/design.md section 12).
* :func:`node_environment` builds the environment for a child node process
  (start it with :func:`node_command`, i.e. this interpreter, ``sys.executable``).
* ``python -m abgs_ros.ros.transport.env lo-up`` brings the loopback interface up, for a
  fresh network namespace (``unshare --net``) on a machine without ``ip``.
"""

from __future__ import annotations

import os
import sys
from collections.abc import Mapping, MutableMapping, Sequence
from pathlib import Path

from ...exit_status import BAD_INPUT, FAILED

#: variables by which a user chooses how DDS discovery reaches other hosts
DISCOVERY_VARIABLES = (
    "ROS_AUTOMATIC_DISCOVERY_RANGE",
    "ROS_LOCALHOST_ONLY",  # deprecated since Jazzy, still honoured as a choice
    "ROS_STATIC_PEERS",
)

LOCALHOST = "LOCALHOST"

#: Fast DDS settings the graph's processes get unless the user set the variable
#: (docs/design.md section 12 has the measurements): synchronous publication (the data
#: leaves in the publishing thread, no hand-over to Fast DDS's sending thread; Kilted's
#: default, set so that an older default or a profile cannot make it asynchronous, which
#: measured 30 % slower for four processes).  Transports stay Fast DDS's default, shared
#: memory with UDPv4 beside it: UDPv4 alone measured no faster for four processes and
#: slower for two.
TRANSPORT_DEFAULTS = {"RMW_FASTRTPS_PUBLICATION_MODE": "SYNCHRONOUS"}

#: Fast DDS's XML profile for abgs's nodes (a 20 ms heartbeat, so that a reliable
#: writer repairs a sample a busy reader missed within a few dozen steps, not 3 s)
FASTDDS_PROFILE = Path(__file__).with_name("fastdds_profile.xml")
#: the variables by which a user names Fast DDS profiles of their own (the old name too)
PROFILE_VARIABLES = ("FASTDDS_DEFAULT_PROFILES_FILE", "FASTRTPS_DEFAULT_PROFILES_FILE")

#: valid ROS_DOMAIN_ID values for Fast DDS on Linux (port formula limit)
MAX_DOMAIN_ID = 232


def user_chose_discovery(environ: Mapping[str, str] = os.environ) -> bool:
    """True when any discovery variable is set to a non-empty value."""
    return any(environ.get(name, "").strip() for name in DISCOVERY_VARIABLES)


def ensure_localhost_discovery(environ: MutableMapping[str, str] = os.environ) -> bool:
    """Set ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST where the user chose nothing.

    The user's choice is any of ROS_AUTOMATIC_DISCOVERY_RANGE, ROS_LOCALHOST_ONLY
    or ROS_STATIC_PEERS set (non-empty). Must run before ``rclpy.init()``, and
    every process of one graph needs the same setting.

    Returns True when it set the variable, False when it left the user's choice.
    """
    if user_chose_discovery(environ):
        return False
    environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = LOCALHOST
    return True


def ensure_transport_defaults(environ: MutableMapping[str, str] = os.environ) -> None:
    """:data:`TRANSPORT_DEFAULTS` and :data:`FASTDDS_PROFILE` where the user set none.

    Must run before ``rclpy.init()``.  A profile of the user's (either variable, or
    Fast DDS's ``DEFAULT_FASTDDS_PROFILES.xml`` in the working directory) is theirs:
    then ours is not loaded, and they have its heartbeat to set themselves."""
    for name, value in TRANSPORT_DEFAULTS.items():
        environ.setdefault(name, value)
    if any(environ.get(name, "").strip() for name in PROFILE_VARIABLES):
        return
    if Path("DEFAULT_FASTDDS_PROFILES.xml").is_file() or not FASTDDS_PROFILE.is_file():
        return
    environ["FASTDDS_DEFAULT_PROFILES_FILE"] = str(FASTDDS_PROFILE)


def node_environment(
    domain_id: int | None = None,
    base: Mapping[str, str] | None = None,
    extra: Mapping[str, str] | None = None,
) -> dict:
    """Return an environment dict for a child node process.

    * starts from ``base`` (default: ``os.environ``), never modifies it;
    * keeps the user's discovery choice, else sets LOCALHOST discovery;
    * ``domain_id`` (0..232) sets ROS_DOMAIN_ID; None keeps the inherited one;
    * PYTHONUNBUFFERED=1, so a child's log lines arrive as they are written;
    * :data:`TRANSPORT_DEFAULTS` and :data:`FASTDDS_PROFILE` where the user set none
      (:func:`ensure_transport_defaults`);
    * ``extra`` is applied last.

    The child should be started with this interpreter (:func:`node_command`):
    the ROS wheels' bootstrapper has already set LD_LIBRARY_PATH for it, and its
    guard variable is inherited, so the child does not re-exec itself again.
    """
    env = dict(os.environ if base is None else base)
    ensure_localhost_discovery(env)
    if domain_id is not None:
        domain_id = int(domain_id)
        if not 0 <= domain_id <= MAX_DOMAIN_ID:
            raise ValueError(f"ROS_DOMAIN_ID must be in 0..{MAX_DOMAIN_ID}, got {domain_id}")
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env["PYTHONUNBUFFERED"] = "1"
    ensure_transport_defaults(env)
    if extra:
        env.update({str(k): str(v) for k, v in extra.items()})
    return env


def node_command(module: str, args: Sequence[str] = ()) -> list:
    """``[sys.executable, '-m', module, *args]``: run a module with this interpreter."""
    return [sys.executable, "-m", module, *map(str, args)]


def bring_up_loopback(name: str = "lo") -> None:
    """Set the IFF_UP flag of a network interface (needs CAP_NET_ADMIN).

    A new network namespace has ``lo`` down; this is ``ip link set lo up``
    for machines without iproute2.
    """
    import fcntl
    import socket
    import struct

    siocgifflags, siocsifflags, iff_up = 0x8913, 0x8914, 0x1
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        ifreq = struct.pack("16sh", name.encode(), 0)
        flags = struct.unpack("16sh", fcntl.ioctl(sock, siocgifflags, ifreq)[:18])[1]
        if not flags & iff_up:
            fcntl.ioctl(sock, siocsifflags, struct.pack("16sh", name.encode(), flags | iff_up))


def _main(argv: Sequence[str]) -> int:
    if list(argv) == ["lo-up"]:
        try:
            bring_up_loopback()
        except OSError as exc:
            print(f"abgs_ros.ros.transport.env: cannot bring lo up: {exc}", file=sys.stderr)
            return FAILED
        return 0
    print("usage: python -m abgs_ros.ros.transport.env lo-up", file=sys.stderr)
    return BAD_INPUT


if __name__ == "__main__":
    sys.exit(_main(sys.argv[1:]))
