"""The bus: typed messages over Zenoh (see bus.py for the threading model)."""

from shared.bus.bus import Bus, Subscription, check_schema
from shared.bus.errors import (
    CommandFailed,
    CommandInvalid,
    CommandRejected,
    CommandTimeout,
    CommandUnavailable,
    Reject,
)
from shared.bus.zenoh_config import ZenohSettings

__all__ = [
    "Bus",
    "CommandFailed",
    "CommandInvalid",
    "CommandRejected",
    "CommandTimeout",
    "CommandUnavailable",
    "Reject",
    "Subscription",
    "ZenohSettings",
    "check_schema",
]
