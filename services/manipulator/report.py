"""What the manipulator publishes (pure): its state, a Foxglove scene and its frames.

The model's tip estimate comes from the *measured* pressures: the driver's readback minus the
water head, through the calibration and the forward kinematics. It is where the model believes
the tip is; sim/arm/truth (or cameras) say where it really is.
"""

from __future__ import annotations

import numpy as np

from services.manipulator.controller import ArmController
from services.manipulator.driver import DriverSession
from shared.frames import R_ARM_FROM_BODY, quaternion_from_matrix
from shared.kinematics import Calibration, backbone, forward
from shared.messages import ArmState, FrameTransform, FrameTransforms, SceneUpdate, Time
from shared.messages.foxglove import (
    Color,
    Duration,
    LinePrimitive,
    Point3,
    Pose,
    Quaternion,
    SceneEntity,
    SpherePrimitive,
    Vector3,
    identity_pose,
)


def estimate(
    ctrl: ArmController, calibration: Calibration, points_per_segment: int = 8
) -> tuple[np.ndarray, np.ndarray] | None:
    """(tip (3,), backbone (M, 3)) of the model from the measured pressures, or None."""
    if ctrl.measured_pa is None:
        return None
    diff = ctrl.measured_pa[np.array(ctrl.cfg.arm_channels)] - ctrl.head_pa
    top = np.array(
        [calibration.bending.pressure_pa[-1]] * 3 + [calibration.elongation.pressure_pa[-1]]
    )
    lengths = calibration.pressures_to_lengths(np.clip(diff, 0.0, top))
    g = ctrl.planner.geometry
    return forward(lengths, g), backbone(lengths, g, points_per_segment)


def arm_state(
    ctrl: ArmController,
    session: DriverSession,
    port: str,
    now_s: float,
    stamp_ns: int,
    est: tuple[np.ndarray, np.ndarray] | None,
) -> ArmState:
    phase, progress = ctrl.progress_at(now_s)
    age = ctrl.depth_age_s(now_s)
    faults = list(ctrl.faults.values())
    if session.fault and not session.connected:
        faults.append(session.fault)
    refuse = ctrl.refusal(now_s)
    p0 = [] if ctrl.p0 is None else [*ctrl.p0.tolist(), ctrl.gripper_p0 or 0.0]
    return ArmState(
        stamp_ns=stamp_ns, motion=ctrl.mode, command_id=ctrl.command_id, phase=phase,
        progress=progress, target_m=[] if ctrl.target_m is None else ctrl.target_m.tolist(),
        setpoint_m=ctrl.point_m.tolist(),
        tip_estimate_m=[] if est is None else est[0].tolist(),
        backbone_m=[] if est is None else est[1].tolist(), differential_pa=p0,
        setpoints_pa=ctrl.gauge_pa.tolist(),
        measured_pa=[] if session.readback is None else list(session.readback.pressures_pa),
        gripper=ctrl.gripper_mode, gripper_command_id=ctrl.gripper_command_id, faults=faults,
        link=session.state, driver=f"{port} {session.describe()}".strip(),
        driver_status=session.flags(), depth_m=ctrl.arm_depth_m,
        depth_age_s=-1.0 if age is None else age, motion_allowed=not refuse, refuse_reason=refuse,
    )  # fmt: skip


def _sphere(p: np.ndarray, size: float, color: Color) -> SpherePrimitive:
    pose = Pose(position=Vector3(*map(float, p)), orientation=Quaternion(0.0, 0.0, 0.0, 1.0))
    return SpherePrimitive(pose=pose, size=Vector3(size, size, size), color=color)


def scene(
    ctrl: ArmController,
    est: tuple[np.ndarray, np.ndarray] | None,
    stamp_ns: int,
    lifetime_s: float = 1.0,
) -> SceneUpdate:
    """The model backbone (black), tip estimate (red) and target (blue) in arm_mount."""
    t = Time.from_ns(stamp_ns)
    lines, spheres = [], []
    if est is not None:
        pts = [Point3(*map(float, p)) for p in est[1]]
        lines.append(LinePrimitive(type=0, pose=identity_pose(), thickness=0.034,
                                   scale_invariant=False, points=pts,
                                   color=Color(0.1, 0.1, 0.1, 0.9)))  # fmt: skip
        spheres.append(_sphere(est[0], 0.012, Color(0.9, 0.1, 0.1, 1.0)))
    if ctrl.target_m is not None:
        spheres.append(_sphere(ctrl.target_m, 0.010, Color(0.1, 0.3, 0.9, 0.8)))
    entity = SceneEntity(timestamp=t, frame_id="arm_mount", id="manipulator",
                         lifetime=Duration(int(lifetime_s), int(lifetime_s % 1 * 1e9)),
                         frame_locked=True, lines=lines, spheres=spheres)  # fmt: skip
    return SceneUpdate(entities=[entity])


def transforms(
    mount_m: tuple[float, float, float], tip_m: np.ndarray | None, stamp_ns: int
) -> FrameTransforms:
    """base_link -> arm_mount (the mount; arm = R_x(pi) body) and arm_mount -> gripper."""
    t = Time.from_ns(stamp_ns)
    q = quaternion_from_matrix(R_ARM_FROM_BODY.T)
    out = [
        FrameTransform(
            timestamp=t,
            parent_frame_id="base_link",
            child_frame_id="arm_mount",
            translation=Vector3(*map(float, mount_m)),
            rotation=Quaternion(*q),
        )
    ]
    if tip_m is not None:
        out.append(FrameTransform(timestamp=t, parent_frame_id="arm_mount", child_frame_id="gripper",
                                  translation=Vector3(*map(float, tip_m)),
                                  rotation=Quaternion(0.0, 0.0, 0.0, 1.0)))  # fmt: skip
    return FrameTransforms(transforms=out)
