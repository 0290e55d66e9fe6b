"""The launcher's samples stay bounded however long a run goes."""

from __future__ import annotations

import itertools

from rrrobot_bringup.launch import Collected


def test_an_open_ended_run_keeps_at_most_its_limit_of_samples() -> None:
    data = Collected(step_ns=5_000_000, limit=1000)
    for k in range(20_000):  # 100 s at 200 Hz
        t = k * 5_000_000
        data.add(data.states, t, (0.0,) * 6)
        data.add(data.torques, t, (0.0, 0.0))
    assert 500 <= len(data.states) <= 1000 and len(data.torques) <= 1000
    assert data.stride == 32
    kept = sorted(data.states)
    assert kept[0] == 0 and {b - a for a, b in itertools.pairwise(kept)} == {32 * 5_000_000}
