"""logger: records every seapick key into MCAP dive logs (one file set per dive).

See docs/logging.md. The tools that read the logs are ``seapick log``, ``seapick replay`` and
``seapick foxglove``.
"""

from shared.config import Params, param
from shared.runtime import Component

PARAMS = Params(
    (
        param("directory", str, "logs", help="where dive folders are written"),
        param(
            "extra_keys",
            list,
            [],
            item_type=str,
            help="more key expressions to record besides seapick/<vehicle>/**, e.g. a BlueOS "
            "vehicle's",
        ),
        param(
            "exclude_keys",
            list,
            [],
            item_type=str,
            help="key expressions not to record (e.g. seapick/rov1/sim/camera/**)",
        ),
        param(
            "trigger",
            str,
            "always",
            choices=("always", "armed", "mission", "field", "command"),
            help="when a dive (one file set) starts and stops",
        ),
        param(
            "trigger_key",
            str,
            "",
            help="key (relative to seapick/<vehicle>/) watched by the "
            "trigger; default: vehicle/telemetry (armed), sequencer/state (mission)",
        ),
        param(
            "trigger_field", str, "", help="dotted field of that message; default: armed / state"
        ),
        param(
            "trigger_idle",
            list,
            [],
            item_type=str,
            help="field values that mean 'not diving' (empty: a false value means not diving)",
        ),
        param(
            "stop_delay_s",
            float,
            10.0,
            unit="s",
            min=0.0,
            max=600.0,
            help="the trigger must be off this long before the dive ends",
        ),
        param(
            "pre_roll_s",
            float,
            2.0,
            unit="s",
            min=0.0,
            max=30.0,
            help="keep this much before a dive starts and put it at the start of the dive",
        ),
        param(
            "split_size_mib",
            float,
            1024.0,
            unit="MiB",
            min=1.0,
            max=1e6,
            help="start a new part past this size",
        ),
        param(
            "split_time_s",
            float,
            1800.0,
            unit="s",
            min=1.0,
            max=86400.0,
            help="start a new part after this long",
        ),
        param("chunk_kib", int, 1024, unit="KiB", min=16, max=65536, help="MCAP chunk size"),
        param(
            "compression", str, "zstd", choices=("zstd", "lz4", "none"), help="chunk compression"
        ),
        param(
            "zstd_level",
            int,
            1,
            min=1,
            max=19,
            help="zstd level: 1 is ~3x faster than 3 on camera frames for the same size",
        ),
        param(
            "flush_interval_s",
            float,
            0.5,
            unit="s",
            min=0.05,
            max=0.9,
            help="close the open chunk and hand it to the OS this often (bounds the loss on "
            "kill -9)",
        ),
        param(
            "fsync_interval_s",
            float,
            5.0,
            unit="s",
            min=0.0,
            max=600.0,
            help="fsync this often against power loss (0: only at the end of a part)",
        ),
        param(
            "stop_at_summary",
            bool,
            False,
            help="the dive's log ends with the mission's summary (sequencer/summary): the "
            "stack's shutdown after it is not recorded (sim: one seed, one log)",
        ),
        param(
            "resume_window_s",
            float,
            120.0,
            unit="s",
            min=0.0,
            max=3600.0,
            help="a restarted logger continues the dive it left open if it wrote within this",
        ),
        param(
            "queue_mib",
            float,
            256.0,
            unit="MiB",
            min=1.0,
            max=16384.0,
            help="memory for samples waiting for the disk; beyond it samples are dropped",
        ),
        param(
            "queue_samples",
            int,
            200_000,
            min=100,
            max=10_000_000,
            help="samples waiting for the disk at most",
        ),
        param("launch_file", str, "", help="launch file to attach (default: the one launched)"),
        param(
            "calibration_file",
            str,
            "",
            help="arm calibration to attach (default: the shipped calibration)",
        ),
        param("attach", list, [], item_type=str, help="more files to attach to every part"),
        param("status_hz", float, 1.0, unit="Hz", min=0.1, max=10.0, help="logger/status rate"),
    )
)

COMPONENT = Component(
    "logger",
    PARAMS,
    "services.logger.service:run",
    "records every seapick key into MCAP dive logs",
    sim_time=False,
    history_exclude_param="exclude_keys",
)
