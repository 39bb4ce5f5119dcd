"""The Foxglove layout for seapick dives (deploy/foxglove/seapick.json is this, for rov1).

Foxglove's layout file format (Layouts -> Import from file): ``configById`` (one config per panel
id ``<Type>!<name>``), ``layout`` (the mosaic tree of panel ids), ``globalVariables``,
``userNodes``, ``playbackConfig``. Topics are the Zenoh keys, as in the logs and on the live
bridge, so one layout serves both. Plot paths use fields that Foxglove's JSON Schema reader can
see (``channels.foxglove_schema``: not the nullable ones): depth is the vehicle pose's z in
``ned`` (``vehicle/tf``) and the arm's compensation depth.

``python -m services.logger.layout [VEHICLE] > deploy/foxglove/seapick.json`` regenerates it.
"""

from __future__ import annotations

import json
import sys
from typing import Any

CHANNELS_PLOTTED = 5  # pneumatic channels in the pressure plot: bending 1-3, elongation, gripper


def _plot(title: str, series: list[tuple[str, str]]) -> dict[str, Any]:
    return {
        "title": title,
        "paths": [
            {"value": v, "enabled": True, "timestampMethod": "receiveTime", "label": label}
            for v, label in series
        ],
        "showXAxisLabels": True,
        "showYAxisLabels": True,
        "showLegend": True,
        "legendDisplay": "floating",
        "showPlotValuesInLegend": True,
        "isSynced": True,
        "xAxisVal": "timestamp",
        "sidebarDimension": 240,
    }


def _image(prefix: str, camera: str) -> dict[str, Any]:
    return {
        "imageMode": {
            "imageTopic": f"{prefix}/camera/{camera}/image",
            "calibrationTopic": f"{prefix}/camera/{camera}/calibration",
        },
        "cameraState": {},
        "followMode": "follow-pose",
        "scene": {},
        "transforms": {},
        "topics": {},
        "layers": {},
        "publish": {},
    }


def layout(vehicle: str = "rov1") -> dict[str, Any]:
    p = f"seapick/{vehicle}"
    pressures: list[tuple[str, str]] = []
    for i in range(CHANNELS_PLOTTED):
        pressures.append((f"{p}/manipulator/state.measured_pa[{i}]", f"ch{i} measured"))
        pressures.append((f"{p}/manipulator/state.setpoints_pa[{i}]", f"ch{i} setpoint"))
    config = {
        "Image!top": _image(p, "top"),
        "Image!side": _image(p, "side"),
        "3D!vehicle": {
            "cameraState": {
                "distance": 4.0,
                "perspective": True,
                "phi": 60.0,
                "thetaOffset": 45.0,
                "target": [0, 0, 0],
                "targetOffset": [0, 0, 0],
                "targetOrientation": [0, 0, 0, 1],
                "fovy": 45.0,
                "near": 0.01,
                "far": 1000.0,
            },
            "followMode": "follow-pose",
            "followTf": "base_link",
            "scene": {"transforms": {"showLabel": True, "axisScale": 0.3}},
            "transforms": {},
            "topics": {
                f"{p}/manipulator/scene": {"visible": True},
                f"{p}/vehicle/tf": {"visible": True},
                f"{p}/manipulator/tf": {"visible": True},
            },
            "layers": {
                "grid": {
                    "visible": True,
                    "frameLocked": True,
                    "label": "Seabed grid (ned)",
                    "instanceId": "grid",
                    "layerId": "foxglove.Grid",
                    "frameId": "ned",
                    "size": 20,
                    "divisions": 20,
                    "lineWidth": 1,
                    "color": "#248eff",
                    "position": [0, 0, 0],
                    "rotation": [0, 0, 0],
                }
            },
            "publish": {},
        },
        "Plot!depth": _plot(
            "Depth (m, down)",
            [
                (f"{p}/vehicle/tf.transforms[0].translation.z", "vehicle depth (ned z)"),
                (f"{p}/manipulator/state.depth_m", "depth used by the arm"),
            ],
        ),
        "Plot!attitude": _plot(
            "Attitude (rad)",
            [
                (f"{p}/vehicle/telemetry.yaw_rad", "yaw"),
                (f"{p}/vehicle/telemetry.pitch_rad", "pitch"),
                (f"{p}/vehicle/telemetry.roll_rad", "roll"),
            ],
        ),
        "Plot!pressures": _plot("Arm pressures vs setpoints (Pa, gauge)", pressures),
        "StateTransitions!mission": {
            "paths": [
                {"value": f"{p}/sequencer/state.state", "timestampMethod": "receiveTime"},
                {"value": f"{p}/manipulator/state.motion", "timestampMethod": "receiveTime"},
                {"value": f"{p}/manipulator/state.gripper", "timestampMethod": "receiveTime"},
                {"value": f"{p}/vehicle/telemetry.mode", "timestampMethod": "receiveTime"},
            ],
            "isSynced": True,
        },
        "RosOut!vehicle": {
            "searchTerms": [],
            "minLogLevel": 2,
            "topicToRender": f"{p}/vehicle/log",
        },
    }
    mosaic = {
        "direction": "row",
        "splitPercentage": 34,
        "first": {
            "direction": "column",
            "first": "Image!top",
            "second": "Image!side",
            "splitPercentage": 50,
        },
        "second": {
            "direction": "column",
            "splitPercentage": 55,
            "first": {
                "direction": "row",
                "first": "3D!vehicle",
                "second": {
                    "direction": "column",
                    "first": "StateTransitions!mission",
                    "second": "RosOut!vehicle",
                    "splitPercentage": 50,
                },
                "splitPercentage": 65,
            },
            "second": {
                "direction": "row",
                "splitPercentage": 33,
                "first": "Plot!depth",
                "second": {
                    "direction": "row",
                    "first": "Plot!pressures",
                    "second": "Plot!attitude",
                    "splitPercentage": 60,
                },
            },
        },
    }
    return {
        "configById": config,
        "globalVariables": {},
        "userNodes": {},
        "playbackConfig": {"speed": 1.0},
        "layout": mosaic,
    }


def panel_ids(node: Any) -> list[str]:
    """Every panel id in a mosaic tree."""
    if isinstance(node, str):
        return [node]
    return panel_ids(node["first"]) + panel_ids(node["second"])


def main(argv: list[str]) -> int:
    sys.stdout.write(json.dumps(layout(argv[0] if argv else "rov1"), indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
