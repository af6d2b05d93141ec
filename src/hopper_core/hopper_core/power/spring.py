"""Spring energy against charge level, from the mechanism model (the locked crouch at each charge).

The world, the cycle node and the energy budget all need "how much is in the spring at charge
c"; one curve, computed once per parameter set, answers all three.
"""

from __future__ import annotations

import numpy as np

from hopper_core.mechanism.linkage import Linkage, locked_pose
from hopper_core.params import HopperParams


class SpringEnergyCurve:
    """Spring energy (J) of the locked linkage at charge levels 0..1, linearly interpolated."""

    def __init__(self, params: HopperParams, samples: int = 11) -> None:
        self.charges = np.linspace(0.0, 1.0, samples)
        energies = []
        for c in self.charges:
            l5 = params.l5_for_charge(float(c))
            energies.append(Linkage(params, l5).spring_energy(locked_pose(params, l5)))
        self.energies_j = np.array(energies)

    def __call__(self, charge: float) -> float:
        """Energy in the springs at ``charge`` (clipped to 0..1), J."""
        return float(np.interp(min(1.0, max(0.0, charge)), self.charges, self.energies_j))

    @property
    def full_j(self) -> float:
        return float(self.energies_j[-1])
