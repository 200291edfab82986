"""Run every bench/bench_*.py in its own process and merge their figures into bench/results.json."""

from __future__ import annotations

import json
import os
import random
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main() -> int:
    only = sys.argv[1:]
    # DDS traffic of the benches stays on this host and off other runs' domains
    os.environ.setdefault("ROS_DOMAIN_ID", str(random.SystemRandom().randint(101, 200)))
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    scripts = sorted(p for p in HERE.glob("bench_*.py") if not only or any(o in p.stem for o in only))
    results: dict[str, dict[str, object]] = {}
    results_path = HERE / "results.json"
    if only and results_path.exists():
        results = json.loads(results_path.read_text())
    failed = []
    for script in scripts:
        print(f"== {script.name}", flush=True)
        with tempfile.NamedTemporaryFile(suffix=".json") as out:
            start = time.monotonic()
            proc = subprocess.run([sys.executable, str(script), "--json", out.name], check=False)
            took = time.monotonic() - start
            if proc.returncode != 0:
                failed.append(script.name)
                print(f"   {script.name} failed with exit code {proc.returncode}")
                continue
            results.update(json.loads(Path(out.name).read_text() or "{}"))
            print(f"   ({took:.1f} s)")
    results_path.write_text(json.dumps(dict(sorted(results.items())), indent=1) + "\n")
    print(f"wrote {len(results)} figures to {results_path}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
