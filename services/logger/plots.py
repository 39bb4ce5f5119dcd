"""``seapick log plot``: the dive at a glance, as an HTML report and PNGs.

Panels: depth profile, heading, vehicle track, arm tip vs target, pressures vs setpoints, and
the mission state timeline with pick/place events. Each panel reads named fields of named
topics (the table below); a panel whose topics are not in the log says so instead of failing.
Time is seconds from the start of the log (receive time, so every topic shares one axis).
"""

from __future__ import annotations

import base64
import html
import io
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from services.logger.info import LogInfo
from services.logger.logfile import DiveLog
from services.logger.selection import matches

NS = 1e9
TELEMETRY = "vehicle/telemetry"
ARM = "manipulator/state"
STATE = "sequencer/state"
EVENT = "sequencer/event"
EVENT_STYLE = {
    "pick_attempt": ("v", "tab:orange"),
    "place": ("s", "tab:blue"),
    "abort": ("x", "tab:red"),
    "failsafe": ("x", "tab:red"),
    "target_seen": (".", "tab:gray"),
}
_FIELDS = {
    TELEMETRY: (
        "depth_m",
        "depth_target_m",
        "seabed_depth_m",
        "heading_rad",
        "heading_target_rad",
        "position_ned_m",
        "goto_target_ned_m",
    ),
    ARM: ("tip_estimate_m", "target_m", "setpoint_m", "setpoints_pa", "measured_pa"),
    STATE: ("state",),
    EVENT: ("kind", "ok", "detail", "position_ned_m"),
}


