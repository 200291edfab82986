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
    sys.path.insert(0, str(HERE))
    from _common import machine

    failed = []
    runs: dict[str, object] = {}
    for script in scripts:
        print(f"== {script.name}", flush=True)
        with tempfile.NamedTemporaryFile(suffix=".json") as out:
            start = time.monotonic()
            load_before = os.getloadavg()
            proc = subprocess.run([sys.executable, str(script), "--json", out.name], check=False)
            took = time.monotonic() - start
            runs[script.stem] = {
                "seconds": round(took, 1),
                "loadavg_before": [round(x, 2) for x in load_before],
                "loadavg_after": [round(x, 2) for x in os.getloadavg()],
                "ok": proc.returncode == 0,
            }
            if proc.returncode != 0:
                failed.append(script.name)
                print(f"   {script.name} failed with exit code {proc.returncode}")
                continue
            results.update(json.loads(Path(out.name).read_text() or "{}"))
            print(f"   ({took:.1f} s)")
    # The machine and its load: on a shared machine the ratios (same run, same load) are the figures
    # to compare; absolute times say how busy it was.
    earlier = results.get("_machine", {})
    earlier_runs = earlier.get("runs", {}) if isinstance(earlier, dict) else {}
    results["_machine"] = {
        **machine(),
        "date": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "runs": {**earlier_runs, **runs},
    }
    results_path.write_text(json.dumps(dict(sorted(results.items())), indent=1) + "\n")
    print(f"wrote {len(results)} figures to {results_path}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
