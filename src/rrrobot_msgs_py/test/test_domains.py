"""Concurrent runs lock distinct DDS domains, freed when the lock's file closes."""

from __future__ import annotations

import os

from rrrobot_msgs_py import domains


def test_concurrent_claims_get_distinct_domains_and_closing_frees_one() -> None:
    first, first_lock = domains.claim_domain()
    second, second_lock = domains.claim_domain()
    try:
        assert first != second and {first, second} <= set(domains.DOMAINS)
        first_lock.close()
        again, again_lock = domains.claim_domain()
        assert again == first  # the lowest free one: the domain just given back
        again_lock.close()
    finally:
        second_lock.close()


def test_isolate_sets_the_domain_and_localhost_discovery() -> None:
    env = {"ROS_LOCALHOST_ONLY": "1", "PATH": os.environ.get("PATH", "")}
    domains.isolate(env, 42)
    assert env["ROS_DOMAIN_ID"] == "42" and env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert "ROS_LOCALHOST_ONLY" not in env
