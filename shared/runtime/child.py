"""Entry of a launched process: ``python -m shared.runtime.child '<json>'``.

The JSON names the component's module, the instance name, its checked config section and the
launch's common settings; the launcher builds it.
"""

from __future__ import annotations

import json
import sys

from shared.config import Config, ConfigError
from shared.runtime.component import find_component
from shared.runtime.service import Common, run_component


def main(argv: list[str]) -> int:
    spec = json.loads(argv[0])
    try:
        comp = find_component(spec["module"], "<launch>", spec["instance"])
        config = comp.params.load(spec.get("config", {}), f"<launch> [{spec['instance']}]")
    except ConfigError as exc:  # the launcher checks first; this is for direct use
        print(f"seapick: {exc}", file=sys.stderr)
        return 2
    common = Common.from_json(spec["common"])
    return run_component(comp, spec["instance"], Config(config), common)


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
