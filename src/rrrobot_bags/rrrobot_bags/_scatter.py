"""The one loop of rrrobot_bags.bulk that numpy cannot do without a huge index array."""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.typing import NDArray


@njit(cache=True)
def scatter(buffer: NDArray[np.uint8], starts: NDArray[np.int64], records: NDArray[np.uint8]) -> None:
    """Copy ``records[i]`` to ``buffer[starts[i]:]`` for every row i."""
    size = records.shape[1]
    for i in range(records.shape[0]):
        buffer[starts[i]:starts[i] + size] = records[i]
