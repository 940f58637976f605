"""The hexapod with its sensor head inside a :class:`~firebot.sim.building.Building`.

:class:`Robot` owns the physics (:class:`~firebot.sim.physics.HexapodPhysics` on the building's
model), the gait, both cameras (:class:`~firebot.sim.cameras.SensorHead`: a full-resolution
head for :meth:`Robot.capture` and a 160 × 120 one for the depth scans taken while walking) and
its own pose estimate (:class:`~firebot.mission.localisation.PoseEstimator`).

**Walking.** The project's tripod (``PRESETS["tripod"]``: its phase offsets, duty factor, swing
time, half-sine swing and smooth swing profile, the analytic leg IK) driven by a body velocity
command (forward speed, yaw rate) that may change every control step: stance feet move opposite
to the commanded body motion (translation plus the yaw rotation, as
:func:`~firebot.locomotion.gaits.generator.stroke_vectors` does for one stance), swing feet land
half a stroke ahead for the command of the moment. With a constant command this is the tripod
preset's foot path exactly (``firebot gait reference --gait tripod --yaw-rate W``); a varying
one never makes a foot jump. A pure-pursuit controller turns the path into the command: heading
error to a look-ahead point → yaw rate; slow down near the goal; turn in place past a large error.

**Stranded.** :class:`~firebot.locomotion.gaits.recovery.StuckMonitor` watches the estimated
progress along the heading while walking forward. On its alarm the robot emits ``stranded``,
backs off, emits ``recovered`` and returns ``WalkResult(reached=False, reason="stranded")`` so
the navigator marks the spot and re-plans around it.

**Scans.** Every ``scan_every_s`` of walking (and on every :meth:`Robot.capture` frame) depth is
turned into level-frame points (:class:`Scan`, with the registered thermal reading per point),
the pose estimate is corrected by matching them to the plan's walls, a ``pose`` event records
estimate and truth, and every listener in :attr:`Robot.scan_listeners` gets the scan (the
navigator maps obstacles and heat from it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from firebot.locomotion.gaits.generator import (
    PRESETS,
    GaitParams,
    leg_phases,
    swing_lift,
    swing_profile,
)
from firebot.locomotion.gaits.kinematics import (
    forward_kinematics,
    inverse_kinematics,
    neutral_foot_positions,
)
from firebot.locomotion.gaits.metrics import support_polygon_margin
from firebot.locomotion.gaits.recovery import StuckMonitor, StuckMonitorConfig
from firebot.mission.events import EventLog
from firebot.mission.localisation import (
    LocalisationConfig,
    PoseEstimator,
    level_points,
    scan_points,
    vertical_surface_mask,
    wrap_angle,
)
from firebot.mission.relearning import StrandedRelearnConfig, relearn_where_stranded
from firebot.sim.cameras import FrameSet, RGBDCameraConfig, SensorHead, SensorHeadConfig
from firebot.sim.model import STANDING_HEIGHT
from firebot.sim.physics import HexapodPhysics
from firebot.sim.thermal_registration import CameraPose


@dataclass(frozen=True)
class Pose2D:
    """A pose on the floor: x, y (m, world) and yaw (rad, + = counter-clockwise from +x)."""

    x: float
    y: float
    yaw: float

    @property
    def xy(self) -> np.ndarray:
        return np.array([self.x, self.y])

    def as_dict(self) -> dict:
        return {"x": round(self.x, 4), "y": round(self.y, 4), "yaw": round(self.yaw, 4)}


@dataclass(frozen=True)
class WalkResult:
    """How a walk ended."""

    reached: bool
    reason: str | None = None
    """None when reached; else ``stranded`` | ``timeout`` | ``no progress`` (``goal_stall_s``) |
    ``aborted: <the abort's reason>``."""
    sim_time_s: float = 0.0
    """Simulated time the walk took, s."""
    stuck_at: tuple[float, float] | None = None
    """Estimated (x, y) where the stuck monitor fired, m."""
    recovered_by: str | None = None
    """After a stranding: ``re-learned`` (the robot walks again where it was stuck: re-plan
    from here) or ``backed off`` (re-plan around the spot)."""
    stuck_heading: float | None = None
    """Estimated heading when the stuck monitor fired, rad (the obstacle lies ahead along it;
    re-learning and backing off may have turned the robot since)."""


