"""Constant belt speeds on the 26-gap grid (crawler_gym.training.selection.grid_eval), one JSON per speed."""

import json
import time
from pathlib import Path

import numpy as np

from crawler_gym.policies import ConstantSpeedPolicy
from crawler_gym.training.selection import grid_eval

heights = np.round(np.arange(0.160, 0.19 + 1e-9, 0.0025), 4)
for speed in (0.45, 0.6):
    t = time.time()
    out = grid_eval(ConstantSpeedPolicy(speed), heights)
    out.update(
        {
            "label": f"constant {speed:g} m/s",
            "policy": f"ConstantSpeedPolicy({speed})",
            "command": "python docs/results/grid/constant_speed.py (from the repository root)",
        }
    )
    Path(f"docs/results/grid/constant_{speed:g}.json").write_text(json.dumps(out, indent=1))
    print(speed, round(time.time() - t, 1), "s", out["height_50_text"])
    for r in out["rows"]:
        print(f"  {r['step_height_m'] * 1e3:6.1f} mm {r['successes']}/{r['episodes']} {r['outcomes']}")
