"""The robot side's settings (:class:`RobotConfig` and its sections), with their checks (:meth:`RobotConfig.validate`).

Read and written by :mod:`sb3_irrl.robot.config` (YAML/JSON files, overrides).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any, Literal

from sb3_irrl.envs.task import DEFAULT_HUMAN_POLICY, HumanPolicy
from sb3_irrl.robot.drive import MODE_FOR_KINEMATICS, DriveMode, Kinematics

__all__ = [
    "DriveConfig",
    "EpisodeConfig",
    "FramesConfig",
    "HybridConfig",
    "RobotConfig",
    "SafetyConfig",
    "SimRobotConfig",
    "TopicConfig",
    "TopicsConfig",
]

Reliability = Literal["reliable", "best_effort"]
Durability = Literal["volatile", "transient_local"]


@dataclass
class TopicConfig:
    """One topic.

    :param name: topic name
    :param type: message variant where a topic has several (``cmd_vel``: ``"Twist"`` or ``"TwistStamped"``);
        ignored elsewhere
    :param reliability: ``"reliable"`` or ``"best_effort"``. A best-effort reader accepts both kinds of writer.
    :param durability: ``"volatile"`` or ``"transient_local"``
    :param depth: history depth (keep last)
    """

    name: str
    type: str = ""
    reliability: Reliability = "reliable"
    durability: Durability = "volatile"
    depth: int = 10


@dataclass
class TopicsConfig:
    """The topics (names and QoS are settings; defaults = the notes' topic table)."""

    #: velocity command to the base: linear.x forward, linear.y left, angular.z yaw rate (REP-103 body frame)
    cmd_vel: TopicConfig = field(default_factory=lambda: TopicConfig("/cmd_vel", "Twist", "reliable"))
    #: base odometry: twist in the body frame (child_frame_id)
    odom: TopicConfig = field(default_factory=lambda: TopicConfig("/odom", "Odometry", "best_effort"))
    #: localization (emcl2), PoseWithCovarianceStamped in the map frame
    pose: TopicConfig = field(default_factory=lambda: TopicConfig("/mcl_pose", "PoseWithCovarianceStamped", "best_effort"))
    #: people detections (DR-SPAAM), PoseArray in the laser frame (or the map frame), positions only; or a tracker's
    #: people as ``PointCloud2`` with fields x, y and, where it gives them, vx, vy (ground velocity along the
    #: frame's axes) and id
    detections: TopicConfig = field(default_factory=lambda: TopicConfig("/dr_spaam_detections", "PoseArray", "best_effort"))
    #: RViz2 "2D Goal Pose", used when ``episode.goal_source == "topic"``
    goal: TopicConfig = field(default_factory=lambda: TopicConfig("/goal_pose", "PoseStamped", "reliable"))
    #: RViz2 markers: robot blue cylinder, virtual pedestrians green, detected people yellow
    markers: TopicConfig = field(default_factory=lambda: TopicConfig("/virtual_pedestrians", "MarkerArray", "reliable"))
    #: learner -> safety gate velocity requests (TwistStamped, body frame)
    cmd_request: TopicConfig = field(default_factory=lambda: TopicConfig("/irrl/cmd_request", "TwistStamped", "reliable"))
    #: safety gate state as JSON text (std_msgs/String): ``{"moving": bool, "reason": str, ...}``
    safety_status: TopicConfig = field(default_factory=lambda: TopicConfig("/irrl/safety_status", "String", "reliable"))


@dataclass
class FramesConfig:
    """Frame ids.

    :param map: the fixed frame of localization, goals, virtual pedestrians and markers
    :param odom: odometry frame (published by the simulated robot)
    :param base: robot body frame (``child_frame_id`` of odometry)
    :param laser: frame of the detections published by the simulated robot
    :param laser_offset: ``[x, y, yaw]`` of the laser frame in the base frame: detections whose
        ``frame_id`` is not the map frame are taken to be in the laser frame and moved to the map frame with
        this offset and the latest pose when tf2 is not used
    :param use_tf: look the laser-to-map transform up with tf2 at each detection frame's stamp when tf2 is
        importable (on a ROS 2 robot; there are no tf2 wheels on PyPI); ``laser_offset`` is the fallback
    """

    map: str = "map"
    odom: str = "odom"
    base: str = "base_link"
    laser: str = "laser"
    laser_offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    use_tf: bool = True


@dataclass
class SafetyConfig:
    """The safety gate between the learner and ``/cmd_vel`` (see :mod:`sb3_irrl.robot.safety`).

    :param rate_hz: fixed rate of the gate's loop (the command is republished, limits and timeouts applied)
    :param max_speed: limit of the planar speed ``|(vx, vy)|``, m/s
    :param max_accel: limit of the planar acceleration of the published command, m/s^2 (safety stops are
        immediate, not ramped)
    :param max_angular: limit of ``|angular.z|``, rad/s
    :param max_angular_accel: limit of the angular acceleration, rad/s^2
    :param command_timeout: watchdog: zero velocity when no request arrived for this long, s
    :param rearm_hold: after the watchdog fired, the gate stays at zero until zero has been requested for this
        long (the next reset), s
    :param input_timeouts: per input (``pose``, ``odom``, ``detections``), zero velocity when its last message
        was *received* longer ago than this, s
    :param required_inputs: inputs that must be fresh for any motion
    :param use_header_stamps: a message whose header stamp is older than its receipt counts from its stamp
        (a message delayed in transit goes stale as it should; needs the publisher's clock in step with this
        machine's, e.g. chrony); stamps in the future and unset stamps count from the receipt
    :param require_subscriber: no motion until ``/cmd_vel`` has a subscriber
    :param proximity_stop: zero velocity while a detected person is closer than this to the laser, m (0 = off)
    :param spawn_process: the environment starts the gate as its own process (survives a killed learner and
        zeroes the robot); False runs it in the learner's process
    :param external: the gate runs as a node of its own, started by someone else (a launch file,
        :mod:`sb3_irrl.robot.launch`): the environment only sends it requests (``spawn_process`` is then ignored)
    :param stop_repeats: zero commands published on shutdown (signals, close, exceptions)
    :param arena: ``[xmin, xmax, ymin, ymax]`` of the map region a plausible pose lies in, m (None = the shuttle
        points grown by ``arena_margin``); a pose outside is rejected like a NaN one (:mod:`sb3_irrl.robot.validation`)
    :param arena_margin: margin around the shuttle points when ``arena`` is None, m
    :param max_measured_speed: odometry with a larger planar speed is rejected, m/s
    :param max_measured_angular: odometry with a larger ``|yaw rate|`` is rejected, rad/s
    :param max_detection_range: a detection frame with a person farther from the laser is rejected, m
    """

    rate_hz: float = 20.0
    max_speed: float = 1.0
    max_accel: float = 4.0
    max_angular: float = 1.0
    max_angular_accel: float = 4.0
    command_timeout: float = 0.35
    rearm_hold: float = 0.5
    input_timeouts: dict[str, float] = field(default_factory=lambda: {"pose": 0.3, "odom": 0.3, "detections": 0.4})
    required_inputs: list[str] = field(default_factory=lambda: ["pose", "odom", "detections"])
    use_header_stamps: bool = True
    require_subscriber: bool = True
    proximity_stop: float = 0.0
    spawn_process: bool = True
    external: bool = False
    stop_repeats: int = 3
    arena: list[float] | None = None
    arena_margin: float = 20.0
    max_measured_speed: float = 3.0
    max_measured_angular: float = 6.0
    max_detection_range: float = 50.0


@dataclass
class EpisodeConfig:
    """Episodes in physical space.

    :param goal_source: ``"shuttle"`` (between ``shuttle_points``, the paper's real experiment) or ``"topic"``
        (the latest ``/goal_pose``; the start is wherever the robot stands)
    :param shuttle_points: the two points ``[[x, y], [x, y]]`` in the map frame; each episode starts at the one
        nearest the robot and goes to the other
    :param start_tolerance: at reset the robot drives back to the start point when farther than this, m
    :param reset_speed: speed of that return drive, m/s
    :param reset_pause_distance: the return drive pauses while a person (real or virtual) is closer, m
    :param heading_tolerance: at reset the robot turns to face its goal until within this angle, rad
    :param settle_speed: reset waits until the measured speed is below this, m/s
    :param reset_timeout: reset gives up (RuntimeError naming what is missing) after this long, s
    :param heading_hold_gain: yaw-rate gain holding the heading set at reset during an episode (the simulator's
        robot never turns), 1/s; 0 = off
    :param velocity_source: robot velocity in the observation: ``"odom"`` (measured) or ``"command"`` (the
        executed action, as in the simulator)
    :param on_invalid_action: a NaN/inf action: ``"zero"`` (stop, continue with a zero action, count it in
        ``info``) or ``"raise"`` (stop, then raise ValueError)
    :param abort_on_stale: an episode with stale inputs after a step ends truncated with ``info["aborted"]``
    """

    goal_source: Literal["shuttle", "topic"] = "shuttle"
    shuttle_points: list[list[float]] = field(default_factory=lambda: [[0.0, -4.0], [0.0, 4.0]])
    start_tolerance: float = 0.5
    reset_speed: float = 0.3
    reset_pause_distance: float = 1.0
    heading_tolerance: float = 0.1
    settle_speed: float = 0.05
    reset_timeout: float = 120.0
    heading_hold_gain: float = 1.0
    velocity_source: Literal["odom", "command"] = "odom"
    on_invalid_action: Literal["zero", "raise"] = "zero"
    abort_on_stale: bool = True


@dataclass
class HybridConfig:
    """Virtual pedestrians simulated in the map frame and merged with detected people.

    The virtual crowd is sampled per episode as :class:`~sb3_irrl.envs.CrowdNavEnv` samples its circle-crossing
    crowd, in a frame whose ``(0, -R)`` and ``(0, R)`` are the episode's start and goal.

    :param n_virtual: virtual pedestrians per episode (0 = real people only)
    :param human_policy: ``"sfm"`` or ``"orca"``
    :param cooperative: virtual pedestrians see (and avoid) the robot
    :param randomize_attributes: per-pedestrian v_pref and radius as in the simulator
    :param use_detections: merge detected people into the observation
    :param detection_radius: radius of a detected person, m
    :param track_gate: a detection further than this from every track starts a new track, m
    :param track_timeout: a track not seen for this long is dropped, s
    :param velocity_smoothing: exponential smoothing factor of a track's velocity (1 = raw differences)
    :param roi: ``[xmin, xmax, ymin, ymax]`` in the map frame; detections outside are ignored (None = all)
    :param marker_lifetime: lifetime of the RViz2 markers, s
    """

    n_virtual: int = 2
    human_policy: HumanPolicy = DEFAULT_HUMAN_POLICY
    cooperative: bool = False
    randomize_attributes: bool = False
    use_detections: bool = True
    detection_radius: float = 0.3
    track_gate: float = 1.0
    track_timeout: float = 0.5
    velocity_smoothing: float = 0.5
    roi: list[float] | None = None
    marker_lifetime: float = 0.5


@dataclass
class DriveConfig:
    """How the policy's holonomic command reaches the base (:mod:`sb3_irrl.robot.drive`).

    :param kinematics: what the robot's base is: ``"omnidirectional"`` (Mecanum, omni wheels: the paper's
        robot) or ``"differential"`` (a unicycle: it cannot move sideways). The simulated robot is built so.
    :param mode: ``"holonomic"`` (``vx, vy`` sent as they are) or ``"differential"`` (``(v, omega)`` of a point
        ``lookahead`` ahead of the wheel axle); must suit ``kinematics``: a differential base would drop ``vy``
    :param lookahead: ``b`` of the differential mode, m
    """

    kinematics: Kinematics = "omnidirectional"
    mode: DriveMode = "holonomic"
    lookahead: float = 0.3


@dataclass
class SimRobotConfig:
    """The simulated robot (:mod:`sb3_irrl.robot.sim_robot`).

    :param physics_hz: integration rate of the base, Hz
    :param odom_hz: ``/odom`` rate, Hz
    :param pose_hz: ``/mcl_pose`` rate, Hz
    :param detections_hz: ``/dr_spaam_detections`` rate, Hz
    :param max_accel: the base's own acceleration limit, m/s^2
    :param max_angular_accel: rad/s^2
    :param cmd_timeout: the base's own command timeout, s (0 = none, so tests see what the gate does)
    :param start: initial ``[x, y, yaw]`` in the map frame
    :param n_humans: "physical" pedestrians, crossing the shuttle circle forever (0 = none)
    :param human_policy: ``"sfm"`` or ``"orca"``
    :param cooperative: they avoid the robot
    :param detection_noise: standard deviation of the detected positions, m
    :param detection_range: people farther than this from the laser are not detected, m
    :param seed: seed of the crowd and the noise
    :param control_topic: std_msgs/String JSON commands for tests and demos: ``{"mute": ["pose"]}`` stops
        publishing those inputs, ``{"unmute": [...]}`` resumes, ``{"set_pose": [x, y, yaw]}`` moves the robot,
        ``{"corrupt": {"input": "pose", "seconds": 0.15, "value": "nan"}}`` publishes bad values on an input
        (``"nan"``, ``"inf"`` or ``"far"``: far outside the arena) for that long, at least one message;
        ``{"stamp_offset": {"pose": -1.0}}`` stamps that input's messages 1 s in the past
    """

    physics_hz: float = 50.0
    odom_hz: float = 50.0
    pose_hz: float = 20.0
    detections_hz: float = 10.0
    max_accel: float = 10.0
    max_angular_accel: float = 10.0
    cmd_timeout: float = 0.0
    start: list[float] = field(default_factory=lambda: [0.0, -4.0, math.pi / 2])
    n_humans: int = 0
    human_policy: HumanPolicy = DEFAULT_HUMAN_POLICY
    cooperative: bool = False
    detection_noise: float = 0.0
    detection_range: float = 15.0
    seed: int = 0
    control_topic: str = "/irrl/sim_robot/control"


@dataclass
class RobotConfig:
    """Everything the robot side needs; see the module docstring.

    :param topics: topic names, message variants and QoS
    :param frames: frame ids
    :param safety: the safety gate
    :param episode: episodes in physical space
    :param hybrid: virtual pedestrians and detections
    :param drive: the base's kinematics and how commands are converted for it
    :param sim_robot: the simulated robot
    :param sim_env: :class:`~sb3_irrl.envs.CrowdNavEnv` keyword arguments fixing the spaces, the time step and
        limit, radii, ``v_pref`` and the reward (those of the model's training environment)
    :param node_name: base name of the ROS 2 nodes
    """

    topics: TopicsConfig = field(default_factory=TopicsConfig)
    frames: FramesConfig = field(default_factory=FramesConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    episode: EpisodeConfig = field(default_factory=EpisodeConfig)
    hybrid: HybridConfig = field(default_factory=HybridConfig)
    drive: DriveConfig = field(default_factory=DriveConfig)
    sim_robot: SimRobotConfig = field(default_factory=SimRobotConfig)
    sim_env: dict[str, Any] = field(default_factory=dict)
    node_name: str = "irrl"

    def validate(self) -> RobotConfig:
        """Check values; raise :class:`ValueError` naming the bad setting. Returns ``self``."""
        for name in ("cmd_vel", "odom", "pose", "detections", "goal", "markers", "cmd_request", "safety_status"):
            topic: TopicConfig = getattr(self.topics, name)
            if not topic.name or (not topic.name.startswith("/") and not topic.name[0].isalpha()):
                raise ValueError(f"topics.{name}.name must be a ROS topic name, got {topic.name!r}")
            if topic.depth < 1:
                raise ValueError(f"topics.{name}.depth must be >= 1, got {topic.depth}")
        if self.topics.detections.type not in ("PoseArray", "PointCloud2"):
            raise ValueError(
                f"topics.detections.type must be 'PoseArray' or 'PointCloud2', got {self.topics.detections.type!r}"
            )
        if self.topics.cmd_vel.type not in ("Twist", "TwistStamped"):
            raise ValueError(f"topics.cmd_vel.type must be 'Twist' or 'TwistStamped', got {self.topics.cmd_vel.type!r}")
        s = self.safety
        keys = ("rate_hz", "max_speed", "max_accel", "max_angular", "max_angular_accel", "command_timeout", "rearm_hold")
        for key in keys:
            value = getattr(s, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"safety.{key} must be a positive finite number, got {value!r}")
        known_inputs = {"pose", "odom", "detections"}
        for key, value in s.input_timeouts.items():
            if key not in known_inputs:
                raise ValueError(f"safety.input_timeouts: unknown input {key!r}; known: {sorted(known_inputs)}")
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"safety.input_timeouts.{key} must be a positive finite number, got {value!r}")
        for key in s.required_inputs:
            if key not in known_inputs:
                raise ValueError(f"safety.required_inputs: unknown input {key!r}; known: {sorted(known_inputs)}")
            if key not in s.input_timeouts:
                raise ValueError(f"safety.required_inputs names {key!r}, which has no safety.input_timeouts entry")
        if s.proximity_stop < 0:
            raise ValueError(f"safety.proximity_stop must be >= 0, got {s.proximity_stop}")
        for key in ("arena_margin", "max_measured_speed", "max_measured_angular", "max_detection_range"):
            value = getattr(s, key)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"safety.{key} must be a positive finite number, got {value!r}")
        arena = s.arena
        if arena is not None and (
            len(arena) != 4 or not all(math.isfinite(v) for v in arena) or arena[0] >= arena[1] or arena[2] >= arena[3]
        ):
            raise ValueError(f"safety.arena must be [xmin, xmax, ymin, ymax] with finite min < max, got {s.arena!r}")
        e = self.episode
        points = e.shuttle_points
        if len(points) != 2 or any(len(p) != 2 for p in points) or not all(math.isfinite(v) for p in points for v in p):
            raise ValueError(f"episode.shuttle_points must be two finite points [[x, y], [x, y]], got {points!r}")
        if math.dist(points[0], points[1]) < 1.0:
            raise ValueError(f"episode.shuttle_points are {math.dist(points[0], points[1]):.2f} m apart; need at least 1 m")
        for key in ("start_tolerance", "reset_speed", "heading_tolerance", "settle_speed", "reset_timeout"):
            if not getattr(e, key) > 0:
                raise ValueError(f"episode.{key} must be > 0, got {getattr(e, key)!r}")
        if e.heading_hold_gain < 0:
            raise ValueError(f"episode.heading_hold_gain must be >= 0, got {e.heading_hold_gain}")
        h = self.hybrid
        if h.n_virtual < 0:
            raise ValueError(f"hybrid.n_virtual must be >= 0, got {h.n_virtual}")
        if not 0 < h.velocity_smoothing <= 1:
            raise ValueError(f"hybrid.velocity_smoothing must be in (0, 1], got {h.velocity_smoothing}")
        if h.roi is not None and (len(h.roi) != 4 or h.roi[0] >= h.roi[1] or h.roi[2] >= h.roi[3]):
            raise ValueError(f"hybrid.roi must be [xmin, xmax, ymin, ymax] with min < max, got {h.roi!r}")
        if len(self.frames.laser_offset) != 3:
            raise ValueError(f"frames.laser_offset must be [x, y, yaw], got {self.frames.laser_offset!r}")
        d = self.drive
        if MODE_FOR_KINEMATICS[d.kinematics] != d.mode:
            raise ValueError(
                f"drive.mode {d.mode!r} does not suit the robot's declared drive.kinematics {d.kinematics!r}: "
                f"set drive.mode to {MODE_FOR_KINEMATICS[d.kinematics]!r}"
                + (" (a differential base cannot execute the sideways velocity vy)" if d.kinematics == "differential" else "")
            )
        if not (math.isfinite(d.lookahead) and d.lookahead > 0):
            raise ValueError(f"drive.lookahead must be a positive finite distance in m, got {d.lookahead!r}")
        r = self.sim_robot
        for key in ("physics_hz", "odom_hz", "pose_hz", "detections_hz", "max_accel", "max_angular_accel"):
            if not getattr(r, key) > 0:
                raise ValueError(f"sim_robot.{key} must be > 0, got {getattr(r, key)!r}")
        if len(r.start) != 3:
            raise ValueError(f"sim_robot.start must be [x, y, yaw], got {r.start!r}")
        if r.n_humans < 0:
            raise ValueError(f"sim_robot.n_humans must be >= 0, got {r.n_humans}")
        return self

    def to_dict(self) -> dict[str, Any]:
        """Plain nested dict (the file format)."""
        return dataclasses.asdict(self)