@dataclass(frozen=True)
class RobotConfig:
    """Gait, path following, scans and localisation of the robot in the building."""

    stride_m: float = 0.06
    """Tripod stroke at full speed, m (GaitParams' default: 0.2 m/s planned, 0.21 measured)."""
    swing_time_s: float = 0.3
    step_height_m: float = 0.03
    """Swing clearance, m (low debris ≤ 3 cm is stepped over)."""
    max_yaw_rate_rad_s: float = 0.6
    """Fastest turn, rad/s (its stroke, 0.18 rad × 0.2 m ≈ 3.6 cm, stays inside the stride)."""
    yaw_gain: float = 1.5
    """Pure pursuit: yaw rate = gain × heading error, rad/s per rad."""
    lookahead_m: float = 0.35
    """Pure pursuit look-ahead along the path, m (about 1.5 body lengths)."""
    turn_in_place_rad: float = 0.6
    """Past this heading error the robot turns on the spot before walking on, rad."""
    slow_radius_m: float = 0.4
    """Within this of the goal, speed falls linearly (to ``min_speed_fraction``), m."""
    min_speed_fraction: float = 0.3
    goal_stall_s: float = 10.0
    """A walk whose goal has come no closer (by ``goal_stall_min_m``) for this long has stalled,
    s of sim time. Needed beside the stuck monitor, which sleeps while the robot slows for the
    goal: seed 14's robot stood 0.3 m short of a viewpoint, feet against low debris, for 270 s."""
    goal_stall_min_m: float = 0.05
    stall_s: float = 20.0
    stall_move_m: float = 0.25
    """A walk whose position estimate stays within ``stall_move_m`` for ``stall_s`` s of sim
    time ends with ``no progress`` wherever it is (the navigator blocks the way ahead and
    re-plans): the stuck monitor only watches while the robot walks straight on. Wide enough for
    the estimate's creep while the feet slip against an obstacle and the scans see no wall
    across the heading (~1 cm/s: seed 68 pushed 70 s against a wall with 0.1 m here), m."""
    goal_watch_m: float = 1.0
    """The stall watch runs within this of the goal, where the path runs straight to it, m."""
    close_enough_m: float = 0.35
    """A walk that stalls this close to its goal has arrived (a viewpoint 0.3 m off sees the
    same room), m; farther, it ends with ``no progress`` and the navigator re-plans."""
    odometry: str = "legs"
    """``legs``: the body's motion from the stance feet's measured displacement in the body
    frame (joint encoders through the forward kinematics, foot-contact switches), so the
    estimate stops when the body stalls; ``planned``: the gait's commanded advance."""
    odometry_scale: float = 1.0
    """Multiplies the odometry's translation (1: calibrated; the tests miscalibrate it)."""
    control_substeps: int = 5
    """Physics steps (2 ms) per gait update: a 100 Hz controller, as WalkerConfig."""
    stand_height_m: float = 0.10
    stand_reach_m: float = 0.15
    walk_pan_rad: float = 0.0
    walk_tilt_rad: float = 0.15
    """Head tilt while walking, rad down: walls and obstacles ahead both in view."""
    scan_every_s: float = 0.8
    """Depth scan period while walking, s of sim time (mapping + localisation)."""
    scan_width: int = 160
    scan_height: int = 120
    """Resolution of the walking scans' colour/depth stream (the full head is 640 × 480)."""
    scan_shadows: bool = False
    """Shadows and floor reflections in the walking scans' colour image. Off: a scan's colour
    only decides which depth pixels are too dark to match, which the surface's own colour
    decides, not the lamp's shadows; on CPU rendering they made a 160 × 120 colour render 82 ms
    instead of 24 (measured), and scans were half of a mission's rendering."""
    capture_settle_s: float = 0.3
    """Standing still after pointing the head before the first frame, s."""
    frame_interval_s: float = 0.1
    """Sim time between the frames of one capture, s."""
    capture_scan_stride: int = 4
    """Depth pixel stride of a full-resolution frame's scan (640 × 480 → 160 × 120)."""
    path_sample_s: float = 0.25
    """Period of the recorded path samples, s."""
    stuck: StuckMonitorConfig = field(default_factory=StuckMonitorConfig)
    back_off_s: float = 2.0
    """After a stranding (when re-learning did not free the robot), walk backwards this long at
    half speed, s (≈ 0.2 m)."""
    relearn_when_stranded: bool = True
    """On the stuck monitor's alarm, re-learn the support patterns online first
    (:mod:`firebot.mission.relearning`, the ``gait recover`` machinery); back off if that fails."""
    relearn: StrandedRelearnConfig = field(default_factory=StrandedRelearnConfig)
    localisation: LocalisationConfig = field(default_factory=LocalisationConfig)

    @property
    def walk_speed_m_s(self) -> float:
        """Planned tripod speed: stride over stance time (duty 1/2: stance = swing time)."""
        return self.stride_m / self.swing_time_s


HEAT_BLUR_HALO_PX = 3
"""Thermal pixels each side of a hot edge that the optics' blur can push past a heat threshold.

The Lepton's blur (σ = 1 px, :class:`~firebot.sim.thermal.ThermalCameraConfig`) mixes radiance,
and an 850 °C flame is ~25× as radiant in 8–14 µm as a 75 °C wall: 2 % of it lifts the wall's
reading past 100 °C, which the blur's tail reaches at 2σ, plus 1 px of resampling."""


def depth_horizon_m(points: np.ndarray) -> float | None:
    """How far the depth reached on a scan: its level points' (N, 3) largest horizontal range,
    m (None without points)."""
    if len(points) == 0:
        return None
    return float(np.hypot(points[:, 0], points[:, 1]).max())


