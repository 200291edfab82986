"""Lay this repository out as a stock workspace (ws/src/snake) and run colcon there with no --base-paths.

This is what a ROS user does after `git clone <repo> ws/src/snake`: `cd ws && colcon list` and
`colcon build`, with colcon's default discovery (a recursive crawl from the current folder). The
packages it must find are tools/check_colcon_install.py's PACKAGES.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

from check_colcon_install import PACKAGES

REPO = Path(__file__).resolve().parents[1]


def tracked_files() -> list[str]:
    """The files a clone would have: tracked and new unignored files that exist (a work tree is checked too)."""
    out = subprocess.run(
        ["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
        cwd=REPO,
        capture_output=True,
        check=True,
    ).stdout.decode()
    return sorted({f for f in out.split("\0") if f and (REPO / f).is_file()})


def lay_out(ws: Path) -> Path:
    if ws.exists():
        shutil.rmtree(ws)
    src = ws / "src" / "snake"
    for name in tracked_files():
        target = src / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(REPO / name, target)
    return src


def colcon(ws: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["colcon", "--log-base", "log", *args], cwd=ws, capture_output=True, text=True, check=False)


def main(argv: list[str]) -> int:
    ws = Path(argv[0]).resolve()
    lay_out(ws)
    listed = colcon(ws, "list")
    if listed.returncode != 0:
        print(listed.stdout + listed.stderr, file=sys.stderr)
        return 1
    rows = [line.split("\t") for line in listed.stdout.splitlines() if line.strip()]
    found = {row[0] for row in rows}
    # each must be a ROS package (a package.xml that parses), not e.g. a bare CMake project
    not_ros = [f"{row[0]} ({row[2].strip('()')})" for row in rows if not row[2].strip("()").startswith("ros.")]
    if not_ros:
        print(f"colcon list in {ws}: not identified by their package.xml: {', '.join(not_ros)}", file=sys.stderr)
        return 1
    missing, extra = sorted(set(PACKAGES) - found), sorted(found - set(PACKAGES))
    if missing or extra:
        print(f"colcon list in {ws}: missing {missing or 'none'}, unexpected {extra or 'none'}", file=sys.stderr)
        return 1
    print(f"colcon list in {ws} (no --base-paths): {', '.join(sorted(found))}")
    if "--list-only" in argv:
        return 0
    py = os.environ.get("PYTHON_EXECUTABLE", sys.executable)
    built = colcon(
        ws,
        "build",
        "--cmake-args",
        f"-DPython3_EXECUTABLE={py}",
        "-DBUILD_TESTING=OFF",
        "--event-handlers",
        "console_cohesion-",
        "summary+",
    )
    (ws / "colcon.log").write_text(built.stdout + built.stderr)
    if built.returncode != 0:
        print("\n".join((built.stdout + built.stderr).splitlines()[-60:]), file=sys.stderr)
        return 1
    print("\n".join(built.stdout.splitlines()[-3:]))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
