"""Random streams derived from hashed components, so comparisons are paired.

Every stream depends on (base seed, surface, trial seed, stream name) and never on the
strategy: for one seed, every strategy sees the same start cell and the same noise.
"""

from __future__ import annotations

import hashlib

import numpy as np


def stream(base_seed: int, surface: str, seed: int, name: str) -> np.random.Generator:
    """A numpy Generator seeded from a SHA-256 of the components."""
    key = f"{base_seed}|{surface}|{seed}|{name}".encode()
    digest = hashlib.sha256(key).digest()
    return np.random.default_rng(int.from_bytes(digest[:16], "little"))
