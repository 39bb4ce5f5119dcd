"""Messages of the camera domain (see docs/architecture.md). Export every type in __all__."""

from __future__ import annotations

__all__: list[str] = []
