"""``colcon build`` of this package in a fresh workspace, and what ``ros2 run`` needs.

The files git would commit (tracked and untracked-not-ignored) are copied to
``ws/src/abgs_ros``; colcon from this interpreter's environment builds them.
Then, with ``install/setup.bash`` sourced, ament_index_python must find the
package prefix and the executables in ``<prefix>/lib/abgs_ros`` (that is where
``ros2 run abgs_ros plant`` looks), and the installed ``abgs`` must run.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[1]
EXECUTABLES = (
    "plant",
    "slip_controller",
    "steering_controller",
    "recorder",
    "graph",
    "replay",
    "abgs",
)
SKIP_DIRS = {
    ".git",
    ".venv",
    "build",
    "install",
    "log",
    "runs",
    "__pycache__",
    ".pytest_cache",
    "abgs_ros.egg-info",
}


def colcon_command():
    """colcon of this interpreter's environment, else None."""
    script = Path(sys.executable).with_name("colcon")
    if script.is_file() and os.access(script, os.X_OK):
        return [str(script)]
    try:
        import colcon_core  # noqa: F401
    except ImportError:
        found = shutil.which("colcon")
        return [found] if found else None
    return [
        sys.executable,
        "-c",
        "import sys; from colcon_core.command import main; sys.exit(main())",
    ]


def source_files(root: Path):
    """Paths (relative) of the files git would see; a walk if git cannot tell."""
    try:
        out = subprocess.run(
            ["git", "ls-files", "-co", "--exclude-standard", "-z"],
            cwd=root,
            check=True,
            capture_output=True,
            timeout=30,
        ).stdout
        files = [f for f in out.decode().split("\0") if f]
        if files:
            return [Path(f) for f in files if (root / f).is_file()]
    except (OSError, subprocess.SubprocessError):
        pass
    found = []
    for dirpath, dirnames, filenames in os.walk(root):
        dirnames[:] = [d for d in dirnames if d not in SKIP_DIRS]
        for name in filenames:
            if not name.endswith((".pyc", ".pyo")):
                found.append(Path(dirpath, name).relative_to(root))
    return found


def run(cmd, cwd, env, timeout):
    proc = subprocess.run(
        cmd,
        cwd=cwd,
        env=env,
        capture_output=True,
        text=True,
        timeout=timeout,
        stdin=subprocess.DEVNULL,
    )
    assert proc.returncode == 0, (
        f"{cmd!r} exited {proc.returncode}\n--- stdout\n{proc.stdout[-4000:]}"
        f"\n--- stderr\n{proc.stderr[-4000:]}"
    )
    return proc


CHECK = r"""
import os, sys
from ament_index_python.packages import get_package_prefix, get_package_share_directory
prefix = get_package_prefix('abgs_ros')
expected = sys.argv[1]
assert os.path.realpath(prefix) == os.path.realpath(expected), (prefix, expected)
lib = os.path.join(prefix, 'lib', 'abgs_ros')
# ros2 run <pkg> <exe>: an executable file in <prefix>/lib/<pkg>
found = sorted(n for n in os.listdir(lib)
               if os.path.isfile(os.path.join(lib, n)) and os.access(os.path.join(lib, n), os.X_OK))
missing = set(sys.argv[2:]) - set(found)
assert not missing, ('missing in lib/abgs_ros', missing, found)
share = get_package_share_directory('abgs_ros')
assert os.path.isfile(os.path.join(share, 'package.xml')), share
import abgs_ros
assert os.path.realpath(abgs_ros.__file__).startswith(os.path.realpath(prefix)), abgs_ros.__file__
from abgs_ros.ros.transport.env import FASTDDS_PROFILE
assert FASTDDS_PROFILE.is_file(), FASTDDS_PROFILE  # package data: the nodes' Fast DDS profile
print('OK', prefix)
"""


def test_colcon_build_installs_ros2_run_layout(tmp_path):
    colcon = colcon_command()
    if colcon is None:
        pytest.skip("colcon is not installed (pip install colcon-common-extensions)")
    if shutil.which("bash") is None:
        pytest.skip("bash is needed to source install/setup.bash")

    ws = tmp_path / "ws"
    pkg = ws / "src" / "abgs_ros"
    files = source_files(REPO_ROOT)
    assert Path("package.xml") in files and Path("setup.py") in files
    for rel in files:
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO_ROOT / rel, pkg / rel)

    env = dict(os.environ)
    # build against nothing but this environment: no other workspace overlays
    for name in ("AMENT_PREFIX_PATH", "COLCON_PREFIX_PATH", "CMAKE_PREFIX_PATH", "PYTHONPATH"):
        env.pop(name, None)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    run(
        [*colcon, "build", "--base-paths", "src", "--event-handlers", "console_direct-"],
        cwd=ws,
        env=env,
        timeout=300,
    )

    prefix = ws / "install" / "abgs_ros"
    lib = prefix / "lib" / "abgs_ros"
    for name in EXECUTABLES:
        exe = lib / name
        assert exe.is_file(), (
            f"{exe} missing; lib has {sorted(os.listdir(lib)) if lib.is_dir() else None}"
        )
        assert os.access(exe, os.X_OK), f"{exe} is not executable"
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / "abgs_ros").is_file()
    assert (prefix / "share" / "abgs_ros" / "package.xml").is_file()

    script = (
        f"source install/setup.bash && "
        f'{sys.executable} -c "$CHECK" {prefix} {" ".join(EXECUTABLES)} && '
        f"install/abgs_ros/lib/abgs_ros/abgs --help"
    )
    proc = run(["bash", "-c", script], cwd=ws, env=dict(env, CHECK=CHECK), timeout=120)
    assert f"OK {prefix}" in proc.stdout
    assert "usage: abgs" in proc.stdout
