"""DDS domains for concurrent runs on one machine: each run locks a domain nobody else holds.

Tests, benchmarks and bag-replay gates started side by side on a shared machine must not see
each other's nodes. A run takes the first domain whose lock file it can lock exclusively; the
kernel drops the lock when the process dies, so nothing is ever left claimed.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import MutableMapping
from pathlib import Path
from typing import IO

DOMAIN_LOCKS = Path(os.environ.get("TMPDIR", "/tmp")) / "rrrobot-ros-domains"
DOMAINS = range(1, 102)
"""ROS 2 domain IDs 1..101: clear of the default 0, and all safe for localhost discovery."""


class NoFreeDomainError(RuntimeError):
    """Every domain of :data:`DOMAINS` is held by a concurrent run."""


def claim_domain() -> tuple[int, IO[str]]:
    """The first free domain and its locked file: keep the file open as long as the run
    lasts (closing it, or the process ending, frees the domain)."""
    DOMAIN_LOCKS.mkdir(parents=True, exist_ok=True)
    for domain in DOMAINS:
        handle = (DOMAIN_LOCKS / f"{domain}.lock").open("a")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        return domain, handle
    raise NoFreeDomainError(f"every ROS domain in {DOMAINS} is held by a concurrent run")


def isolate(env: MutableMapping[str, str], domain: int) -> None:
    """Put ``domain`` and localhost-only discovery into ``env`` (os.environ or a copy)."""
    env["ROS_DOMAIN_ID"] = str(domain)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)  # the deprecated switch would override the range
