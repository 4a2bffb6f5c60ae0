"""Topic and service names of the running system: one source, config/system.yaml (`topics`, `services`).

    from roloma_planner.ros import names
    names.topics().reference            # '/roloma/reference'
    names.services().task.format(task="turn_wheel")
"""
from __future__ import annotations

from functools import lru_cache

from roloma_planner.ros.settings import Services, Topics, load_system_settings


@lru_cache(maxsize=None)
def topics(config: str = "system") -> Topics:
    return load_system_settings(config).topics


@lru_cache(maxsize=None)
def services(config: str = "system") -> Services:
    return load_system_settings(config).services
