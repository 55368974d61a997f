"""Colosseum-style perturbations (paper §3.2), sampled per episode from the seed. (Filled in below.)"""

from __future__ import annotations

from typing import Any

import numpy as np


def apply_perturbations(env, names: list[str], rng: np.random.Generator) -> dict[str, Any]:
    return {}
