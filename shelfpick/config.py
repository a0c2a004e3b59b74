"""Validated configuration: the YAML files in configs/ plus an optional user override file.

Every number the model and planners use comes from here, so that a benchmark run can be
reproduced from its config alone. Unknown keys are rejected: a misspelt key that silently
fell back to a default would change results without anyone noticing.
"""

from __future__ import annotations

import math
import re
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, get_args

import yaml
from pydantic import (
    AfterValidator,
    BaseModel,
    ConfigDict,
    Field,
    PositiveFloat,
    ValidationError,
    ValidationInfo,
    field_validator,
    model_validator,
)

from shelfpick.bounded import Refused, parse_yaml, read_bounded
from shelfpick.errors import ConfigError


def registered_names(kind: str) -> tuple[str, ...]:
    """The names a registry offers: `algorithm` (planning.policies.POLICIES), `perception`
    (execution.perceivers.PERCEPTION_MODES), `appearance` (execution.appearance.APPEARANCE_MODES),
    `target rule` (perception.target_rules.TARGET_RULES), `detector` (perception.detectors.DETECTORS)
    `motion world` (execution.collision.MOTION_WORLDS) or `simplifier`
    (execution.simplify.SIMPLIFIERS).
    Looked up when a config is validated, not when this module is imported, since the registries'
    modules import this one."""
    if kind == "algorithm":
        from shelfpick.planning.policies import ALGORITHM_NAMES

        return ALGORITHM_NAMES
    if kind == "perception":
        from shelfpick.execution.perceivers import PERCEPTION_MODES

        return tuple(PERCEPTION_MODES)
    if kind == "appearance":
        from shelfpick.execution.appearance import APPEARANCE_MODES

        return APPEARANCE_MODES
    if kind == "target rule":
        from shelfpick.perception.target_rules import TARGET_RULES

        return tuple(TARGET_RULES)
    if kind == "detector":
        from shelfpick.perception.detectors import DETECTORS

        return tuple(DETECTORS)
    if kind == "motion world":
        from shelfpick.execution.collision import MOTION_WORLDS

        return MOTION_WORLDS
    if kind == "simplifier":
        from shelfpick.execution.simplify import SIMPLIFIERS

        return tuple(SIMPLIFIERS)
    raise KeyError(kind)


def _registered(kind: str) -> AfterValidator:
    def check(value: str) -> str:
        names = registered_names(kind)
        if value not in names:
            raise ValueError(f"unknown {kind} {value!r} (known: {', '.join(names)})")
        return value

    return AfterValidator(check)


AlgorithmName = Annotated[str, _registered("algorithm")]
PerceptionMode = Annotated[str, _registered("perception")]
AppearanceMode = Annotated[str, _registered("appearance")]
TargetRuleName = Annotated[str, _registered("target rule")]
DetectorName = Annotated[str, _registered("detector")]
MotionWorldName = Annotated[str, _registered("motion world")]
SimplifierName = Annotated[str, _registered("simplifier")]


# Upper bounds of command-line values (the CLI's options are built before any config is read,
# so these are constants; NoiseConfig holds the config file to the same bounds).
MAX_NOISE_XY = 0.05  # m: a position σ of 5 cm is an object's width, no longer a perception
MAX_NOISE_YAW = math.pi  # rad: beyond half a turn a yaw σ means nothing
MAX_NOISE_SIZE = 0.02  # m: four times the thinnest generated side's σ would make objects vanish
MAX_SHELF_SIZE = 5.0  # m: --width and --depth of a generated shelf


def _mentions_bool(annotation: Any) -> bool:
    return annotation is bool or any(_mentions_bool(a) for a in get_args(annotation))


def _holds_bool(value: Any) -> bool:
    if isinstance(value, bool):
        return True
    if isinstance(value, (list, tuple)):
        return any(_holds_bool(v) for v in value)
    if isinstance(value, dict):
        return any(_holds_bool(v) for v in value.values())
    return False


class _Strict(BaseModel):
    # NaN and infinity are never a setting; `true` is not the number 1 (see _no_bools)
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    @field_validator("*", mode="before")
    @classmethod
    def _no_bools(cls, value: Any, info: ValidationInfo) -> Any:
        """pydantic reads `true` as 1 for an int or float field; YAML's booleans are only for
        the fields declared bool (a nested model checks its own fields)."""
        if info.field_name is None:
            return value
        annotation = cls.model_fields[info.field_name].annotation
        if isinstance(annotation, type) and issubclass(annotation, BaseModel):
            return value
        if not _mentions_bool(annotation) and _holds_bool(value):
            raise ValueError(f"a boolean is not a number (got {value!r})")
        return value


class GripperConfig(_Strict):
    stroke: float = Field(gt=0)
    grip_margin: float = Field(ge=0)
    min_width: float = Field(gt=0)
    finger: float = Field(ge=0)
    safety: float = Field(ge=0)

    @model_validator(mode="after")
    def _margin_below_stroke(self) -> GripperConfig:
        if self.grip_margin >= self.stroke:
            raise ValueError("grip_margin must be smaller than stroke")
        return self

    @property
    def max_width(self) -> float:
        return self.stroke - self.grip_margin


class ModelConfig(_Strict):
    sector_deg: float = Field(gt=0, le=90)
    bin_deg: float = Field(gt=0)
    box_face_dev_deg: float = Field(ge=0, le=45)
    cup_half_deg: float = Field(ge=0, le=180)
    footprint: Literal["polygon", "circle"]
    geometry_eps: float = Field(ge=0, lt=1e-3)
    angle_eps_deg: float = Field(ge=0, lt=1e-3)

    @model_validator(mode="after")
    def _whole_bins(self) -> ModelConfig:
        bins = 2 * self.sector_deg / self.bin_deg
        if abs(bins - round(bins)) > 1e-9:
            raise ValueError("2*sector_deg must be a whole multiple of bin_deg")
        return self

    @property
    def n_bins(self) -> int:
        return int(round(2 * self.sector_deg / self.bin_deg))

    def bin_offsets_rad(self) -> list[float]:
        """Bin-centre angles θ_k relative to the robot direction."""
        return [math.radians(-self.sector_deg + (k + 0.5) * self.bin_deg) for k in range(self.n_bins)]


class SearchBudget(_Strict):
    max_nodes: int = Field(gt=0)
    time_limit_s: float = Field(gt=0)


