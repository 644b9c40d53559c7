"""requirements.lock: made from requirements.txt, exact and hashed, and installed.

The lock (``make lock``) pins every distribution requirements.txt pulls in to one
version with the sha256 of its files; ``make venv`` installs it with
``pip install --require-hashes``. These tests check the lock against
requirements.txt (always), and the running interpreter's distributions against
the lock: only in a venv that a locked ``make venv`` made (its stamp
``.abgs-installed`` is there), since elsewhere (``make venv LOCK=0``, a ROS 2
workspace, a system Python) other versions are expected. ABGS_LOCK_CHECK=1
forces that check, ABGS_LOCK_CHECK=0 skips it.
"""

from __future__ import annotations

import hashlib
import importlib.metadata as md
import os
import re
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
LOCK = REPO / "requirements.lock"
REQUIREMENTS = REPO / "requirements.txt"

# distributions a venv has that requirements.txt does not pull in: the venv's own
# pip, and this package (pip install --no-deps -e .)
NOT_LOCKED = {"pip", "abgs-ros"}

_PIN = re.compile(r"^([A-Za-z0-9][A-Za-z0-9._-]*)(\[[^\]]*\])?==([^\s;\\]+)")
_HASH = re.compile(r"--hash=sha256:([0-9a-f]+)")
_DIGEST = re.compile(r"^# requirements\.txt sha256: ([0-9a-f]{64})$", re.M)


def canonical(name: str) -> str:
    """PEP 503 form of a distribution name (PyYAML, pyyaml; ros_rclpy, ros-rclpy)."""
    return re.sub(r"[-_.]+", "-", name).lower()


def requirement_lines(text: str) -> list[str]:
    """requirements.txt's requirement lines, as the Makefile's REQS_DIGEST takes them."""
    lines = (re.sub(r"#.*", "", line).strip() for line in text.splitlines())
    return [line for line in lines if line]


def requirements_digest(text: str) -> str:
    """Same digest as the Makefile's REQS_DIGEST (sed ... | sha256sum)."""
    return hashlib.sha256(
        "".join(line + "\n" for line in requirement_lines(text)).encode()
    ).hexdigest()


def lock_entries(text: str) -> list[str]:
    """The lock's logical lines (backslash continuations joined), comments left out."""
    joined = re.sub(r"\\\n", " ", text)
    entries = []
    for line in joined.splitlines():
        line = line.strip()
        if line and not line.startswith("#"):
            entries.append(line)
    return entries


def locked_versions(text: str) -> dict[str, str]:
    """{canonical name: version} of every pin in the lock."""
    pins = {}
    for entry in lock_entries(text):
        m = _PIN.match(entry)
        assert m, f"requirements.lock: not a name==version pin: {entry[:100]!r}"
        name = canonical(m.group(1))
        assert name not in pins, f"requirements.lock pins {name} twice"
        pins[name] = m.group(3)
    return pins


@pytest.fixture(scope="module")
def lock_text() -> str:
    assert LOCK.is_file(), "requirements.lock is missing: make lock"
    return LOCK.read_text()


def test_lock_was_made_from_this_requirements_txt(lock_text):
    m = _DIGEST.search(lock_text)
    assert m, 'requirements.lock has no "# requirements.txt sha256: ..." line: make lock'
    assert m.group(1) == requirements_digest(REQUIREMENTS.read_text()), (
        "requirements.txt changed after requirements.lock was made: run make lock"
    )


def test_lock_pins_every_requirement(lock_text):
    pins = locked_versions(lock_text)
    wanted = [
        canonical(re.split(r"[\[<>=!~;\s]", line, maxsplit=1)[0])
        for line in requirement_lines(REQUIREMENTS.read_text())
    ]
    missing = [name for name in wanted if name not in pins]
    assert not missing, (
        f"requirements.txt names {missing}, which requirements.lock does not pin: make lock"
    )
    # ros-rclpy[fastrtps]: in hash mode pip takes no unpinned distribution, so the
    # extra's distributions must be in the lock by name
    assert "ros-rmw-fastrtps-cpp" in pins


def test_every_pin_is_exact_and_hashed_and_no_index_is_named(lock_text):
    for entry in lock_entries(lock_text):
        assert not entry.startswith("-"), (
            f"requirements.lock carries a pip option ({entry.split()[0]}): it must name no index, "
            "mirror or find-links (pip uses its own configuration)"
        )
        assert "://" not in entry, f"requirements.lock names a URL: {entry[:100]!r}"
        m = _PIN.match(entry)
        assert m, f"not an exact pin: {entry[:100]!r}"
        hashes = _HASH.findall(entry)
        assert hashes, f"{m.group(1)}=={m.group(3)} has no --hash"
        assert all(len(h) == 64 for h in hashes), f"{m.group(1)}: a sha256 is not 64 hex digits"


def _should_check_installed() -> str | None:
    """None to check the running interpreter's distributions, else why not."""
    forced = os.environ.get("ABGS_LOCK_CHECK")
    if forced == "0":
        return "ABGS_LOCK_CHECK=0"
    if forced == "1":
        return None
    if sys.prefix == sys.base_prefix:
        return "not in a venv (a ROS 2 install or a system Python has its own versions)"
    if not (Path(sys.prefix) / ".abgs-installed").is_file():
        return (
            f"{sys.prefix} was not made by a locked make venv (no .abgs-installed stamp; "
            "LOCK=0 or another venv); ABGS_LOCK_CHECK=1 forces the check"
        )
    return None


def _bundled(dist: md.Distribution) -> set[tuple[str, str]]:
    """(name, version) of the metadata directories a distribution's RECORD installs
    besides its own: the ROS 2 wheels carry colcon's egg-info of the package they
    wrap (ros-rclpy installs rclpy-9.1.2-py3.11.egg-info), which then shows up in
    importlib.metadata and pip freeze as a distribution of its own."""
    found = set()
    for path in dist.files or ():
        top = path.parts[0] if path.parts else ""
        m = re.match(r"^([A-Za-z0-9._]+?)-([0-9][^-]*?)(-py[0-9.]+)?\.(?:egg-info|dist-info)$", top)
        if m:
            found.add((canonical(m.group(1)), m.group(2)))
    return found


def test_installed_distributions_equal_the_lock(lock_text):
    why_not = _should_check_installed()
    if why_not:
        pytest.skip(why_not)
    pins = locked_versions(lock_text)
    installed: dict[str, list[md.Distribution]] = {}
    for dist in md.distributions():
        installed.setdefault(canonical(dist.metadata["Name"]), []).append(dist)

    problems = []
    bundled: set[tuple[str, str]] = set()
    for name, version in sorted(pins.items()):
        dists = installed.get(name)
        if not dists:
            problems.append(f"{name}: locked {version}, not installed")
            continue
        versions = sorted({d.version for d in dists})
        if versions != [version]:
            problems.append(f"{name}: locked {version}, installed {', '.join(versions)}")
        for d in dists:
            bundled |= _bundled(d)

    extra = sorted(
        f"{name}=={d.version}"
        for name, dists in installed.items()
        for d in dists
        if name not in pins and name not in NOT_LOCKED and (name, d.version) not in bundled
    )
    if extra:
        problems.append("installed but not in the lock: " + ", ".join(extra))
    assert not problems, (
        f"{sys.prefix} does not match requirements.lock ({len(pins)} pins); "
        "`make clean venv` reinstalls it from the lock:\n  " + "\n  ".join(problems)
    )
