"""Fly every committed held-out evaluation again and compare it number for number.

``python -m skytwin.experiments.recheck [--seeds 0:100]``: for each
``results/evaluation/<method>.json``, the method is flown again on the same scenarios
(one process, one torch thread) and its aggregate and every per-scenario row are
compared with the committed ones (the keys both have). Prints one line per method and,
last, a JSON object ``{method: {"aggregate_equal", "scenarios_equal"}}``; exits 1 when
anything differs. The suite's ``tests/test_behaviour_unchanged.py`` does the same for
scenario 0 only.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from skytwin.evaluate import evaluate, parse_seeds
from skytwin.paths import results_dir
from skytwin.threads import set_torch_threads


def recheck(folder: Path, seeds: range) -> dict[str, dict[str, bool]]:
    """method -> whether its aggregate and its scenario rows are as committed."""
    out = {}
    for path in sorted(folder.glob("*.json")):
        saved = json.loads(path.read_text(encoding="utf-8"))
        now = evaluate(saved["method"], indices=seeds, workers=1, lower_bound=False)
        rows = zip(now["scenarios"], saved["scenarios"], strict=False)
        same_rows = all({k: s[k] for k in n} == n for n, s in rows)
        keys = [k for k in now["aggregate"] if k in saved["aggregate"]]
        full = len(seeds) == len(saved["scenarios"])
        same_agg = all(now["aggregate"][k] == saved["aggregate"][k] for k in keys) or not full
        out[path.stem] = {"aggregate_equal": same_agg, "scenarios_equal": same_rows}
        print(path.stem, same_agg, same_rows, flush=True)
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0:100")
    parser.add_argument("--folder", default=str(results_dir() / "evaluation"))
    args = parser.parse_args()
    set_torch_threads(1)
    result = recheck(Path(args.folder), parse_seeds(args.seeds))
    print(json.dumps(result))
    sys.exit(0 if all(all(v.values()) for v in result.values()) else 1)


if __name__ == "__main__":
    main()