class GlobalBudget(SearchBudget):
    max_orders: int = Field(ge=1)


class LocalBudget(_Strict):
    max_checks: int = Field(gt=0)


class OptimalBudget(SearchBudget):
    max_refusals: int = Field(ge=0)
    max_orders: int = Field(ge=1)


class PlannerConfig(_Strict):
    default_algo: AlgorithmName
    optimal: OptimalBudget
    # `global` is a Python keyword, hence the alias.
    global_: GlobalBudget = Field(alias="global")
    local: LocalBudget
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, populate_by_name=True)


class Range(_Strict):
    lo: float
    hi: float

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, value: Any) -> Any:
        if isinstance(value, (list, tuple)):
            if len(value) != 2:
                raise ValueError("a range is a list [lo, hi]")
            return {"lo": value[0], "hi": value[1]}
        return value

    @model_validator(mode="after")
    def _ordered(self) -> Range:
        if not (0 < self.lo <= self.hi):
            raise ValueError("a range needs 0 < lo <= hi")
        return self


class CylinderRanges(_Strict):
    radius: Range
    height: Range


class CupRanges(_Strict):
    radius: Range
    height: Range
    handle_length: Range
    handle_width: Range


class BoxRanges(_Strict):
    size_a: Range
    size_b: Range
    height: Range


class GeneratorConfig(_Strict):
    gap: float = Field(ge=0)
    placement_tries: int = Field(gt=0)
    max_attempts: int = Field(gt=0)
    max_fill: float = Field(gt=0, le=1)
    require_reachable: bool
    require_solvable: bool
    shape_weights: dict[Literal["cylinder", "cup", "box"], float]
    cylinder: CylinderRanges
    cup: CupRanges
    box: BoxRanges
    target: BoxRanges

    @model_validator(mode="after")
    def _weights(self) -> GeneratorConfig:
        if any(w < 0 for w in self.shape_weights.values()) or sum(self.shape_weights.values()) <= 0:
            raise ValueError("shape_weights must be non-negative and not all zero")
        return self


class SimBenchConfig(_Strict):
    n: list[int]
    instances: int = Field(gt=0)
    algorithms: list[AlgorithmName]


class MotionBenchConfig(_Strict):
    grasp_n: int = Field(ge=2)  # objects per scene of the one-grasp measurement
    plan_n: list[int]  # scene sizes of the whole `plan --motion --algo global` measurement
    instances: int = Field(gt=0)
    worlds: list[MotionWorldName] = Field(min_length=1)


# Camera mounts: two tripods in front of the shelf (its front left and front right corners) and the
# wrist. A tripod's frames are "fixed" frames in a bag (their pose on tf_static), the wrist's not.
Mount = Literal["fixed", "fixed_right", "wrist"]
CAMERA_MOUNTS: tuple[Mount, ...] = ("fixed", "fixed_right", "wrist")
TRIPODS = ("fixed", "fixed_right")


class PerceptionBenchConfig(_Strict):
    n: list[int]
    instances: int = Field(gt=0)
    cameras: list[Mount] = Field(min_length=1)
    min_visible: float = Field(ge=0, le=1)
    match_distance: float = Field(gt=0)
    height_off: float = Field(gt=0)
    cup_yaw_off: float = Field(gt=0, le=180)


class RetrieveBenchConfig(_Strict):
    n: int = Field(ge=2)
    seeds: list[Annotated[int, Field(ge=0)]] = Field(min_length=1)
    algorithm: AlgorithmName
    perception: PerceptionMode
    wall_target_s: float = Field(gt=0)


class TwinBenchConfig(_Strict):
    n: list[int]
    instances: int = Field(gt=0)
    algorithm: AlgorithmName


class EvalConfig(_Strict):
    n: list[int]
    instances: int = Field(gt=0)
    algorithms: list[AlgorithmName]
    perception: PerceptionMode
    confidence: float = Field(gt=0, lt=1)

    @property
    def z(self) -> float:
        from statistics import NormalDist

        return NormalDist().inv_cdf(0.5 + self.confidence / 2)


class FitView(_Strict):
    """One synthetic object for the fit benchmark (shelfpick.datasets.synthetic_views)."""

    shape: Literal["box", "cylinder", "cup"]
    x: float
    y: float
    yaw: float
    h: float = Field(gt=0)
    a: float | None = Field(default=None, gt=0)
    b: float | None = Field(default=None, gt=0)
    r: float | None = Field(default=None, gt=0)
    hl: float | None = Field(default=None, gt=0)
    hw: float | None = Field(default=None, gt=0)

    @model_validator(mode="after")
    def _dimensions(self) -> FitView:
        need = {"box": ("a", "b"), "cylinder": ("r",), "cup": ("r", "hl", "hw")}[self.shape]
        missing = [k for k in need if getattr(self, k) is None]
        if missing:
            raise ValueError(f"a {self.shape} needs {', '.join(missing)}")
        return self


class FitsBenchConfig(_Strict):
    repeats: int = Field(ge=1)
    points: int = Field(ge=1)
    seed: int = Field(ge=0)
    pixel_step: float = Field(gt=0, le=1)
    camera: tuple[float, float, float]
    views: dict[Literal["box", "cylinder", "cup"], FitView] = Field(min_length=1)

    @model_validator(mode="after")
    def _named_by_shape(self) -> FitsBenchConfig:
        for name, view in self.views.items():
            if view.shape != name:
                raise ValueError(f"views.{name} is a {view.shape}: each view is timed with its own shape's fit")
        return self


class BenchConfig(_Strict):
    n: list[int]
    instances: int = Field(gt=0)
    seed: int = Field(ge=0)
    algorithms: list[AlgorithmName]
    time_quantile: float = Field(gt=0, lt=1)
    sim: SimBenchConfig
    motion: MotionBenchConfig
    perception: PerceptionBenchConfig
    retrieve: RetrieveBenchConfig
    twin: TwinBenchConfig
    eval: EvalConfig
    fits: FitsBenchConfig


class PhysicsConfig(_Strict):
    time_step: float = Field(gt=0)
    gravity: float
    settle_steps: int = Field(ge=0)


