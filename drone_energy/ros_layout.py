"""Give a pip/venv install the layout `ros2 run` expects of an ament prefix.

A wheel or editable install puts console scripts in <prefix>/bin, and an
editable install skips data_files; `ros2 run drone_energy <exe>` looks up the
package in <prefix>/share/ament_index and runs <prefix>/lib/drone_energy/<exe>.
This links every console script of the distribution into lib/drone_energy/
and adds the ament index marker and share/drone_energy/ where missing:

    python -m drone_energy.ros_layout [--prefix PREFIX]   # default: sys.prefix

then `export AMENT_PREFIX_PATH=PREFIX`. Idempotent; scripts/setup.sh runs it.
A colcon install already has this layout and is left alone.
"""

from __future__ import annotations

import argparse
import os
import sys
from importlib import metadata
from pathlib import Path

PACKAGE = "drone_energy"


def executables() -> list[str]:
    """Console scripts of the installed drone_energy distribution."""
    return sorted(ep.name for ep in metadata.distribution(PACKAGE).entry_points if ep.group == "console_scripts")


def _link(link: Path, target: Path) -> bool:
    """Make `link` a relative symlink to `target` unless a real file is there."""
    if link.is_symlink():
        if link.resolve() == target.resolve():
            return False
        link.unlink()
    elif link.exists():
        return False
    link.parent.mkdir(parents=True, exist_ok=True)
    link.symlink_to(os.path.relpath(target, link.parent))
    return True


def install(prefix: Path) -> list[Path]:
    made: list[Path] = []
    for name in executables():
        target = prefix / "bin" / name
        if target.exists() and _link(prefix / "lib" / PACKAGE / name, target):
            made.append(prefix / "lib" / PACKAGE / name)
    marker = prefix / "share" / "ament_index" / "resource_index" / "packages" / PACKAGE
    if not marker.exists():
        marker.parent.mkdir(parents=True, exist_ok=True)
        marker.write_text("")
        made.append(marker)
    checkout = Path(__file__).resolve().parent.parent  # an editable install: files live in the checkout
    share = prefix / "share" / PACKAGE
    for item in ("package.xml", "config"):
        if (checkout / item).exists() and not (share / item).exists() and _link(share / item, checkout / item):
            made.append(share / item)
    return made


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drone_energy.ros_layout", description=__doc__.splitlines()[0])
    parser.add_argument("--prefix", type=Path, default=Path(sys.prefix), help="install prefix (default: %(default)s)")
    args = parser.parse_args(argv)
    for path in install(args.prefix):
        print(f"ros_layout: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
