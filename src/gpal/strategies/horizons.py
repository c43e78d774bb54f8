"""The order of horizons: whole cells in numeric order, ``global`` last (1, 2, 5, 10, global).

Every ``horizon`` column of the results database is of the ENUM type :data:`HORIZON_TYPE`
whose values are in this order, so ``ORDER BY horizon`` sorts horizons as numbers; figures
and tables sort them with :func:`horizon_key`.
"""

from __future__ import annotations

from collections.abc import Iterable

#: The ENUM type of every ``horizon`` column (values in :func:`horizon_order`).
HORIZON_TYPE = "horizon_enum"


def horizon_key(horizon: str) -> tuple[int, int]:
    """Sort key of a horizon: whole cells in numeric order, then ``global``."""
    return (1, 0) if horizon == "global" else (0, int(horizon))


def horizon_order(horizons: Iterable[object]) -> list[str]:
    """The distinct horizons in numeric order, ``global`` last: 1, 2, 5, 10, global."""
    return sorted({str(h) for h in horizons}, key=horizon_key)