class TubConfig(_Strict):
    """How the arm uses the drop-off tub; where the tub is and its size are the cell's (cell.drop_off)."""

    release_heights: list[float] = Field(min_length=1)
    drop_headings_deg: list[float]
    spot_offset: float = Field(ge=0)
    spot_grid: int = Field(ge=1)
    spot_order: Literal["far_first", "emptiest"]
    max_spot_plans: int = Field(ge=1)
    arm_clearance: float = Field(ge=0)
    carry_clearance: float = Field(ge=0)
    back_off: float = Field(ge=0)


class RobotConfig(_Strict):
    home: tuple[float, float, float, float, float, float, float]
    joint_speed: float = Field(gt=0)
    arm_force: float = Field(gt=0)
    converge_steps: int = Field(ge=0)


class ObjectPhysics(_Strict):
    mass: dict[Literal["box", "cylinder", "cup"], float]
    lateral_friction: float = Field(ge=0)
    spinning_friction: float = Field(ge=0)
    rolling_friction: float = Field(ge=0)
    sleep_threshold: float | None = Field(default=None, gt=0)
    target_color: tuple[float, float, float]
    palette: list[tuple[float, float, float]] = Field(min_length=1)


class SimGripperConfig(_Strict):
    force: float = Field(gt=0)
    pad_friction: float = Field(ge=0)
    hold_force: float = Field(gt=0)
    close_steps: int = Field(gt=0)
    open_steps: int = Field(gt=0)
    min_contact_pads: int = Field(ge=0, le=2)


class GraspConfig(_Strict):
    height_fraction: float = Field(gt=0, lt=1)
    min_height: float = Field(gt=0)
    top_clearance: float = Field(ge=0)
    pregrasp_clearance: float = Field(gt=0)
    wall_clearance: float = Field(ge=0)
    tool_length: float = Field(ge=0)
    min_approach: float = Field(gt=0)
    short_approach: bool  # a line without IK out to the pre-grasp falls back on its reached part
    short_approach_margin: float = Field(ge=0)  # ... ending this far short of where IK gave out
    lift: float = Field(ge=0)
    pullout_margin: float = Field(ge=-0.002, le=0.01)  # below -2 mm would let the held object pass through others
    pullout_brush: bool
    pinch_to_palm: float = Field(gt=0)
    palm_clearance: float = Field(ge=0)
    pad_half_length: float = Field(gt=0)
    fingertip_overhang: float = Field(ge=0)
    shallow_backoff: float = Field(ge=0)
    slip_distance: float = Field(gt=0)
    direction_margin: float = Field(ge=0)
    squaring_clearance: float = Field(ge=0)
    squaring_step_deg: float = Field(gt=0, le=45)


class MotionConfig(_Strict):
    world: MotionWorldName  # where collision checks and IK are answered (execution.collision.MOTION_WORLDS)
    ik_q7_step: float = Field(gt=0, le=0.5)  # rad between the seventh-joint values the closed-form IK sweeps
    ik_cache_poses: int = Field(ge=0)  # poses whose closed-form IK answers a planning world keeps
    line_cache_lines: int = Field(ge=0)  # straight lines whose kinematics a planning world keeps
    max_checks: int = Field(gt=0)
    segment_check_step: float = Field(gt=0)
    home_escape_step: float = Field(gt=0)
    home_clearance: float = Field(ge=0, le=0.02)
    rrt_check_step: float = Field(gt=0)
    cartesian_step: float = Field(gt=0)
    max_joint_step: float = Field(gt=0)
    collision_margin: float = Field(ge=0)
    held_margin: float = Field(ge=0)
    ik_attempts: int = Field(gt=0)
    grasp_ik_solutions: int = Field(gt=0)
    ik_iterations: int = Field(gt=0)
    ik_position_tol: float = Field(gt=0)
    ik_orientation_tol: float = Field(gt=0)
    ik_refine_fraction: float = Field(gt=0, le=1)
    line_ik_iterations: int = Field(ge=0)
    line_ik_position_tol: float = Field(gt=0)
    line_ik_orientation_tol: float = Field(gt=0)
    line_ik_damping: float = Field(ge=0)
    line_ik_fd_step: float = Field(gt=0, lt=0.01)
    sigma_margin_k: float = Field(ge=0)
    sigma_margin_cap: float = Field(ge=0, le=0.02)  # Bullet reports no contact beyond its 2 cm breaking threshold
    simplifier: SimplifierName  # how an RRTConnect path is shortened (execution.simplify.SIMPLIFIERS)
    simplify_rounds: int = Field(ge=0)
    max_directions: int = Field(gt=0)
    why_directions: int = Field(ge=0)


class ReachMapConfig(_Strict):
    """The arm-reach map (execution/reach_map.py): whether planning asks it, which file, and
    the grid `shelfpick reach-map` samples."""

    enabled: bool
    file: Path | None  # None: the map shipped in the package
    bearings_deg: tuple[float, float, float]  # lo, hi, step: from the base's facing direction
    offset_step_deg: float = Field(gt=0)  # over the model's sector
    heights: list[float] = Field(min_length=1)  # grasp heights sampled, ascending
    radii: tuple[float, float, float]  # lo, hi, step of the coarse scan: pinch point to base, m
    refine: float = Field(gt=0)  # m: each end of a ray's span found to within this
    margin: float = Field(ge=0)  # m: a distance this far outside the spans still counts as within reach
    ik_restarts: int = Field(ge=0)
    seed: int = Field(ge=0)

    @model_validator(mode="after")
    def _grid(self) -> ReachMapConfig:
        for name, (lo, hi, step) in (("bearings_deg", self.bearings_deg), ("radii", self.radii)):
            if not (hi > lo and step > 0):
                raise ValueError(f"{name} is [lo, hi, step] with hi > lo and step > 0")
        if self.radii[0] < 0:
            raise ValueError("radii must not be negative")
        if sorted(self.heights) != self.heights or self.heights[0] <= 0:
            raise ValueError("heights must be positive and ascending")
        return self


class JudgeConfig(_Strict):
    max_shift: float = Field(gt=0)
    max_tilt_deg: float = Field(gt=0)


class ReplanConfig(_Strict):
    enabled: bool
    max_shift: float = Field(gt=0)
    max_turn_deg: float = Field(gt=0)
    shorter: bool  # with `enabled`: plan again after every removal, taken only when it removes fewer


class RenderConfig(_Strict):
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    every_steps: int = Field(gt=0)
    camera_eye: tuple[float, float, float]
    camera_target: tuple[float, float, float]
    fov_deg: float = Field(gt=0, lt=180)


