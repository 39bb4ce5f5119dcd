"""services.sequencer: runs the mission — search, descend, pick, place, surface — over the bus.

The mission API for scripts is services/sequencer/api.py (docs/mission.md); the parameters are
in settings.py. ``__init__`` stays light: the launcher imports it to check a launch file.
"""

from services.sequencer.settings import PARAMS
from shared.runtime import Component

COMPONENT = Component(
    "sequencer", PARAMS, "services.sequencer.service:run", "the mission: state machine and API"
)