def heat_reading(frame: FrameSet) -> np.ndarray:
    """(H, W) °C thermal reading on the colour pixels for mapping heat, NaN off the thermal view.

    The thermal image is eroded (minimum over ±``HEAT_BLUR_HALO_PX`` pixels) before registration,
    so that only surfaces hot across the blur's reach count: a door jamb in front of a fire reads
    its own temperature, not the flames' blur halo, while a fire's body (many pixels) stays hot.
    """
    import cv2

    from firebot.sim.thermal_registration import register_thermal

    size = 2 * HEAT_BLUR_HALO_PX + 1
    eroded = cv2.erode(np.ascontiguousarray(frame.thermal_c, np.float32), np.ones((size, size), np.uint8),
                       borderType=cv2.BORDER_REPLICATE)  # fmt: skip
    registered, _ = register_thermal(eroded, frame.depth, frame.rgbd_intrinsics, frame.rgbd_pose,
                                     frame.thermal_intrinsics, frame.thermal_pose)  # fmt: skip
    return registered


@dataclass(frozen=True)
class Scan:
    """Depth (and the thermal reading on it) in the robot's level frame, with the pose used."""

    time: float
    pose: Pose2D
    """The pose estimate after this scan's correction (the truth with ``oracle_pose``)."""
    points: np.ndarray
    """(N, 3) float32 level-frame points (x forward, y left, z up from the floor), m."""
    temperature_c: np.ndarray
    """(N,) float32 registered thermal reading at each point, °C (NaN outside the thermal view)."""

    def world_points(self) -> np.ndarray:
        """(N, 3) points in the world, placed with :attr:`pose`."""
        c, s = math.cos(self.pose.yaw), math.sin(self.pose.yaw)
        world = self.points.copy()
        world[:, 0] = c * self.points[:, 0] - s * self.points[:, 1] + self.pose.x
        world[:, 1] = s * self.points[:, 0] + c * self.points[:, 1] + self.pose.y
        return world


class TripodDriver:
    """The tripod preset under a body-velocity command that may change every control step."""

    def __init__(self, params: GaitParams, neutral_feet: np.ndarray, max_offset_m: float = 0.07):
        self.pattern = PRESETS["tripod"]
        self.params = params
        self.neutral = np.asarray(neutral_feet, float)  # (6, 3) torso frame
        self.stance_time = self.pattern.stance_time(params)
        self.max_offset_m = max_offset_m
        self.t = 0.0
        self.offsets = np.zeros((6, 2))  # feet from neutral, torso frame, m
        self.lift_start = np.zeros((6, 2))
        self.was_stance = np.ones(6, bool)
        self.heights = np.zeros(6)

    def targets(self, forward_m_s: float, yaw_rate: float, dt: float) -> np.ndarray:
        """(6, 3) torso-frame foot targets after ``dt`` s of the command."""
        self.t += dt
        phases = leg_phases(self.t, self.pattern, self.params)  # (6,)
        beta = self.pattern.duty_factor
        stance = phases < beta
        feet = self.neutral[:, :2] + self.offsets
        # stance feet move opposite to the body: translation plus rotation about the torso centre
        body = np.array([forward_m_s * dt, 0.0]) + yaw_rate * dt * np.stack([-feet[:, 1], feet[:, 0]], 1)
        self.offsets[stance] -= body[stance]
        lifting = ~stance & self.was_stance
        self.lift_start[lifting] = self.offsets[lifting]
        # a swing foot lands half this command's stroke ahead (stroke_vectors of one stance)
        neutral_xy = self.neutral[:, :2]
        stroke = np.zeros((6, 2))
        stroke[:, 0] = forward_m_s * self.stance_time
        stroke += yaw_rate * self.stance_time * np.stack([-neutral_xy[:, 1], neutral_xy[:, 0]], 1)
        s = np.where(stance, 0.0, (phases - beta) / (1.0 - beta))
        swing_xy = self.lift_start + (0.5 * stroke - self.lift_start) * swing_profile(s)[:, None]
        self.offsets[~stance] = swing_xy[~stance]
        norm = np.linalg.norm(self.offsets, axis=1, keepdims=True)
        self.offsets *= np.minimum(1.0, self.max_offset_m / np.maximum(norm, 1e-9))
        self.heights = np.where(stance, 0.0, swing_lift(s, self.params.step_height_m))
        self.was_stance = stance
        return self.hold_targets(self.heights)

    def hold_targets(self, heights: np.ndarray | None = None) -> np.ndarray:
        feet = self.neutral.copy()
        feet[:, :2] += self.offsets
        if heights is not None:
            feet[:, 2] += heights
        return feet

    def at_half_cycle(self, dt: float) -> bool:
        """Whether the clock is (within one control step of) a tripod change-over: all feet down."""
        phase = (self.t / self.params.swing_time_s) % 1.0
        return phase < 0.5 * dt / self.params.swing_time_s or phase > 1 - 0.5 * dt / self.params.swing_time_s