def _pair(value: Any, what: str) -> Any:
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ValueError(f"a {what} is a list [lo, hi]")
        return {"lo": value[0], "hi": value[1]}
    return value


class Span(_Strict):
    """A closed interval [lo, hi] of non-negative numbers something is drawn from, written [lo, hi]."""

    lo: float = Field(ge=0)
    hi: float = Field(ge=0)

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, value: Any) -> Any:
        return _pair(value, "span")

    @model_validator(mode="after")
    def _ordered(self) -> Span:
        if self.lo > self.hi:
            raise ValueError("a span needs lo <= hi")
        return self


class Share(Span):
    """A span of fractions (of a face, of a height): within [0, 1]."""

    @model_validator(mode="after")
    def _fraction(self) -> Share:
        if self.hi > 1:
            raise ValueError("a share is at most 1")
        return self


class CountSpan(_Strict):
    lo: int = Field(ge=0)
    hi: int = Field(ge=0)

    @model_validator(mode="before")
    @classmethod
    def _from_pair(cls, value: Any) -> Any:
        return _pair(value, "count span")

    @model_validator(mode="after")
    def _ordered(self) -> CountSpan:
        if self.lo > self.hi:
            raise ValueError("a count span needs lo <= hi")
        return self


class StripeConfig(_Strict):
    probability: float = Field(ge=0, le=1)
    count: CountSpan
    width: Share


class BlockConfig(_Strict):
    probability: float = Field(ge=0, le=1)
    count: CountSpan
    size: Share


class LabelConfig(_Strict):
    probability: float = Field(ge=0, le=1)
    size: Share
    margin: float = Field(ge=0, lt=0.5)
    marks: CountSpan
    mark_height: Share
    dash: Span
    gap: float = Field(ge=0)
    colour: tuple[float, float, float]
    mark_colour: tuple[float, float, float]


class LogoConfig(_Strict):
    probability: float = Field(ge=0, le=1)
    size: Share
    ring_probability: float = Field(ge=0, le=1)
    ring_inner: float = Field(gt=0, lt=1)


class PrintConfig(_Strict):
    """The built-in procedural prints (execution/prints.py)."""

    pixels_per_m: float = Field(gt=0)
    max_side_px: int = Field(ge=8)
    keep_main_colour: bool
    main_share: Share
    colours: CountSpan
    min_colour_distance: float = Field(ge=0, le=math.sqrt(3))
    colour_tries: int = Field(ge=1)
    stripes: StripeConfig
    blocks: BlockConfig
    label: LabelConfig
    logo: LogoConfig


class LightingConfig(_Strict):
    """The light TinyRenderer shades with: PyBullet's fixed one, or one drawn per frame."""

    random: bool
    direction: tuple[float, float, float]
    direction_jitter_deg: float = Field(ge=0, le=180)
    colour_jitter: float = Field(ge=0, le=1)
    ambient: Span
    diffuse: Span
    specular: Span

    @field_validator("direction")
    @classmethod
    def _nonzero(cls, value: tuple[float, float, float]) -> tuple[float, float, float]:
        if not any(value):
            raise ValueError("the light direction must not be zero")
        return value


class AppearanceConfig(_Strict):
    """What the objects look like to the cameras (docs/appearance.md)."""

    mode: AppearanceMode
    textures: str | None = None
    target_texture: str | None = None
    cylinder_segments: int = Field(ge=8)
    print: PrintConfig
    lighting: LightingConfig

    @property
    def printed(self) -> bool:
        """Whether objects wear images: the printed mode, or any image given (which implies it)."""
        return self.mode != "flat" or self.textures is not None or self.target_texture is not None


class TwinConfig(_Strict):
    """`run --execute`: the world built from a recording, and how its camera is compared with the recording's."""

    arm_pose: tuple[float, float, float, float, float, float, float]
    depth_noise: bool
    shelf_tolerance: float = Field(ge=0)
    heat_max_mm: float = Field(gt=0)
    off_mm: float = Field(gt=0)
    colour_gain_max: float = Field(ge=1)
    gif: bool


class SimConfig(_Strict):
    physics: PhysicsConfig
    tub: TubConfig
    robot: RobotConfig
    objects: ObjectPhysics
    gripper: SimGripperConfig
    grasp: GraspConfig
    motion: MotionConfig
    reach_map: ReachMapConfig
    judge: JudgeConfig
    replan: ReplanConfig
    render: RenderConfig
    appearance: AppearanceConfig
    twin: TwinConfig


class IntrinsicsConfig(_Strict):
    width: int = Field(gt=0)
    height: int = Field(gt=0)
    fx: float = Field(gt=0)
    fy: float = Field(gt=0)
    cx: float
    cy: float


class FixedMount(_Strict):
    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    arm_park: tuple[float, float, float, float, float, float, float]


class WristMount(_Strict):
    position: tuple[float, float, float]
    rpy: tuple[float, float, float]
    view_eye: tuple[float, float, float]
    view_target: tuple[float, float, float]
    view_seed: tuple[float, float, float, float, float, float, float]


class FrameIds(_Strict):
    """TF frame names in bags (docs/recordings.md); a camera's own frames are named after its
    realsense-ros camera_name, and read from its images' headers."""

    world: str = Field(min_length=1)
    base: str = Field(min_length=1)
    color_in_link: tuple[float, float, float]

    @field_validator("world", "base")
    @classmethod
    def _tf2_name(cls, name: str) -> str:
        if name.startswith("/"):
            raise ValueError("a tf2 frame name has no leading slash")
        return name


class CameraConfig(_Strict):
    intrinsics: IntrinsicsConfig
    clip: tuple[float, float]
    min_range: float = Field(ge=0)
    max_range: float = Field(gt=0)
    noise_per_m2: float = Field(ge=0)
    grazing_deg: float = Field(gt=0, le=90)
    edge_jump: float = Field(gt=0)
    fixed: FixedMount
    fixed_right: FixedMount
    wrist: WristMount
    look_period_s: float = Field(gt=0)
    frame_ids: FrameIds

    @model_validator(mode="after")
    def _ranges(self) -> CameraConfig:
        if not 0 < self.clip[0] < self.clip[1]:
            raise ValueError("clip must be [near, far] with 0 < near < far")
        if self.min_range >= self.max_range:
            raise ValueError("min_range must be below max_range")
        return self


