"""sim.pneumatic: the multi-channel pneumatic driver, simulated behind a pty serial port."""

from shared.config import Params, param
from shared.runtime import Component

PARAMS = Params((
    param("port", str, "/tmp/seapick-{vehicle}-pneumatic",
          help="symlink created to the pty's slave end ({vehicle} is filled in); the manipulator "
               "opens this path like /dev/ttyUSB0"),
    param("rate_hz", float, 100.0, unit="Hz", min=50.0, max=2000.0,
          help="loop rate of the simulated firmware (physics is sub-stepped at 5 ms)"),
    param("readback_hz", int, 100, unit="Hz", min=50, max=250,
          help="rate of READBACK frames (measured pressures, status)"),
    param("truth_hz", float, 50.0, unit="Hz", min=1.0, max=200.0,
          help="rate of sim/pneumatic/truth"),
    param("valve_tau_s", float, 0.1, unit="s", min=0.005, max=2.0,
          help="time constant of each proportional valve"),
    param("valve_gain_error", float, 0.03, min=0.0, max=0.2,
          help="each valve's gain is drawn in 1 +- this (the PID removes it)"),
    param("sensor_noise_pa", float, 200.0, unit="Pa", min=0.0, max=10000.0,
          help="standard deviation of the pressure sensors' noise"),
    param("kp", float, 1.5, min=0.0, max=20.0, help="proportional gain of the per-channel PID"),
    param("ki_per_s", float, 15.0, unit="1/s", min=0.0, max=500.0,
          help="integral gain of the per-channel PID"),
    param("watchdog_s", float, 0.5, unit="s", min=0.05, max=5.0,
          help="vent every channel when no valid frame arrives for this long"),
    param("seed", int, 1, help="random seed (valve gains, sensor noise)"),
))  # fmt: skip

COMPONENT = Component(
    "sim.pneumatic",
    PARAMS,
    "sim.pneumatic.service:run",
    "the 10-channel pneumatic driver (PID, valves, watchdog) on a pty",
)
