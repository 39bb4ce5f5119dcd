"""sim.vehicle: the simulated ROV and its ArduSub autopilot, flown over MAVLink like SITL.

Physics (sim/vehicle/physics.py), sensors, the ArduSub behaviour (autopilot.py, pilot.py,
controllers.py) and its MAVLink side (gcs.py, telemetry.py, streams.py) are pure; runner.py
wires them to a MAVLink endpoint and a clock; service.py is the component on the bus; cli.py
runs it alone (``seapick sim vehicle``). See docs/sim-vehicle.md.

The world keys (``depth_m``, ``current_mps``, ``world_seed``, ...) are sim/world's
WORLD_PARAMS: give every sim component the same values and they share one seabed and current.
"""

from shared.config import Params, param
from shared.runtime import Component
from shared.security.mavlink_signing import key_file_problem
from sim.vehicle.params import check_ardusub_params
from sim.world.params import WORLD_PARAMS

OWN_PARAMS = (
    param(
        "autopilot",
        str,
        "twin",
        choices=("twin", "ardusub-sitl"),
        help="who flies the vehicle: the ArduSub twin, or the real firmware (ArduSub SITL, a "
        "child process) on the twin's physics in lockstep; MAVLink is then SITL's, on tcp "
        "127.0.0.1:5760+10N",
    ),
    param(
        "sitl_launcher",
        str,
        "",
        help="ardusub-sitl: the ArduSub SITL launcher (../shared/ardusub/run); empty: the "
        "ARDUSUB_SITL environment variable",
    ),
    param(
        "sitl_instance",
        int,
        0,
        min=0,
        max=255,
        help="ardusub-sitl: SITL's INSTANCE N (MAVLink tcp 5760+10N, JSON physics udp "
        "9002+10N); seapick dive picks a free one",
    ),
    param(
        "sitl_speedup",
        int,
        1000,
        min=1,
        max=100_000,
        help="ardusub-sitl: SITL's SPEEDUP, its own ceiling on wall time; large, so that only "
        "the lockstep paces the firmware",
    ),
    param(
        "sitl_rate_hz",
        int,
        400,
        unit="Hz",
        min=400,
        max=2000,
        help="ardusub-sitl: physics steps per second of sim time (SIM_RATE_HZ; at least "
        "ArduSub's 400 Hz loop)",
    ),
    param(
        "mavlink",
        str,
        "udpout:127.0.0.1:14550",
        help="MAVLink endpoint: tcpin:HOST:PORT (like SITL's tcp 5760), tcp:, udpin:, udpout:",
    ),
    param(
        "mavlink_signing_key_file",
        str,
        "",
        validate=key_file_problem,
        help="MAVLink 2 signing key (`seapick keys mavlink`): sign everything and ignore "
        "unsigned or wrongly signed frames, as ArduSub after SETUP_SIGNING; empty: off "
        "(SETUP_SIGNING still turns it on)",
    ),
    param(
        "physics_rate_hz",
        float,
        50.0,
        unit="Hz",
        min=20.0,
        max=400.0,
        help="fixed physics and autopilot step, in sim time",
    ),
    param(
        "truth_rate_hz",
        float,
        20.0,
        unit="Hz",
        min=1.0,
        max=200.0,
        help="rate of sim/vehicle/truth, in sim time",
    ),
    param("seed", int, 0, min=0, max=2**31 - 1, help="seed of the sensor noise"),
    param(
        "sensor_noise", bool, True, help="add sensor noise (pressure, compass, DVL, echosounder)"
    ),
    param(
        "dvl",
        bool,
        True,
        help="fit a DVL (Water Linked A50: bottom velocity, local position); false: none, as "
        "on a BlueROV2 without one (no LOCAL_POSITION_NED)",
    ),
    param(
        "start_north_m", float, 0.0, unit="m", min=-1000.0, max=1000.0, help="start position (ned)"
    ),
    param(
        "start_east_m", float, 0.0, unit="m", min=-1000.0, max=1000.0, help="start position (ned)"
    ),
    param(
        "start_depth_m",
        float,
        0.15,
        unit="m",
        min=0.0,
        max=100.0,
        help="start depth of the vehicle's centre (0.15: floating at the surface)",
    ),
    param("start_heading_deg", float, 0.0, unit="deg", min=0.0, max=360.0, help="start heading"),
    param(
        "buoyancy_n",
        float,
        1.0,
        unit="N",
        min=-20.0,
        max=20.0,
        help="net buoyancy when submerged (positive floats up)",
    ),
    param(
        "skid_height_m",
        float,
        0.0,
        unit="m",
        min=0.0,
        max=0.6,
        help="landing skids / legs under the hull: a landed hull's bottom is this high above "
        "the seabed (its friction on the sand is the world's sand_friction)",
    ),
    param(
        "water_density_kg_m3",
        float,
        1025.0,
        unit="kg/m3",
        min=990.0,
        max=1050.0,
        help="water density for pressure and buoyancy (1025: sea water)",
    ),
    param(
        "origin_lat_deg", float, 38.87, unit="deg", min=-90.0, max=90.0, help="EKF origin latitude"
    ),
    param(
        "origin_lon_deg",
        float,
        121.6,
        unit="deg",
        min=-180.0,
        max=180.0,
        help="EKF origin longitude",
    ),
    param(
        "origin_delay_s",
        float,
        3.0,
        unit="s",
        min=-1.0,
        max=3600.0,
        help="the EKF origin is set this long after boot (negative: only by SET_GPS_GLOBAL_ORIGIN)",
    ),
    param(
        "ahrs_init_s",
        float,
        1.0,
        unit="s",
        min=0.0,
        max=60.0,
        help="after boot, arming is refused this long (AHRS not healthy yet)",
    ),
    param(
        "pilot_input_failsafe",
        bool,
        False,
        help="run ArduSub's pilot-input failsafe (real hardware does; SITL never does)",
    ),
    param(
        "drop_tcp_on_reboot",
        bool,
        True,
        help="a reboot closes TCP clients and refuses new ones until it is back (as SITL restarting)",
    ),
    param(
        "ardusub",
        dict,
        {},
        help="ArduSub parameter overrides at boot, e.g. {FS_GCS_ENABLE = 3}",
        validate=check_ardusub_params,
    ),
)
PARAMS = Params((*OWN_PARAMS, *WORLD_PARAMS.items))

COMPONENT = Component(
    "sim.vehicle",
    PARAMS,
    "sim.vehicle.service:run",
    "the simulated ROV and its ArduSub autopilot (MAVLink like SITL)",
)