# Topics under a camera's namespace, as realsense-ros names them, and the bag-wide ones.
CAMERA_TOPICS = ("color", "color_info", "depth", "depth_info", "depth_raw", "depth_raw_info", "depth_to_color")


class TopicsConfig(_Strict):
    """Camera topics are relative to the camera's namespace (`/<camera_name>/<camera_name>/` in
    ROS 2, `/<camera_name>/` in ROS 1, found in the bag); tf, tf_static and ground_truth are absolute."""

    color: str = Field(min_length=1)
    color_info: str = Field(min_length=1)
    depth: str = Field(min_length=1)
    depth_info: str = Field(min_length=1)
    depth_raw: str = Field(min_length=1)
    depth_raw_info: str = Field(min_length=1)
    depth_to_color: str = Field(min_length=1)
    tf: str = Field(min_length=1)
    tf_static: str = Field(min_length=1)
    ground_truth: str = Field(min_length=1)

    @model_validator(mode="after")
    def _relative(self) -> TopicsConfig:
        for role in CAMERA_TOPICS:
            topic = getattr(self, role)
            if topic.startswith("/"):
                raise ValueError(f"{role} is relative to the camera's namespace (e.g. color/image_raw), not {topic}")
        for role in ("tf", "tf_static", "ground_truth"):
            if not getattr(self, role).startswith("/"):
                raise ValueError(f"{role} must be an absolute topic (starting with /)")
        return self


class CloudConfig(_Strict):
    surface_clearance: float = Field(ge=0)
    top_clearance: float = Field(ge=0)
    crop_margin: float = Field(ge=0)
    plane_band: float = Field(gt=0)
    plane_distance: float = Field(gt=0)
    median_px: int = Field(ge=1)
    fit_window_px: int = Field(ge=1, le=9)
    seed: int = Field(ge=0)

    @model_validator(mode="after")
    def _odd(self) -> CloudConfig:
        if self.median_px > 1 and (self.median_px % 2 == 0 or self.median_px > 5):
            raise ValueError("median_px must be 1, 3 or 5 (OpenCV's median filter on 16-bit depth)")
        if self.fit_window_px % 2 == 0:
            raise ValueError("fit_window_px must be odd (a window centred on its pixel)")
        return self


class SegmentConfig(_Strict):
    depth_jump: float = Field(gt=0)
    depth_jump_per_m: float = Field(ge=0)
    color_jump: float = Field(gt=0)
    seam_normal_px: int = Field(ge=1)
    seam_min_pairs: int = Field(ge=1)
    seam_step: float = Field(gt=0)
    step_blur_px: int = Field(ge=1)
    min_pixels: int = Field(ge=1)
    same_look_min: float = Field(ge=0, le=1)
    join_gap: float = Field(ge=0)
    join_height_tol: float = Field(ge=0)
    join_occluded_share: float = Field(ge=0, le=1)
    join_surface_tol: float = Field(ge=0)
    appendage_share: float = Field(ge=0, le=1)


class TargetFeatures(_Strict):
    """perception/target_features.py: the photo's local features matched in a detection's crop,
    asked when colours leave the target open (rule image)."""

    photo_sides: list[Annotated[int, Field(ge=16, le=4096)]] = Field(min_length=1, max_length=4)
    contrast_threshold: float = Field(gt=0, le=1)
    ratio: float = Field(gt=0, lt=1)
    ransac_px: float = Field(gt=0)
    ransac_iterations: int = Field(ge=1)
    min_inliers: int = Field(ge=3)  # an affine map needs three matches to be fitted at all
    inlier_lead: float = Field(ge=1)
    tie_inliers: int = Field(ge=1)


class TargetRule(_Strict):
    id: str = Field(min_length=1)
    rule: TargetRuleName
    color: tuple[float, float, float]
    max_color_distance: float = Field(gt=0)
    position: tuple[float, float] | None = None
    image: str | None = Field(default=None, min_length=1)
    min_image_score: float = Field(ge=0, le=1)
    image_margin: float = Field(ge=0, le=1)
    view_share: float = Field(ge=0, le=1)
    hue_margin: float = Field(gt=0, le=1)  # 0 would let equal hues pick one of two alike
    min_hue_share: float = Field(ge=0, le=1)
    photo_memo: int = Field(ge=0, le=1024)
    features: TargetFeatures

    @model_validator(mode="after")
    def _position(self) -> TargetRule:
        if self.rule == "nearest" and self.position is None:
            raise ValueError("rule 'nearest' needs position: [x, y]")
        return self


class LookConfig(_Strict):
    """perception/appearance.py: the colour histogram a detection is matched with."""

    hue_bins: int = Field(ge=1, le=180)
    saturation_bins: int = Field(ge=1, le=64)
    value_bins: int = Field(ge=1, le=64)
    min_saturation: int = Field(ge=0, le=255)
    min_value: int = Field(ge=0, le=255)
    hue_blur: float = Field(ge=0, le=0.5)
    photo_strips: list[Annotated[int, Field(ge=1, le=16)]] = Field(max_length=4)
    photo_shading: list[Annotated[float, Field(gt=0, le=2)]] = Field(min_length=1, max_length=16)
    crop_margin_px: int = Field(ge=0, le=64)


class FitConfig(_Strict):
    min_points: int = Field(ge=3)
    height_percentile: float = Field(gt=50, le=100)
    top_band: float = Field(ge=0)
    min_top_points: int = Field(ge=1)
    inlier_tol: float = Field(gt=0)
    residual_trim: float = Field(ge=0, lt=1)
    edge_quantile: float = Field(ge=0, lt=0.5)
    min_face_points: int = Field(ge=1)
    trusted_incidence: float = Field(gt=0, le=math.pi / 2)
    prior_depth: float = Field(gt=0)
    prior_depth_sigma: float = Field(ge=0)
    max_radius: float = Field(gt=0)
    ransac_restarts: int = Field(ge=0)
    min_radius: float = Field(gt=0)
    handle_margin: float = Field(ge=0)
    handle_min_points: int = Field(ge=1)
    handle_max_halfangle: float = Field(gt=0, le=math.pi)
    unseen_handle_sigma_yaw: float = Field(ge=0)
    min_arc: float = Field(gt=0, le=2 * math.pi)
    round_residual_ratio: float = Field(gt=0)
    guessed_arc: float = Field(gt=0, le=2 * math.pi)
    guessed_round_ratio: float = Field(gt=0)
    round_family_max_ratio: float = Field(gt=0)
    edge_loss_px: float = Field(ge=0)