@dataclass
class Columns:
    """One topic's fields over time (None where a message did not have the value)."""

    t: list[float] = field(default_factory=list)
    values: dict[str, list[Any]] = field(default_factory=dict)

    def array(self, name: str, width: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(times, values) where the field is present; vectors as (n, width) float arrays."""
        keep = [
            (t, v) for t, v in zip(self.t, self.values.get(name, []), strict=False) if v is not None
        ]
        if width is not None:
            keep = [(t, v) for t, v in keep if isinstance(v, list) and len(v) >= width]
        if not keep:
            return np.zeros(0), np.zeros((0, width) if width else 0)
        ts, vs = zip(*keep, strict=True)
        vals = np.array([v[:width] for v in vs], float) if width else np.array(vs, dtype=object)
        return np.array(ts), vals

    def numbers(self, name: str) -> tuple[np.ndarray, np.ndarray]:
        ts, vs = self.array(name)
        ok = np.array([isinstance(v, int | float) and not isinstance(v, bool) for v in vs], bool)
        return ts[ok], vs[ok].astype(float) if ok.any() else np.zeros(0)


def collect(log: DiveLog, start_ns: int) -> dict[str, Columns]:
    """One pass over the log for every field a panel reads."""
    channels = log.channels()
    wanted = {t: rel for t in channels for rel in _FIELDS if matches(t, (f"*/*/{rel}", rel))}
    out = {rel: Columns() for rel in _FIELDS}
    for m in log.messages(set(wanted)):
        cols = out[wanted[m.channel.topic]]
        try:
            doc = m.json()
        except ValueError:
            continue
        cols.t.append((m.log_time_ns - start_ns) / NS)
        for name in _FIELDS[wanted[m.channel.topic]]:
            cols.values.setdefault(name, []).append(
                doc.get(name) if isinstance(doc, dict) else None
            )
    return out


# -- panels ------------------------------------------------------------------------------


def _no_data(ax, what: str) -> None:
    ax.text(
        0.5,
        0.5,
        f"no {what} in this log",
        ha="center",
        va="center",
        transform=ax.transAxes,
        color="gray",
    )


def depth_panel(ax, data: dict[str, Columns]) -> bool:
    tel = data[TELEMETRY]
    drawn = False
    for name, style, label in (
        ("depth_m", "-", "depth"),
        ("depth_target_m", "--", "target"),
        ("seabed_depth_m", ":", "seabed"),
    ):
        t, v = tel.numbers(name)
        if len(t):
            ax.plot(t, v, style, label=label)
            drawn = True
    ax.invert_yaxis()
    ax.set(title="Depth profile", xlabel="time (s)", ylabel="depth (m)")
    return drawn


def heading_panel(ax, data: dict[str, Columns]) -> bool:
    tel = data[TELEMETRY]
    drawn = False
    for name, style, label in (
        ("heading_rad", "-", "heading"),
        ("heading_target_rad", "--", "target"),
    ):
        t, v = tel.numbers(name)
        if len(t):
            ax.plot(t, np.degrees(v) % 360.0, style, label=label)
            drawn = True
    ax.set(title="Heading", xlabel="time (s)", ylabel="heading (deg from north)", ylim=(0, 360))
    return drawn


def track_panel(ax, data: dict[str, Columns]) -> bool:
    _, p = data[TELEMETRY].array("position_ned_m", 2)
    drawn = len(p) > 0
    if drawn:
        ax.plot(p[:, 1], p[:, 0], "-", label="track")
        ax.plot(p[:1, 1], p[:1, 0], "go", label="start")
        ax.plot(p[-1:, 1], p[-1:, 0], "ks", label="end")
    _, g = data[TELEMETRY].array("goto_target_ned_m", 2)
    if len(g):
        ax.plot(g[:, 1], g[:, 0], "x", color="tab:orange", label="goto targets")
    ev = data[EVENT]
    _, pos = ev.array("position_ned_m", 2)
    kinds_at = [
        k
        for k, v in zip(
            ev.values.get("kind", []), ev.values.get("position_ned_m", []), strict=False
        )
        if isinstance(v, list) and len(v) >= 2
    ]
    for kind in ("pick_attempt", "place"):
        sel = np.array([k == kind for k in kinds_at], bool)
        if sel.any():
            marker, color = EVENT_STYLE[kind]
            ax.plot(pos[sel, 1], pos[sel, 0], marker, color=color, label=kind)
    ax.set(title="Vehicle track (NED)", xlabel="east (m)", ylabel="north (m)")
    ax.set_aspect("equal", adjustable="datalim")
    return drawn


def arm_panel(ax, data: dict[str, Columns]) -> bool:
    arm = data[ARM]
    t, tip = arm.array("tip_estimate_m", 3)
    if not len(t):
        return False
    for i, (axis, color) in enumerate(
        zip("xyz", ("tab:red", "tab:green", "tab:blue"), strict=True)
    ):
        ax.plot(t, tip[:, i] * 1000, "-", color=color, label=f"tip {axis}")
    ts, target = arm.array("setpoint_m", 3)
    if not len(ts):
        ts, target = arm.array("target_m", 3)
    for i, color in enumerate(("tab:red", "tab:green", "tab:blue")):
        if len(ts):
            ax.plot(ts, target[:, i] * 1000, "--", color=color, alpha=0.7)
    ax.set(title="Arm tip (solid) vs target (dashed), arm_mount", xlabel="time (s)", ylabel="mm")
    return True


def pressure_panel(ax, data: dict[str, Columns]) -> bool:
    arm = data[ARM]
    tm, measured = arm.array("measured_pa", 1)
    if not len(tm):
        return False
    width = min(len(v) for v in arm.values["measured_pa"] if isinstance(v, list) and v)
    tm, measured = arm.array("measured_pa", width)
    ts, setpoints = arm.array("setpoints_pa", width)
    used = [
        i
        for i in range(width)
        if np.any(measured[:, i] != 0) or (len(ts) and np.any(setpoints[:, i] != 0))
    ]
    colors = [f"C{i % 10}" for i in range(width)]
    for i in used or range(min(width, 4)):
        ax.plot(tm, measured[:, i] / 1000, "-", color=colors[i], label=f"ch {i}")
        if len(ts):
            ax.plot(ts, setpoints[:, i] / 1000, "--", color=colors[i], alpha=0.7)
    ax.set(title="Pressures (solid) vs setpoints (dashed)", xlabel="time (s)", ylabel="kPa (gauge)")
    return True


def timeline_panel(ax, data: dict[str, Columns]) -> bool:
    t, states = data[STATE].array("state")
    ev = data[EVENT]
    if not len(t) and not ev.t:
        return False
    names: list[str] = []
    if len(t):
        names = list(dict.fromkeys(str(s) for s in states))
        level = {n: i for i, n in enumerate(names)}
        ax.step(t, [level[str(s)] for s in states], where="post", color="tab:gray")
        ax.set_yticks(range(len(names)), names)
    top = len(names)
    for tt, kind, ok in zip(ev.t, ev.values.get("kind", []), ev.values.get("ok", []), strict=False):
        if kind == "pick_result":
            marker, color = ("^", "tab:green") if ok else ("x", "tab:red")
        elif kind in EVENT_STYLE:
            marker, color = EVENT_STYLE[kind]
        else:
            continue
        ax.plot([tt], [top], marker, color=color, markersize=8)
    handles = [ax.plot([], [], m, color=c, label=k)[0] for k, (m, c) in EVENT_STYLE.items()]
    handles += [
        ax.plot([], [], "^", color="tab:green", label="picked")[0],
        ax.plot([], [], "x", color="tab:red", label="pick failed")[0],
    ]
    ax.legend(handles=handles, loc="upper left", fontsize=7, ncol=4)
    ax.set(title="Mission state and events", xlabel="time (s)")
    return True


@dataclass(frozen=True)
class Panel:
    name: str
    what: str
    draw: Callable[[Any, dict[str, Columns]], bool]


PANELS = (
    Panel("depth", "vehicle/telemetry depth", depth_panel),
    Panel("heading", "vehicle/telemetry heading", heading_panel),
    Panel("track", "vehicle/telemetry local position", track_panel),
    Panel("arm", "manipulator/state tip estimate", arm_panel),
    Panel("pressures", "manipulator/state pressures", pressure_panel),
    Panel("timeline", "sequencer/state or sequencer/event", timeline_panel),
)


def render(
    log: DiveLog, info: LogInfo, html_path: Path | None, png_dir: Path | None
) -> dict[str, bool]:
    """Draw every panel; write the HTML report and/or PNGs. Returns which panels had data."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    data = collect(log, info.start_ns)
    images: dict[str, bytes] = {}
    drawn: dict[str, bool] = {}
    for panel in PANELS:
        fig, ax = plt.subplots(figsize=(9, 4) if panel.name != "track" else (7, 6), dpi=100)
        drawn[panel.name] = bool(panel.draw(ax, data))
        if not drawn[panel.name]:
            _no_data(ax, panel.what)
        elif ax.get_legend() is None and ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png")
        plt.close(fig)
        images[panel.name] = buf.getvalue()
        if png_dir is not None:
            png_dir.mkdir(parents=True, exist_ok=True)
            (png_dir / f"{panel.name}.png").write_bytes(images[panel.name])
    if html_path is not None:
        html_path.parent.mkdir(parents=True, exist_ok=True)
        html_path.write_text(report_html(info, images, drawn))
    return drawn


def report_html(info: LogInfo, images: dict[str, bytes], drawn: dict[str, bool]) -> str:
    esc = html.escape
    dive = next((d for _f, n, d in info.metadata if n == "seapick.dive"), {})
    rows = "".join(f"<tr><th>{esc(k)}</th><td>{esc(str(v))}</td></tr>" for k, v in dive.items())
    topics = "".join(
        f"<tr><td>{esc(t.topic)}</td><td>{esc(t.schema)}</td><td>{t.count}</td>"
        f"<td>{t.rate_hz():.2f}</td><td>{len(t.gaps())}</td></tr>"
        for t in sorted(info.topics.values(), key=lambda s: s.topic)
    )
    figures = "".join(
        f"<figure><img alt='{esc(name)}' src='data:image/png;base64,{base64.b64encode(png).decode()}'>"
        f"<figcaption>{esc(name)}{'' if drawn[name] else ' (no data)'}</figcaption></figure>"
        for name, png in images.items()
    )
    minutes = info.duration_s / 60.0
    title = esc(dive.get("dive_id", "dive log"))
    return f"""<!doctype html>
<html><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;margin:2em}}table{{border-collapse:collapse}}
td,th{{border:1px solid #ccc;padding:2px 6px;text-align:left;font-size:13px}}
figure{{display:inline-block;margin:1em}}</style></head><body>
<h1>{title}</h1>
<p>{info.messages} messages, {math.floor(minutes)} min {info.duration_s - 60 * math.floor(minutes):.1f} s,
{len(info.files)} file(s), {len(info.events)} mission events, {len(info.part_gaps)} restarts.</p>
<table>{rows}</table>
<h2>Plots</h2>{figures}
<h2>Topics</h2><table><tr><th>topic</th><th>schema</th><th>messages</th><th>Hz</th><th>gaps</th></tr>{topics}</table>
</body></html>
"""