class Robot:
    """The hexapod with its head in a Building: physics, gaits, sensors, own pose estimate.

    ``seed`` seeds the sensors' noise; same building, config and seed → the same walk, bit for
    bit. ``oracle_pose``: :meth:`pose` returns the simulator's truth (for comparison runs).
    ``events``: where ``pose``, ``capture``, ``stranded`` and ``recovered`` events go.
    The start pose is known (``building.layout.start``: where the firefighters put it down);
    nothing else of the layout's ground truth is used, except by :meth:`true_pose`.
    """

    def __init__(self, building, config: RobotConfig | None = None, seed: int = 0,
                 oracle_pose: bool = False, events: EventLog | None = None):  # fmt: skip
        self.building = building
        self.config = config = config or RobotConfig()
        self.oracle_pose = bool(oracle_pose)
        self.events = events
        self.rng = np.random.default_rng(seed)
        self.timing = {"physics": 0.0, "rendering": 0.0, "localisation": 0.0}
        """Wall seconds spent per part (planning is the navigator's)."""
        self.physics = HexapodPhysics(building.model)
        self.head = SensorHead(building.model, self.physics.data)
        self.scan_head = SensorHead(building.model, self.physics.data, SensorHeadConfig(
            rgbd=RGBDCameraConfig(width=config.scan_width, height=config.scan_height,
                                  shadows=config.scan_shadows, reflections=config.scan_shadows)))  # fmt: skip
        self._rays_full = self.head.rgbd_intrinsics.ray_directions()
        self._rays_scan = self.scan_head.rgbd_intrinsics.ray_directions()
        self.params = GaitParams(stride_m=config.stride_m, step_height_m=config.step_height_m,
                                 swing_time_s=config.swing_time_s)  # fmt: skip
        self.driver = TripodDriver(self.params, neutral_foot_positions(config.stand_height_m,
                                                                       config.stand_reach_m))  # fmt: skip
        self.control_dt = config.control_substeps * self.physics.timestep
        start = tuple(float(v) for v in building.layout.start)
        self.physics.set_torso_pose(
            np.array([start[0], start[1], STANDING_HEIGHT]),
            np.array([math.cos(start[2] / 2), 0.0, 0.0, math.sin(start[2] / 2)]),
        )
        self.estimator = PoseEstimator(building.floor_plan(), start, config.localisation)
        self._feet_state = self._level_feet()
        self.scan_listeners: list[Callable[[Scan], None]] = []
        self.path: list[dict] = []
        """Samples ``{t, true: [x, y], estimate: [x, y]}`` every ``path_sample_s`` of walking."""
        self.pose_errors: list[float] = []
        """Estimate-to-truth distance at every scan, m."""
        self.stranded_count = 0
        self.relearn_outcomes: list = []
        """One :class:`~firebot.mission.relearning.RelearnOutcome` per re-learning episode."""
        self._camera_estimates: dict[float, tuple[CameraPose, CameraPose]] = {}
        self._next_scan = 0.0
        self._next_sample = 0.0
        self.head.set_head(config.walk_pan_rad, config.walk_tilt_rad)
        self._hold(config.capture_settle_s)

    # ------------------------------------------------------------------ state
    @property
    def sim_time(self) -> float:
        return self.physics.sim_time

    def true_pose(self) -> Pose2D:
        """The simulator's truth: for evaluation only."""
        x, y, _ = self.physics.torso_position()
        return Pose2D(float(x), float(y), float(self.physics.torso_rpy()[2]))

    def pose(self) -> Pose2D:
        """The robot's own estimate (the truth with ``oracle_pose``)."""
        if self.oracle_pose:
            return self.true_pose()
        x, y, yaw = self.estimator.pose
        return Pose2D(float(x), float(y), float(yaw))

    def pose_error(self) -> float:
        """Distance from the estimate to the truth, m."""
        return float(np.hypot(*(self.pose().xy - self.true_pose().xy)))

    def _emit(self, kind: str, **fields) -> None:
        if self.events is not None:
            self.events.emit(kind, self.sim_time, **fields)

    # ------------------------------------------------------------------ low level
    def _level_feet(self) -> tuple[np.ndarray, np.ndarray]:
        """(6, 2) foot positions in the level frame from the joint encoders (forward kinematics,
        levelled by the IMU's roll and pitch), and the (6,) foot-contact switches."""
        feet = forward_kinematics(self.physics.joint_angles())  # (6, 3) torso frame
        roll, pitch, _ = self.physics.torso_rpy()
        cr, sr, cp, sp = math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch)
        # R_y(pitch) @ R_x(roll): the torso's tilt, without its yaw
        tilt = np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])
        return (feet @ tilt.T)[:, :2], self.physics.foot_contacts()

    def _leg_odometry(self, feet_before, contact_before, feet_after, contact_after, yaw_change):
        """Body displacement (forward, left) m in the body frame before the step, from the feet
        in contact before and after it: a planted foot stays put in the world, so the body moved
        by the opposite of its apparent motion, ``f_before − R(Δψ) f_after`` (mean over them)."""
        planted = contact_before & contact_after
        if not planted.any():
            return 0.0, 0.0
        c, s = math.cos(yaw_change), math.sin(yaw_change)
        after = feet_after[planted] @ np.array([[c, s], [-s, c]])  # R(Δψ) f, row vectors
        forward, left = (feet_before[planted] - after).mean(axis=0)
        return float(forward), float(left)

    def _heading_rate(self) -> float:
        """The heading's rate of change, rad/s, from the gyro's body rates levelled by the IMU's
        roll and pitch (the z-y'-x'' Euler rate ψ' = (ω_y sin φ + ω_z cos φ) / cos θ). The body
        z rate alone is the heading's only on level ground: a robot tilted on debris and rocking
        while it re-learns its gait reads roll and pitch into it."""
        rate = self.physics.torso_angular_velocity()
        roll, pitch, _ = self.physics.torso_rpy()
        # the Euler rate is singular at ±90° pitch; a hexapod pitched past 84° has fallen anyway
        return float((rate[1] * math.sin(roll) + rate[2] * math.cos(roll)) / max(math.cos(pitch), 0.1))

    def _physics_steps(self, targets_feet: np.ndarray, forward_m_s: float) -> None:
        """One control step: servo targets for ``control_substeps`` physics steps, the gyro
        integrated at the physics rate, odometry from the legs (or the planned advance)."""
        started = time.perf_counter()
        joints = inverse_kinematics(targets_feet)
        yaw_change = 0.0
        dt = self.physics.timestep
        legs = self.config.odometry == "legs"
        if legs:
            feet_before, contact_before = self._feet_state
        for _ in range(self.config.control_substeps):
            self.physics.step(joints)
            yaw_change += self._heading_rate() * dt
        if legs:
            self._feet_state = feet_after, contact_after = self._level_feet()
            forward, left = self._leg_odometry(feet_before, contact_before, feet_after,
                                               contact_after, yaw_change)  # fmt: skip
        else:
            forward, left = forward_m_s * self.control_dt, 0.0
        self.timing["physics"] += time.perf_counter() - started
        scale = self.config.odometry_scale
        self.estimator.predict(forward * scale, left * scale, yaw_change, self.control_dt)
        if self.sim_time >= self._next_sample:
            self._next_sample = self.sim_time + self.config.path_sample_s
            truth, estimate = self.true_pose(), self.pose()
            self.path.append({"t": round(self.sim_time, 3), "true": [truth.x, truth.y],
                              "estimate": [estimate.x, estimate.y]})  # fmt: skip

    def _command(self, forward_m_s: float, yaw_rate: float) -> None:
        feet = self.driver.targets(forward_m_s, yaw_rate, self.control_dt)
        self._physics_steps(feet, forward_m_s)

    @property
    def next_scan_time(self) -> float:
        """Sim time of the next walking scan, s."""
        return self._next_scan

    def step_feet(self, feet: np.ndarray) -> None:
        """One control step towards torso-frame foot targets (6, 3) (any gait's), with the leg
        odometry and gyro integrated (no scan: call :meth:`scan` when it is due)."""
        self._physics_steps(np.asarray(feet, float), 0.0)

    def tilt_deg(self) -> float:
        """The torso's tilt from vertical by the IMU's gravity direction, deg."""
        down = -self.physics.gravity_in_torso()
        return float(np.degrees(np.arccos(np.clip(down[2], -1.0, 1.0))))

    def support_margin(self) -> float:
        """Static margin of the torso centre in the feet-in-contact polygon (leg kinematics and
        contact switches, level frame), m."""
        feet, contacts = self._feet_state
        return float(support_polygon_margin(np.zeros(2), feet[contacts], feet))

    def restand(self) -> None:
        """From standing on all six feet, put each tripod back at its neutral foothold (one swing
        each): the start of any support-pattern gait."""
        start = self.driver.hold_targets()
        n = max(1, int(round(self.params.swing_time_s / self.control_dt)))
        feet = start.copy()
        offsets = np.asarray(self.driver.pattern.phase_offsets)
        for group in (offsets == offsets[0], offsets != offsets[0]):
            origin = feet.copy()
            for k in range(1, n + 1):
                s = np.array(k / n)
                feet = origin.copy()
                feet[group] += (self.driver.neutral[group] - origin[group]) * swing_profile(s)
                feet[group, 2] += swing_lift(s, self.params.step_height_m)
                self.step_feet(feet)
        self.driver.offsets[:] = 0.0
        self.driver.heights[:] = 0.0

    def resume_tripod(self, feet: np.ndarray) -> None:
        """Hand the feet (torso-frame targets (6, 3), all down) back to the velocity tripod."""
        self.driver.offsets[:] = np.asarray(feet, float)[:, :2] - self.driver.neutral[:, :2]
        self.driver.heights[:] = 0.0
        self.stop()

    def _hold(self, duration_s: float) -> None:
        """Stand still (feet where they are, all down) for ``duration_s``."""
        feet = self.driver.hold_targets()
        for _ in range(int(round(duration_s / self.control_dt))):
            self._physics_steps(feet, 0.0)

    def stop(self) -> None:
        """Step on at zero speed until the tripods change over (all feet down), then stand."""
        for _ in range(int(math.ceil(self.params.swing_time_s / self.control_dt)) + 1):
            if self.driver.at_half_cycle(self.control_dt) and not self.driver.heights.any():
                break
            self._command(0.0, 0.0)
        self.driver.heights[:] = 0.0

    # ------------------------------------------------------------------ sensing
    def _camera_in_level_frame(self, camera_pose: CameraPose) -> tuple[np.ndarray, np.ndarray]:
        """The camera's rotation and position in the level frame.

        Uses only what the robot measures of itself: the camera relative to the torso (the head's
        joint angles through the mast's kinematics) and the torso's roll and pitch (the IMU's
        gravity direction); the height above the floor is the leg kinematics' stand height.
        Computed here from the simulator's camera and torso poses, whose relative transform is
        exactly that kinematic chain.
        """
        yaw = float(self.physics.torso_rpy()[2])
        c, s = math.cos(yaw), math.sin(yaw)
        unyaw = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])  # Rz(−yaw)
        torso = self.physics.torso_position()
        rotation = unyaw @ camera_pose.rotation
        position = unyaw @ (camera_pose.position - torso)
        position[2] += torso[2]
        return rotation, position

    def _estimated_world_camera(self, rotation, position) -> CameraPose:
        estimate = self.pose()
        c, s = math.cos(estimate.yaw), math.sin(estimate.yaw)
        yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return CameraPose(yaw @ position + np.array([estimate.x, estimate.y, 0.0]), yaw @ rotation)

    def camera_poses_estimated(self, frame: FrameSet) -> tuple[CameraPose, CameraPose]:
        """(colour/depth, thermal) camera poses in the world *by the robot's own estimate* at the
        time ``frame`` was captured by :meth:`capture` (``frame.rgbd_pose`` is the simulator's
        truth: use this to place detections)."""
        if frame.time not in self._camera_estimates:
            raise ValueError(f"no frame captured by this robot at sim time {frame.time}")
        return self._camera_estimates[frame.time]

    def _scan_from(self, frame: FrameSet, rays: np.ndarray, stride: int) -> Scan:
        started = time.perf_counter()
        rotation, position = self._camera_in_level_frame(frame.rgbd_pose)
        depth = frame.depth[::stride, ::stride]
        points = level_points(frame.depth, rays, rotation, position, stride)
        temperature = heat_reading(frame)[::stride, ::stride][depth > 0].astype(np.float32)
        correction = "oracle"
        if not self.oracle_pose:
            vertical = (vertical_surface_mask(frame.depth, rays, rotation, stride)
                        if self.config.localisation.vertical_surfaces_only else None)  # fmt: skip
            refused = self.estimator.refused_scans
            match = self.estimator.correct(scan_points(points, self.config.localisation, vertical),
                                           depth_horizon_m(points))  # fmt: skip
            correction = ("matched" if match is not None else
                          "refused" if self.estimator.refused_scans > refused else "unmatched")  # fmt: skip
        thermal_rotation, thermal_position = self._camera_in_level_frame(frame.thermal_pose)
        self._camera_estimates[frame.time] = (
            self._estimated_world_camera(rotation, position),
            self._estimated_world_camera(thermal_rotation, thermal_position),
        )
        self.timing["localisation"] += time.perf_counter() - started
        scan = Scan(self.sim_time, self.pose(), points, temperature)
        truth = self.true_pose()
        error = float(np.hypot(scan.pose.x - truth.x, scan.pose.y - truth.y))
        self.pose_errors.append(error)
        self._emit("pose", estimate=scan.pose.as_dict(), truth=truth.as_dict(), error_m=round(error, 4),
                   yaw_error_rad=round(float(wrap_angle(scan.pose.yaw - truth.yaw)), 4),
                   correction=correction)  # fmt: skip
        for listener in self.scan_listeners:
            listener(scan)
        return scan

    def scan(self) -> Scan:
        """A walking scan now (160 × 120 depth + thermal), localisation and listeners updated."""
        started = time.perf_counter()
        frame = self.scan_head.capture(self.building, self.physics.data, rng=self.rng)
        self.timing["rendering"] += time.perf_counter() - started
        self._next_scan = self.sim_time + self.config.scan_every_s
        return self._scan_from(frame, self._rays_scan, 1)

    def capture(self, pan: float, tilt: float, n_frames: int = 1) -> list[FrameSet]:
        """Hold still, point the head, settle, capture ``n_frames`` full frame sets
        ``frame_interval_s`` apart (sim time advances); each frame's depth also localises and maps.
        The head goes back to its walking pose afterwards."""
        if n_frames < 1:
            raise ValueError(f"n_frames must be >= 1, got {n_frames}")
        self.stop()
        self.head.set_head(pan, tilt)
        self._hold(self.config.capture_settle_s)
        frames = []
        for k in range(n_frames):
            if k:
                self._hold(self.config.frame_interval_s)
            started = time.perf_counter()
            frame = self.head.capture(self.building, self.physics.data, rng=self.rng)
            self.timing["rendering"] += time.perf_counter() - started
            self._scan_from(frame, self._rays_full, self.config.capture_scan_stride)
            frames.append(frame)
            self._emit("capture", pan=round(pan, 4), tilt=round(tilt, 4), frame=k,
                       pose=self.pose().as_dict())  # fmt: skip
        self.head.set_head(self.config.walk_pan_rad, self.config.walk_tilt_rad)
        return frames

    # ------------------------------------------------------------------ walking
    def follow_path(
        self,
        path_xy,
        stop_within_m: float = 0.15,
        max_time_s: float = 120.0,
        abort: Callable[[Robot], str | None] | None = None,
    ) -> WalkResult:
        """Pure pursuit along ``path_xy`` (N, 2) to its last point, by the estimated pose.

        ``abort(robot)`` runs after every scan; a string it returns ends the walk with that reason.
        """
        path = np.asarray(path_xy, float).reshape(-1, 2)
        config = self.config
        speed = config.walk_speed_m_s
        monitor = StuckMonitor(speed, config.stuck)
        t0 = self.sim_time
        progress = 0.0
        last = self.pose()
        nearest = 0
        walking_on = False
        closest, closest_at = np.inf, self.sim_time
        anchor, anchor_at = self.pose().xy, self.sim_time
        self._next_scan = min(self._next_scan, self.sim_time + config.scan_every_s)
        while True:
            pose = self.pose()
            goal_distance = float(np.hypot(*(path[-1] - pose.xy)))
            if goal_distance <= stop_within_m:
                self.stop()
                return WalkResult(True, None, self.sim_time - t0)
            if float(np.hypot(*(pose.xy - anchor))) > config.stall_move_m:
                anchor, anchor_at = pose.xy, self.sim_time
            elif self.sim_time - anchor_at > config.stall_s:
                # pushing against something while the heading swings about the turn-on-the-spot
                # limit: each turn resets the stuck monitor, and it never fires (seed 2, 1200 s)
                self.stop()
                return WalkResult(False, "no progress", self.sim_time - t0, stuck_at=tuple(pose.xy))
            if goal_distance > config.goal_watch_m:  # the path may wind away from it there
                closest, closest_at = np.inf, self.sim_time
            elif goal_distance < closest - config.goal_stall_min_m:
                closest, closest_at = goal_distance, self.sim_time
            elif self.sim_time - closest_at > config.goal_stall_s:
                self.stop()
                if goal_distance <= config.close_enough_m:
                    return WalkResult(True, None, self.sim_time - t0)
                return WalkResult(False, "no progress", self.sim_time - t0, stuck_at=tuple(pose.xy))
            if self.sim_time - t0 > max_time_s:
                self.stop()
                return WalkResult(False, "timeout", self.sim_time - t0)
            target, nearest = _lookahead_point(path, pose.xy, nearest, config.lookahead_m)
            error = float(wrap_angle(math.atan2(target[1] - pose.y, target[0] - pose.x) - pose.yaw))
            yaw_rate = float(np.clip(config.yaw_gain * error, -config.max_yaw_rate_rad_s,
                                     config.max_yaw_rate_rad_s))  # fmt: skip
            if abs(error) > config.turn_in_place_rad:
                forward = 0.0
            else:
                near = min(1.0, max(config.min_speed_fraction, goal_distance / config.slow_radius_m))
                forward = speed * near * max(0.0, math.cos(error))
            self._command(forward, yaw_rate)
            walking_on &= forward >= 0.8 * speed
            if self.sim_time < self._next_scan:
                continue
            self.scan()
            # the stuck monitor is fed the scan-matched position (not the odometry between scans)
            now = self.pose()
            step = float((now.xy - last.xy) @ np.array([math.cos(now.yaw), math.sin(now.yaw)]))
            last = now
            if abort is not None:
                reason = abort(self)
                if reason:
                    self.stop()
                    return WalkResult(False, f"aborted: {reason}", self.sim_time - t0)
            if not walking_on:
                # turning or slowing for the goal is not being stuck
                monitor.reset_history((self.sim_time, progress))
                walking_on = True
                continue
            progress += step
            walking_on = True
            if monitor.update(self.sim_time, progress) == "alarm":
                return self._stranded(monitor, t0, path)

    def _stranded(self, monitor: StuckMonitor, t0: float, path: np.ndarray | None = None) -> WalkResult:
        """The stuck monitor fired: re-learn online (budgeted); if that fails, back off."""
        return self._strand(t0, windowed_speed_m_s=monitor.windowed_speed(self.config.stuck.window_s))

    def free_itself(self, cause: str) -> WalkResult:
        """Stranded by another sign than the stuck monitor's (``cause``, for the log): re-learn
        online (budgeted); if that fails, back off. Emits ``stranded`` and ``recovered``."""
        return self._strand(self.sim_time, cause=cause)

    def _strand(self, t0: float, **why) -> WalkResult:
        stuck = self.pose()
        self.stranded_count += 1
        config = self.config
        self._emit("stranded", pose=stuck.as_dict(), truth=self.true_pose().as_dict(), **why,
                   action="re-learn online" if config.relearn_when_stranded else "back off")  # fmt: skip
        self.estimator.stranded = True  # the feet slip now: let the depth scene check the legs
        try:
            return self._free_itself(stuck, t0)
        finally:
            self.estimator.stranded = False

    def _free_itself(self, stuck: Pose2D, t0: float) -> WalkResult:
        """Re-learn where stuck (budgeted); if that does not free the robot, back off."""
        config = self.config
        if config.relearn_when_stranded:
            outcome = relearn_where_stranded(self, config.relearn, self.rng)
            self.relearn_outcomes.append(outcome)
            relearned = {"resumed": outcome.resumed, "took_s": round(outcome.sim_time_s, 2),
                         "bouts": outcome.bouts, "steps": outcome.steps,
                         "progress_m": round(outcome.progress_m, 3),
                         "step_height_m": outcome.step_height_m, "cycle": outcome.cycle}  # fmt: skip
            if outcome.resumed:
                self.scan()
                self._emit("recovered", pose=self.pose().as_dict(), how="re-learned",
                           relearn=relearned)  # fmt: skip
                return WalkResult(False, "stranded", self.sim_time - t0, (stuck.x, stuck.y), "re-learned",
                                  stuck.yaw)  # fmt: skip
        for _ in range(int(round(config.back_off_s / self.control_dt))):
            self._command(-0.5 * config.walk_speed_m_s, 0.0)
        self.stop()
        self.scan()
        self._emit("recovered", pose=self.pose().as_dict(), how="backed off",
                   backed_off_m=round(float(np.hypot(*(self.pose().xy - stuck.xy))), 3),
                   relearn=relearned if config.relearn_when_stranded else None)  # fmt: skip
        return WalkResult(False, "stranded", self.sim_time - t0, (stuck.x, stuck.y), "backed off",
                          stuck.yaw)  # fmt: skip

    def walk_to(self, xy, stop_within_m: float = 0.15, max_time_s: float = 120.0,
                abort: Callable[[Robot], str | None] | None = None) -> WalkResult:  # fmt: skip
        """Walk to one waypoint ``xy`` (pure pursuit on the straight line from here)."""
        here = self.pose().xy
        return self.follow_path(np.stack([here, np.asarray(xy, float)]), stop_within_m,
                                max_time_s, abort)  # fmt: skip

    def turn_to(self, yaw: float, tolerance_rad: float = 0.08, max_time_s: float = 20.0) -> WalkResult:
        """Turn on the spot (the tripod's turning gait) to heading ``yaw`` by the estimate."""
        t0 = self.sim_time
        config = self.config
        while True:
            error = float(wrap_angle(yaw - self.pose().yaw))
            if abs(error) <= tolerance_rad:
                self.stop()
                return WalkResult(True, None, self.sim_time - t0)
            if self.sim_time - t0 > max_time_s:
                self.stop()
                return WalkResult(False, "timeout", self.sim_time - t0)
            rate = float(np.clip(config.yaw_gain * error, -config.max_yaw_rate_rad_s,
                                 config.max_yaw_rate_rad_s))  # fmt: skip
            # below ~0.15 rad/s the tripod's yaw stroke is smaller than the feet's slip
            rate = math.copysign(max(abs(rate), 0.2), rate)
            self._command(0.0, rate)
            if self.sim_time >= self._next_scan:
                self.scan()

    def close(self) -> None:
        self.head.close()
        self.scan_head.close()


def _lookahead_point(path: np.ndarray, xy: np.ndarray, start: int, lookahead: float):
    """(point ``lookahead`` m along ``path`` past the robot's projection onto it, segment index).

    The projection is searched on segments ``start`` on (the robot does not go back along its
    path), so a sparse path (two points) works as well as a dense one.
    """
    if len(path) == 1:
        return path[0], 0
    a, b = path[start:-1], path[start + 1 :]  # (S, 2) segment ends
    seg = b - a
    length2 = np.maximum(np.einsum("ij,ij->i", seg, seg), 1e-12)
    u = np.clip(np.einsum("ij,ij->i", xy - a, seg) / length2, 0.0, 1.0)
    foot = a + u[:, None] * seg
    k = int(np.argmin(np.hypot(*(foot - xy).T)))
    segment = start + k
    point, remaining = foot[k], lookahead
    for j in range(segment, len(path) - 1):
        left = float(np.hypot(*(path[j + 1] - point)))
        if left >= remaining:
            return point + (path[j + 1] - point) * (remaining / max(left, 1e-9)), segment
        remaining -= left
        point = path[j + 1]
    return path[-1], segment