class OcclusionConfig(_Strict):
    ring_px: int = Field(ge=1)
    jump: float = Field(gt=0)
    min_fraction: float = Field(ge=0, le=1)
    sigma_xy: float = Field(ge=0)


class HiddenHandleConfig(_Strict):
    enabled: bool
    step_deg: float = Field(gt=0, le=90)
    inner: float = Field(ge=0)
    reach: float = Field(gt=0)
    radial_samples: int = Field(ge=1)
    z_low: float = Field(ge=0, le=1)
    z_high: float = Field(ge=0, le=1)
    height_samples: int = Field(ge=1)
    margin: float = Field(gt=0)
    min_free_points: int = Field(ge=1)
    evidence_inner: float = Field(ge=0)
    evidence_reach: float = Field(gt=0)
    evidence_halfangle_deg: float = Field(gt=0, le=180)
    evidence_clear: float = Field(ge=0)
    evidence_min_points: int = Field(ge=1)
    evidence_sigma_yaw: float = Field(gt=0)
    evidence_half_width: float = Field(ge=0)
    median_px: int = Field(ge=1)

    @model_validator(mode="after")
    def _ordered(self) -> HiddenHandleConfig:
        if self.reach < self.inner:
            raise ValueError(f"reach {self.reach} is inside inner {self.inner}")
        if self.z_high < self.z_low:
            raise ValueError(f"z_high {self.z_high} is below z_low {self.z_low}")
        return self


class LayoutConfig(_Strict):
    step: float = Field(gt=0)
    max_iterations: int = Field(gt=0)


class FuseConfig(_Strict):
    border_px: int = Field(ge=0)
    min_seen: float = Field(ge=0, le=1)
    min_new_visible: float = Field(ge=0, le=1)
    fragment_overlap: float = Field(ge=0)
    max_axis_gap_deg: float = Field(ge=0, le=45)
    guessed_extent_sigma: float = Field(gt=0)
    same_look_min: float = Field(ge=0, le=1)
    same_look_gap: float = Field(ge=0)
    enclosed_tol: float = Field(ge=0)
    enclosed_share: float = Field(gt=0, le=1)
    hidden_handle_max_gap_deg: float = Field(ge=0, le=180)


class CalibrationViewConfig(_Strict):
    """`shelfpick cell show`: the cloud drawn over the declared shelf (docs/cell.md)."""

    tolerance: float = Field(ge=0)
    max_points: int = Field(ge=100)
    surface_band: float = Field(gt=0)
    surface_flatness: float = Field(gt=0)


class PerceptionConfig(_Strict):
    detector: DetectorName
    threads: int = Field(ge=0, le=256)  # BLAS and OpenCV threads while perceiving (perception/threads.py; 0: theirs)
    topics: TopicsConfig
    cloud: CloudConfig
    segment: SegmentConfig
    target: TargetRule
    look: LookConfig
    max_fit_points: int = Field(ge=10)
    fit: FitConfig
    occlusion: OcclusionConfig
    hidden_handle: HiddenHandleConfig
    layout: LayoutConfig
    fuse: FuseConfig
    calibration: CalibrationViewConfig


class NoiseConfig(_Strict):
    xy: float = Field(ge=0, le=MAX_NOISE_XY)
    yaw: float = Field(ge=0, le=MAX_NOISE_YAW)
    size: float = Field(ge=0, le=MAX_NOISE_SIZE)
    min_size: float = Field(gt=0)


class RobustConfig(_Strict):
    sigma_levels: list[Annotated[float, Field(gt=0)]] = Field(min_length=1)
    max_extra_removals: int = Field(ge=0)
    min_clearance: float = Field(ge=0)
    track_gate_k: float = Field(ge=0)
    max_looks: int = Field(ge=1)
    look_again_cameras: list[Mount] = Field(min_length=1)
    drop_arm_margin: bool
    extent_doubt_k: float = Field(ge=0, le=5)
    yaw_doubt_k: float = Field(ge=0, le=5)
    grip_extent_k: float = Field(ge=0, le=5)
    grip_extra_removals: int = Field(ge=0)


class PipelineConfig(_Strict):
    cameras: list[Mount] = Field(min_length=1)
    grasp_sigma_k: float = Field(ge=0)
    grasp_sigma_fallback: list[Annotated[float, Field(ge=0, lt=1)]]
    replans: int = Field(ge=0)
    noise: NoiseConfig
    robust: RobustConfig


class IoConfig(_Strict):
    """Bounds on the files the CLI reads (configs/io.yaml)."""

    max_scene_bytes: int = Field(gt=0)
    max_config_bytes: int = Field(gt=0)
    max_depth: int = Field(ge=8)  # a scene nests 5 deep, configs/ 4


class DetectorInput(_Strict):
    stride: int = Field(ge=1, le=8)
    xy_centre: tuple[float, float]
    xy_scale: float = Field(gt=0)
    height_scale: float = Field(gt=0)


class DetectorNet(_Strict):
    width: int = Field(ge=2, le=128)
    levels: int = Field(ge=1, le=6)


class DetectorTargets(_Strict):
    offset_scale: float = Field(gt=0)
    size_scale: float = Field(gt=0)


class DetectorDecode(_Strict):
    min_foreground: float = Field(gt=0, lt=1)
    vote_cell: float = Field(gt=0)
    vote_blur_cells: float = Field(ge=0)
    peak_radius: float = Field(gt=0)
    min_votes: float = Field(gt=0)
    assign_radius: float = Field(gt=0)
    footprint_margin: float = Field(ge=0)
    handle_margin: float = Field(ge=0)
    handle_share: float = Field(gt=0, le=1)
    handle_attach: float = Field(ge=0)
    handle_max_share: float = Field(ge=0)
    handle_cup_prob: float = Field(ge=0, le=1)
    split_gap: float = Field(ge=0)
    split_fit_gain: float = Field(ge=0, le=1)
    min_pixels: int = Field(ge=1)
    colour_bin: float = Field(gt=0, le=0.5)
    class_confidence: float = Field(ge=0.5, le=1)
    cup_confidence: float = Field(ge=0.5, le=1)
    handle_min_cup: float = Field(ge=0, le=0.5)
    sigma_xy: float = Field(ge=0)
    sigma_yaw: float = Field(ge=0)
    sigma_extent: float = Field(ge=0)


