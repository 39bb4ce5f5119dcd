"""The service runtime: components, the per-process harness and the launcher."""

from shared.runtime.component import Component
from shared.runtime.health import Health

__all__ = ["Component", "Health"]
