"""The kernel's energy cap [J] (``kernel.energy_cap``) for the default crawler at rest in front of steps of several
heights: ``python docs/results/energy_cap.py > docs/results/energy_cap.txt`` (from the repository root)."""

import numpy as np

from crawler_gym.physics import kernel
from crawler_gym.physics.parameters import DEFAULT_PARAMS
from crawler_gym.physics.simulator import BatchSimulator

heights = np.array([0.0, 0.10, 0.16, 0.165, 0.19, 0.20])
sim = BatchSimulator(len(heights))
sim.place(step_x=0.7, step_height=heights, pitch0=0.0)
print("step_height_m,energy_cap_J")
for i, h in enumerate(heights):
    c = sim.cst[i]
    cap = kernel.energy_cap(
        c[kernel.C_MASS], c[kernel.C_UMAX], DEFAULT_PARAMS.gravity, sim.scen[i, 1], c[kernel.C_ZREF], c[kernel.C_RMAX]
    )
    print(f"{h:.3f},{cap:.1f}")