class DetectorData(_Strict):
    n_objects: tuple[int, int]
    mounts: list[Literal["fixed", "fixed_right"]] = Field(min_length=1)
    eye_jitter: float = Field(ge=0, le=0.2)
    target_jitter: float = Field(ge=0, le=0.2)
    printed_fraction: float = Field(ge=0, le=1)
    keep_main_colour_fraction: float = Field(ge=0, le=1)
    random_lighting_fraction: float = Field(ge=0, le=1)
    visibility_stride: int = Field(ge=1, le=16)
    seed: int = Field(ge=0)

    @model_validator(mode="after")
    def _n_range(self) -> DetectorData:
        lo, hi = self.n_objects
        if not 2 <= lo <= hi:
            raise ValueError("n_objects must be [lo, hi] with 2 <= lo <= hi")
        return self


class DetectorTrain(_Strict):
    epochs: int = Field(ge=1)
    batch: int = Field(ge=1)
    crop: tuple[Annotated[int, Field(ge=16)], Annotated[int, Field(ge=16)]]
    mirror_fraction: float = Field(ge=0, le=1)
    colour_gain: Range
    lr: float = Field(gt=0)
    warmup_fraction: float = Field(ge=0, lt=1)
    weight_decay: float = Field(ge=0)
    val_fraction: float = Field(ge=0, lt=1)
    seed: int = Field(ge=0)
    threads: int = Field(ge=1)
    loss_foreground: float = Field(ge=0)
    loss_class: float = Field(ge=0)
    loss_offset: float = Field(ge=0)
    loss_yaw: float = Field(ge=0)
    loss_size: float = Field(ge=0)


class DetectorValidate(_Strict):
    match_distance: float = Field(gt=0)
    min_visible: float = Field(ge=0, le=1)


class DetectorConfig(_Strict):
    """configs/detector.yaml: the learned detector (perception/detector_*.py, docs/detector.md)."""

    weights: str | None = None
    threads: int = Field(ge=1)
    views: list[Literal["fixed", "wrist"]] = Field(min_length=1)
    input: DetectorInput
    net: DetectorNet
    targets: DetectorTargets
    decode: DetectorDecode
    data: DetectorData
    train: DetectorTrain
    validation: DetectorValidate


def _at(path: str, message: str) -> ValueError:
    """A check across fields, blaming one of them: reported at that field's path under the
    model that checks it (`cell.walls.left: ...`), not at the model's own (`_describe`)."""
    return ValueError(f"{path}: {message}")


class CellWorkspace(_Strict):
    x: tuple[float, float]
    y: tuple[float, float]

    @field_validator("x", "y")
    @classmethod
    def _ordered(cls, value: tuple[float, float]) -> tuple[float, float]:
        if value[1] <= value[0]:
            raise ValueError(f"must be [min, max] with max > min, got {list(value)}")
        return value


class CellShelf(_Strict):
    board_thickness: float = Field(gt=0)
    clear_height: float = Field(gt=0)


class CellWalls(_Strict):
    """The inner faces of the side walls (x) and the back wall (y), as a scene's `workspace.walls`."""

    left: float
    right: float
    back: float
    thickness: float = Field(gt=0)


class CellRobot(_Strict):
    """The robot's base frame (camera.frame_ids.base) in the shelf frame."""

    base: tuple[float, float]
    height: float
    yaw_deg: float = Field(ge=-180, le=180)


class CellDropOff(_Strict):
    x: float
    y: float
    z: float
    size: tuple[PositiveFloat, PositiveFloat, PositiveFloat]
    wall: float = Field(gt=0)

    def outer(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) of the tub's outside."""
        hx, hy = self.size[0] / 2 + self.wall, self.size[1] / 2 + self.wall
        return (self.x - hx, self.x + hx, self.y - hy, self.y + hy)


class CellConfig(_Strict):
    """configs/cell.yaml, or a `--cell FILE`: the user's shelf in the shelf frame (docs/cell.md).
    Every part of the project that needs the shelf's geometry reads it here."""

    workspace: CellWorkspace
    shelf: CellShelf
    walls: CellWalls | None  # None: an open table (`walls: none`)
    robot: CellRobot
    drop_off: CellDropOff

    @field_validator("walls", mode="before")
    @classmethod
    def _open_table(cls, value: Any) -> Any:
        if value is None:
            raise ValueError("give left, right, back and thickness, or `none` for an open table")
        if isinstance(value, str):
            if value != "none":
                raise ValueError(f"must be a mapping of left, right, back and thickness, or none; got {value!r}")
            return None
        return value

    @model_validator(mode="after")
    def _fits_together(self) -> CellConfig:
        (x0, x1), (y0, y1) = self.workspace.x, self.workspace.y
        w = self.walls
        if w is not None:
            if w.left > x0:
                raise _at("walls.left", f"{w.left:g} must be <= workspace x_min {x0:g} (a wall inside the workspace)")
            if w.right < x1:
                raise _at("walls.right", f"{w.right:g} must be >= workspace x_max {x1:g} (a wall inside the workspace)")
            if w.back < y1:
                raise _at("walls.back", f"{w.back:g} must be >= workspace y_max {y1:g} (a wall inside the workspace)")
        bx, by = self.robot.base
        if x0 <= bx <= x1 and y0 <= by <= y1:
            raise _at("robot.base", f"[{bx:g}, {by:g}] lies inside the workspace: the arm stands outside it")
        sx0, sx1, sy0, sy1 = self.outline()
        tx0, tx1, ty0, ty1 = self.drop_off.outer()
        if tx0 < sx1 and sx0 < tx1 and ty0 < sy1 and sy0 < ty1:
            raise _at(
                "drop_off",
                f"the tub (x {tx0:g}..{tx1:g}, y {ty0:g}..{ty1:g}) overlaps the shelf "
                f"(x {sx0:g}..{sx1:g}, y {sy0:g}..{sy1:g}): put it beside the shelf",
            )
        if tx0 <= bx <= tx1 and ty0 <= by <= ty1:
            raise _at("drop_off", f"the robot's base [{bx:g}, {by:g}] stands in the tub")
        return self

    def to_data(self) -> dict[str, Any]:
        """The cell as a cell file holds it (`walls: none` for an open table)."""
        data = self.model_dump(mode="json")
        if self.walls is None:
            data["walls"] = "none"
        return data

    def outline(self) -> tuple[float, float, float, float]:
        """(x0, x1, y0, y1) the shelf's board and walls cover seen from above: the walls' outer
        faces, or the workspace on an open table."""
        (x0, x1), (y0, y1) = self.workspace.x, self.workspace.y
        if self.walls is None:
            return (x0, x1, y0, y1)
        t = self.walls.thickness
        return (self.walls.left - t, self.walls.right + t, y0, self.walls.back + t)


