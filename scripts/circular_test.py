"""Steady-state circular test (ISO 4138, constant radius, discrete speeds) of the
configured car: prints the table and K_us, writes docs/figures/circular_test.png.

    .venv/bin/python scripts/circular_test.py [--surface asphalt_dry] [--radius 100]
        [--config extra.yaml ...] [--set key=value ...] [--out docs/figures/circular_test.png]

docs/model.md section 5.4 describes the test; abgs_ros/sim/circular.py runs it and
abgs_ros/io/figures_circular.py draws it.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from abgs_ros.exit_status import BAD_INPUT  # noqa: E402
from abgs_ros.io.figures_circular import fig_circular_test  # noqa: E402
from abgs_ros.model.params import (  # noqa: E402
    ConfigError,
    default_config_files,
    load_config,
    parse_override,
)
from abgs_ros.sim import circular  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--surface", default="asphalt_dry")
    parser.add_argument("--radius", type=float, default=circular.ISO_RADIUS_M)
    parser.add_argument("--config", type=Path, action="append", default=[])
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "figures" / "circular_test.png")
    args = parser.parse_args()
    try:
        overrides = dict(parse_override(text) for text in args.set)
        config = load_config(default_config_files() + args.config, overrides)
    except ConfigError as exc:
        sys.exit(f"circular_test: error: {exc}")
    if args.surface not in config.surfaces:
        print(
            f"circular_test: error: --surface: unknown surface {args.surface!r}; allowed: "
            + ", ".join(sorted(config.surfaces)),
            file=sys.stderr,
        )
        sys.exit(BAD_INPUT)
    if not 0.0 < args.radius < 10_000.0:
        parser.error(f"--radius: {args.radius:g} m; allowed: (0, 10000) m")
    result = circular.circular_test(config, args.surface, args.radius)
    header = ("V m/s", "a_y m/s^2", "delta deg", "delta_sw deg", "r rad/s", "beta deg")
    print("  ".join(f"{h:>12s}" for h in header))
    for row in result.table():
        print("  ".join(f"{value:12.4f}" for value in row.values()))
    fast = circular.steady_understeer_gradient(config, args.surface, args.radius)
    print(
        f"K_us = {result.understeer_gradient_deg_per_g:.3f} deg/g "
        f"({result.understeer_gradient_s2pm:.6f} s^2/m) over a_y <= "
        f"{result.linear_range_mps2:.2f} m/s^2; fast form {circular.deg_per_g(fast):.3f} deg/g; "
        f"limit {result.limit_lateral_accel_mps2:.2f} m/s^2"
    )
    print(f"figure: {fig_circular_test(result, args.out, config.vehicle.gravity_mps2)}")


if __name__ == "__main__":
    main()
