"""services.teleop: gamepad (SDL2) or keyboard teleop from the surface, the control lease, and
the surface page (live cameras and HUD). See docs/teleop.md."""

from shared.config import Params, param
from shared.runtime import Component

PARAMS = Params((
    param("station", str, "", help="this surface station's id (teleop/<station>/...; default: the host name)"),
    param("input", str, "auto", choices=("auto", "sdl", "keyboard", "none"),
          help="auto: an SDL gamepad, falling back to the keyboard when stdin is a terminal"),
    param("pad", str, "", help="use the first pad whose name contains this (or whose SDL GUID is this)"),
    param("mapping_file", str, "", help="TOML mapping over the default (axes, inversion, deadzone, expo, buttons)"),
    param("sdl_mappings_file", str, "", help="extra SDL game-controller mappings (gamecontrollerdb.txt format)"),
    param("poll_hz", float, 250.0, unit="Hz", min=25.0, max=1000.0, help="input poll rate (a stick change is sent at once)"),
    param("manual_rate_hz", float, 25.0, unit="Hz", min=5.0, max=50.0, help="vehicle/manual stream rate while holding the lease"),
    param("gain", float, 0.5, min=0.1, max=1.0, help="starting gain (scales every stick; gain up/down change it)"),
    param("gain_step", float, 0.1, min=0.01, max=0.5, help="gain up/down step"),
    param("recentre_s", float, 0.2, unit="s", min=0.0, max=2.0,
          help="after a (re)connect the sticks must be centred this long before they are obeyed"),
    param("arm_speed_m_s", float, 0.06, unit="m/s", min=0.001, max=0.2,
          help="gripper target speed at full stick and full gain (arm mode)"),
    param("arm_send_hz", float, 10.0, unit="Hz", min=1.0, max=50.0, help="manipulator/cmd/goto rate while the target moves"),
    param("lease_timeout_s", float, 2.0, unit="s", min=0.5, max=30.0,
          help="a holder silent this long has left: its lease may be taken without asking"),
    param("auto_acquire", bool, True, help="take the lease at start when nobody holds it"),
    param("page", bool, True, help="serve the surface page"),
    param("http_host", str, "127.0.0.1", help="address the page is served on (0.0.0.0: every interface)"),
    param("http_port", int, 8088, min=0, max=65535, help="page port (0: any free port, logged)"),
    param("cameras", list, ["side", "top"], item_type=str, help="cameras shown on the page (the first large)"),
    param("status_hz", float, 2.0, unit="Hz", min=0.5, max=20.0, help="teleop/<station>/status and teleop/lease rate"),
    param("command_timeout_s", float, 3.0, unit="s", min=0.5, max=30.0, help="how long a button's command may take"),
))  # fmt: skip

# Teleop is the pilot's real time: it stays on the wall clock in a simulation.
COMPONENT = Component(
    "teleop",
    PARAMS,
    "services.teleop.service:run",
    "gamepad teleop, control lease, surface page",
    sim_time=False,
)