class Config(_Strict):
    gripper: GripperConfig
    model: ModelConfig
    planner: PlannerConfig
    generator: GeneratorConfig
    bench: BenchConfig
    sim: SimConfig
    camera: CameraConfig
    perception: PerceptionConfig
    pipeline: PipelineConfig
    io: IoConfig
    detector: DetectorConfig
    cell: CellConfig

    @model_validator(mode="after")
    def _the_cell_fits(self) -> Config:
        """Settings of other sections bounded by the cell's geometry."""
        rim = self.cell.drop_off.size[2]
        if any(h < 0 or h >= rim for h in self.sim.tub.release_heights):
            raise _at(
                "sim.tub.release_heights",
                f"must lie in [0, the tub's wall height {rim:g} (cell.drop_off.size[2])): "
                "an object let go above the rim may topple out",
            )
        if self.perception.cloud.top_clearance >= self.cell.shelf.clear_height:
            raise _at("perception.cloud.top_clearance", "must be below cell.shelf.clear_height")
        return self

    @property
    def cloud_z_max(self) -> float:
        """The highest a point perception keeps may stand: below the top board's underside."""
        return self.cell.shelf.clear_height - self.perception.cloud.top_clearance


# The config's sections, as the model declares them: --config's help and the override check
# name exactly these, so a section added to Config can never be left out of either.
SECTIONS: tuple[str, ...] = tuple(Config.model_fields)


def _default_dict() -> dict[str, Any]:
    root = resources.files("shelfpick.configs")
    return {name: yaml.safe_load(root.joinpath(f"{name}.yaml").read_text()) for name in SECTIONS}


def _merge(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = _merge(out[key], value)
        else:
            out[key] = value
    return out


# a message `_at` made: the field's path under the model, then what is wrong with it
_AT_FIELD = re.compile(r"^([A-Za-z_]\w*(?:\.[A-Za-z_]\w*|\[\d+\])*): (.+)$", re.DOTALL)


def _describe(err: ValidationError, prefix: str = "") -> str:
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in (prefix, *e["loc"]) if p and not str(p).startswith("function-"))
        msg = e["msg"].removeprefix("Value error, ")
        at = _AT_FIELD.match(msg)
        if at:
            loc, msg = f"{loc}.{at[1]}" if loc else at[1], at[2]
        lines.append(f"{loc}: {msg}" if loc else msg)
    return "; ".join(lines)


# Keys that have moved into the cell: a config file still setting one is told where it went
# rather than only that the key is unknown.
MOVED_TO_CELL = {
    ("sim", "shelf"): "cell.shelf (board_thickness, clear_height) and cell.walls (absolute inner faces)",
    ("sim", "tub", "offset_x"): "cell.drop_off.x (the tub's centre, absolute)",
    ("sim", "tub", "y"): "cell.drop_off.y",
    ("sim", "tub", "size"): "cell.drop_off.size",
    ("sim", "tub", "wall"): "cell.drop_off.wall",
    ("sim", "robot", "base_z"): "cell.robot.height",
    ("perception", "shelf"): "cell.workspace, cell.robot.base, and perception.cloud.top_clearance for z_max",
    ("generator", "width"): "cell.workspace.x",
    ("generator", "depth"): "cell.workspace.y",
    ("generator", "robot_base_y"): "cell.robot.base",
    ("camera", "frame_ids", "base_height"): "cell.robot.height",
    ("camera", "frame_ids", "base_yaw_deg"): "cell.robot.yaw_deg",
}


def _moved(override: dict[str, Any]) -> str | None:
    for path, where in MOVED_TO_CELL.items():
        node: Any = override
        for key in path:
            if not isinstance(node, dict) or key not in node:
                break
            node = node[key]
        else:
            return f"{'.'.join(path)}: moved to {where} (docs/cell.md)"
    return None


def _read_yaml(path: str | Path, limits: IoConfig, what: str) -> Any:
    try:
        text = read_bounded(path, limits.max_config_bytes, "io.max_config_bytes", what)
        return parse_yaml(text, limits.max_depth)
    except Refused as exc:
        raise ConfigError(str(exc), str(path)) from None


def load_cell(path: str | Path, limits: IoConfig | None = None) -> CellConfig:
    """A cell file (`--cell FILE`: the shape of configs/cell.yaml, every key given: a key left
    out would silently be the simulated shelf's), checked alone; errors name the file and the
    field (`cell.walls.left: ...`)."""
    limits = limits or IoConfig.model_validate(_default_dict()["io"])
    data = _read_yaml(path, limits, "cell file")
    if not isinstance(data, dict):
        raise ConfigError("a cell file is a mapping (workspace, shelf, walls, robot, drop_off)", str(path))
    try:
        return CellConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_describe(exc, "cell"), str(path)) from None


def load_config(path: str | Path | None = None, cell: str | Path | None = None) -> Config:
    """The project defaults, overridden section by section by the YAML file at `path`, the
    cell section replaced whole by the cell file at `cell` (`load_cell`)."""
    data = _default_dict()
    sources = []
    # the bounds on reading a config file are the project's own (configs/io.yaml), not the file's
    limits = IoConfig.model_validate(data["io"])
    if path is not None:
        sources.append(str(path))
        override = _read_yaml(path, limits, "config") or {}
        if not isinstance(override, dict):
            raise ConfigError("a config file is a mapping of sections", str(path))
        moved = _moved(override)
        if moved:
            raise ConfigError(moved, str(path))
        unknown = sorted(set(override) - set(SECTIONS), key=str)
        if unknown:
            raise ConfigError(f"{unknown[0]}: unknown section (known: {', '.join(SECTIONS)})", str(path))
        data = _merge(data, override)
    if cell is not None:
        sources.append(str(cell))
        data["cell"] = load_cell(cell, limits).to_data()
    try:
        return Config.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(_describe(exc), ", ".join(sources) or "configs/") from None
