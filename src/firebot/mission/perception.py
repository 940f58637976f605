"""Finding survivors: fuse, detect, read the radiometric thermal image, localise, track, confirm.

At one viewpoint and one head direction the robot holds still and captures ``n`` frame sets.
:meth:`Perception.look` turns them into :class:`Observation` s in world coordinates:

* **Fusion.** Each frame set is registered (thermal °C and AGC display on the colour pixels,
  ``firebot.sim.cameras.register_frame``) and the pairs go through the project's temporal Kalman
  filter (``KalmanFusionStream``), so the noise of a still head averages out over the frames.
* **Face cue (the paper's method).** The project's CNN (``Detector``) runs on the last fused
  frame. Each box reads its registered thermal: a face at skin temperature is evidence of a
  person; a face at room temperature is a poster, a photo or a mannequin.
* **Thermal cue.** On the radiometric °C image (mean over the frames, sampled on a 4 × 4 grid of
  colour pixels), connected regions at skin temperature are back-projected with depth into the
  world: their horizontal extent, height above the floor and pixel count decide whether they are
  a person (lying, sitting, face down, face hidden), a pet (small and at 38 °C), the halo of a hot
  object (radiator, stove), or warm floor/wall near a fire. Regions above ``fire_min_c`` are
  fires (or, flat and high above the floor, a stove's hob).
* **Localisation.** The ``FrameSet`` camera pose is the simulator's truth. It is re-expressed
  relative to the robot's *true* torso pose and that offset is applied to the robot's *estimated*
  pose (:func:`estimated_camera_pose`): the world points are then where the robot believes they
  are. With the oracle pose the two agree.
* **Tracking and confirmation** (:class:`SurvivorTracker`): observations are merged into world
  clusters (centroids within ``cluster_radius_m`` or point sets within ``touch_distance_m``). A
  cluster is a confirmed survivor on evidence only: a face at skin temperature, or a person-sized
  skin-temperature region seen from at least ``min_thermal_sightings`` distinct
  (viewpoint, pan) directions. Everything rejected carries its reason.

Pure runtime: arrays and dataclasses in and out, no file I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from firebot.sim.thermal_registration import CameraPose

CUES = ("face", "thermal")


@dataclass(frozen=True)
class PerceptionConfig:
    """What counts as a person, a decoy and a fire; how observations are merged. Defaults with sources."""

    skin_range_c: tuple[float, float] = (27.0, 37.3)
    """Apparent °C of a person: clothing 30 °C, bare skin 34 °C (``SurvivorConfig``), read several
    degrees low through smoke and across the blurred gaps between limbs; room air is 22 °C. The
    upper end stays below a dog's 38–39 °C."""
    head_contrast_c: float = 1.0
    """Within a person region, cells this much warmer than its median are bare skin (the head;
    clothing reads ~4 °C cooler): the reported position is the largest such blob, the head."""
    face_skin_min_c: float = 30.5
    """A face box's warm quantile must reach this, °C (skin 34 °C; room air 22 °C)."""
    face_max_c: float = 36.0
    """...and its ``face_animal_quantile`` stay below this, °C: a human face reads at most its
    34 °C skin; above, it is an animal's (38.5 °C, blurred at its edges)."""
    face_animal_quantile: float = 0.95
    """The quantile of a face box's thermal reading tested against ``face_max_c``. Not the warm
    (0.75) quantile: a pet's face seen from 3 m, blurred into the room behind it, read 35.6 °C
    there (peak 37.9 °C) and passed as skin (seed 12); over 131 human face readings in seeds
    0–19 the 0.75 quantile stayed ≤ 34.0 °C and the peak ≤ 34.5 °C."""
    animal_body_median_c: float = 31.5
    """A skin region whose median reads above this and whose ``face_animal_quantile`` reads above
    ``face_max_c`` is an animal's body, °C: a pet (38.5 °C) seen from 2-3 m blurs below the 38 °C
    of hot things into a 0.6 m region at 33-35 °C (seed 3: confirmed by a hand beside it). A
    clothed body reads 29-30 °C, and its bare skin no more than its 34 °C: over 1,051 person
    regions of real survivors in this project's light-smoke sweeps the median stayed ≤ 33.3 °C
    and, in the views re-rendered, the 0.95 quantile ≤ 33.8 °C; the pet's read 37.1-37.2 °C."""
    animal_veto_m: float = 0.6
    """A survivor seen only as a face, within this of a face rejected as an animal's or of a
    pet-sized warm shape, is that animal (its face reads cooler from farther, and its blurred
    edge at 31 °C passed as skin beside its 38 °C body on seed 0); a survivor seen only as
    thermal regions within this of a pet-sized warm shape is that shape's cooler part (a
    stove's body beside its 38 °C hottest part, seed 1), m."""
    face_min_width_m: float = 0.11
    """A face box narrower than this in the world (its width × depth / focal length) is a hand,
    m: over the light-smoke sweeps of seeds 0–19, 158 CNN "faces" at skin temperature lay
    0.53–0.65 m from the head, 0.07–0.094 m wide (95 %; the widest, 0.101 m, the upper hand of
    seed 0's side-lying survivor, placed it 0.54 m off): the hands of sitting and lying people.
    4 of the 78 faces on heads were narrower than 0.11 m. A hand is a person's skin (it still
    confirms), but it does not place the head (``Track.position`` uses faces)."""
    face_width_m: float = 0.16
    """What a face box spans, m (an adult's face is 0.14 m across the cheekbones, and the box has
    a margin): ranges a face whose skin has no depth by its size in the image."""
    face_skin_fraction: float = 0.3
    """A face box this much of whose thermal reading is in the skin band, none of it with depth,
    is a face beyond the depth's reach."""
    appliance_rim_m: float = 1.0
    """A thermal-only person within this of a stove or radiator the robot has seen is that
    appliance's warm body or rim (a stove body is 40 °C, ``DecoyConfig``), m."""
    room_margin_c: float = 4.0
    """A face whose warm quantile is below ambient + this is at room temperature (poster, photo)."""
    hot_min_c: float = 38.0
    """Above skin: pets (38.5 °C), radiators (50–70 °C), stove bodies (40 °C), heated walls."""
    fire_min_c: float = 100.0
    """Above this a region is a fire or a hob (issue 13: keep 1 m from anything above 100 °C)."""
    fire_core_fraction: float = 0.5
    """A fire is placed at the depth of its cells reading at least this fraction of its peak, °C
    (the flames themselves, not the blurred rim on things in front of them)."""
    fire_behind_m: float = 0.5
    """A region this much nearer the camera than a hot thing's hottest cells (a fire's flames,
    a heated wall) is in front of it: its blurred heat on the region's edge is not the rim of a
    hot object (``halo_fraction``), m."""
    hob_max_c: float = 340.0
    """A hot region below this peak, lying high and flat (a stove's hob at 0.9 m), is an appliance,
    not a fire (flames are 400–900 °C, ``FireConfig``)."""
    hob_min_height_m: float = 0.7
    """Median height of a hob's points above the floor, m (stoves are 0.9 m tall)."""
    grid_stride: int = 4
    """The thermal cue reads every ``grid_stride``-th colour pixel: 480 × 640 → 120 × 160, the
    thermal camera's own resolution."""
    min_region_cells: int = 12
    """Smallest skin region kept, grid cells (about 0.1 m × 0.1 m at 2 m)."""
    person_min_extent_m: float = 0.6
    """A person-sized region spans at least this horizontally or vertically, m (a dog is 0.55 m)."""
    person_max_extent_m: float = 2.4
    """...and at most this, m (1.7 m adults; more is a heated floor or wall)."""
    person_min_top_m: float = 0.12
    """Its top is at least this far above the floor, m (a lying adult's body is ≥ 0.2 m thick;
    warm floor near a fire is flat)."""
    person_max_top_m: float = 1.6
    """...and at most this, m (survivors are lying or sitting; a heated wall reaches 2.5 m)."""
    floor_height_m: float = 0.04
    """Points lower than this above the floor lie on it, m (depth noise is ~1 cm at 2 m)."""
    floor_flat_fraction: float = 0.6
    """Regions with more than this fraction of points within 4 cm of the floor are warm floor."""
    person_min_contrast_c: float = 1.5
    """A person region reads at least this much warmer than its cool border, °C (skin and clothes
    over a room-temperature floor): over this project's sweeps (light smoke seeds 0–19, none and dense 0–9) the
    235 thermal detections of real survivors read +2.3 °C and more, while 31 of the 208 others
    (a stove's cooler side in dense smoke, heated walls) read below +1 °C."""
    halo_fraction: float = 0.25
    """A skin region whose 1-cell border is more than this fraction hot (> ``hot_min_c``) is the
    blurred rim of a hot object."""
    halo_min_cells: int = 4
    """...as is one with at least this many hot border cells (a pet's 38.5 °C body inside its
    blurred rim; a person's border is room-temperature floor and wall)."""
    region_depth_gap_m: float = 0.3
    """A skin region's points are split where their ranges jump by more than this, and only the
    largest group measures it: a pet's blurred rim lands on the wall behind it, which made a
    0.55 m pet a "1.5 m" region (seed 12), m."""
    halo_depth_gap_m: float = 0.3
    """For a region placed by depth, a hot border cell is its rim only with depth within this of
    the region's points: a hot thing's rim lies at the hot thing. A fire's heated floor beside a
    body in the image, at another range or beyond the depth's reach, is not its rim (seed 15's
    sitting survivor was rejected so), m."""
    max_depth_m: float = 6.0
    """Ignore points farther than this (noise grows with z²; the next viewpoint is nearer)."""
    cluster_radius_m: float = 0.6
    """Observations whose centroids are this close belong to one thing, m."""
    touch_distance_m: float = 0.25
    """...or whose world point sets come this close (a long lying body seen end-on and side-on)."""
    touch_max_distance_m: float = 1.2
    """...but only while their positions are this close, m: two people a few metres apart whose
    limbs come near each other stay two."""
    part_merge_radius_m: float = 1.2
    """A track seen only as part of a body (no face, no region ``Track.whole_body_m`` across)
    within this of a track with a face or a whole body is that body's part (its feet or an
    arm seen from another side), m."""
    cut_merge_radius_m: float = 1.8
    """A part-only track every region of which is cut by the view's edge (legs and feet seen
    with the head out of view) within this of a face is that face's body: a body's part lies
    within its 1.8 m length of its head (seed 14: legs 1.49 m from the face, reported twice), m."""
    lying_merge_radius_m: float = 1.8
    """A track that shows part of a body by the thermal cue alone and lies low (no whole body
    and no face; every depth-placed region's top within ``lying_max_top_m``) within this of a
    face at skin temperature placed that low (a lying survivor's head) is her body: her legs,
    seen apart from her head, m. Light seed 1: a side-lying survivor's legs 1.34 m from her face
    were reported as a second survivor; over every sweep on disk such pairs were the same person
    11 times and another survivor never."""
    survivor_merge_radius_m: float = 0.8
    """Person tracks whose positions come this close are one person, m: a lying body's head and
    its legs or hips, seen from two sides, start two tracks whose positions converge to 0.3–0.6 m
    apart; two people's nearest parts lie a shoulder width (≥ 0.45 m) apart, their reported head
    points more than this."""
    min_thermal_sightings: int = 2
    """A thermal-only survivor needs a person-sized region from this many (viewpoint, pan) pairs."""
    min_face_score: float = 0.0
    """Face boxes below this CNN score are ignored (0: the detector's own threshold decides)."""
    detect_min_face_px: float = 24.0
    """Smallest face searched, colour pixels: a 0.14 m face at 2.7 m (the detector's default of
    40 px reaches only 1.6 m)."""
    detect_max_face_px: float = 160.0
    """Largest face searched, px (a face at 0.4 m); bigger pyramid levels cost time for nothing."""
    kept_points: int = 256
    """World points kept per observation for merging and the report."""
    partial_min_extent_m: float = 0.35
    """A skin region smaller than a person but at least this big (a body partly hidden by
    furniture, or cut by the image edge) is a ``partial`` sighting: not a person on its own, but
    worth a second look, and it counts as one of the two views of a person-sized region."""
    contact_height_m: float = 0.03
    """Without depth (dense smoke hides everything beyond ~1.1 m), a skin region is ranged by
    intersecting the rays of its lowest pixels with the plane this far above the floor (where a
    body meets the floor), m."""
    contact_min_depth_fraction: float = 0.5
    """A region with depth on fewer than this fraction of its cells is placed by floor contact."""
    contact_max_range_m: float = 5.0
    """Floor-contact ranges beyond this are not trusted (a ray grazing the floor), m."""
    contact_cluster_radius_m: float = 1.0
    """Floor-contact positions are coarse (a lying body's near edge, not its centre): they merge
    with tracks this close, m."""
    fire_heated_radius_m: float = 2.5
    """Surfaces within this of a fire are heated into the skin band (``FireConfig``: a surface
    1.5–2.4 m from 600–900 °C flames reads 27–37 °C): a thermal-only person there is rejected,
    only a face at skin temperature confirms one, m."""
    heated_min_gradient_c_per_m: float = 6.0
    """Within ``fire_heated_radius_m``, a thermal-only region whose reading falls by less than
    this per metre away from the heat is a body, not a heated surface, °C/m
    (:meth:`SurvivorTracker.fire_gradient`). Measured on re-rendered views: the heated furniture
    the radius vetoed (seeds 6, 8, 52, 1.7–2.2 m from flames) fell 10–17 °C/m; the survivor it
    vetoed (seed 55, 2.3 m) read +1.8 to +2.7 °C/m, and bodies far from fires −3.6 to +3.3."""
    gradient_min_span_m: float = 0.3
    """The region's points must span this much distance to the heat to measure the slope, m."""
    look_up_tilt_rad: float = -0.1
    """When a person region touches the top of the view, the head looks again at the same pan
    tilted this much (rad, negative = up): from 0.42 m with the D435's 42° vertical view it then
    sees up to 1.2 m at 1.5 m, the head of someone sitting against a wall or slumped on a sofa."""
    relook_budget: int = 12
    """Second looks per mission at candidates seen from one direction only (those that set out
    for a stand-point: a try with no free stand-point costs no walking and spends none). At 8,
    dense seed 0 had spent them all by 400 s, and two survivors seen later (skin faces ranged
    by their size, bodies from two viewpoints, all beyond the depth's reach) never got the look
    from near that confirms them; at 12 both are found. No light or no-smoke mission on disk
    spends more than 6, so the budget binds only in dense smoke."""
    relook_per_track: int = 2
    """Second looks at one candidate at most."""
    relook_distance_m: float = 1.4
    """Stand this far from a candidate for the second look, m (the whole of a lying or sitting
    body in view with the head tilted level; depth noise ~1 cm)."""
    relook_distance_no_depth_m: float = 1.0
    """...or this far when the candidate had no depth (dense smoke: depth reaches ~1.1 m), m."""
    relook_far_m: tuple[float, float] = (2.0, 4.5)
    """When no spot at ``relook_distance_m`` will do, a candidate placed by depth is looked at
    again from a reachable spot this far (min, max) with a clear sight line, away from where it
    was seen: a second direction is what confirms it. Seeds 166 and 171 (not tuned on): a
    lying survivor seen once from 4 m, past a fire's keep-out or beside furniture, and no free
    spot 1.1-1.8 m from her, m."""
    relook_far_clear_m: float = 1.0
    """From afar, the sight line may cross mapped obstacles only this near the candidate (its
    own body, the bed or sofa it lies on), m."""
    relook_aim_height_m: float = 0.35
    """The head tilts to look at this height above the floor at the candidate, m."""
    hint_relook_budget: int = 3
    """Second looks per mission at small skin-temperature shapes (``small_warm`` rejects) with no
    person track near: on seeds 0-9 and 20-29, 27 of 29 such shapes lay within 1.5 m of a
    survivor (a hand, an arm, a sitting body's lap, the rest out of view). Counted apart from
    ``relook_budget``, so they never take a candidate's second look."""
    hint_clear_m: float = 1.2
    """A small warm shape this close to a person track is taken as that person's part, m."""
    wall_surface_m: float = 0.1
    """Region points this near a wall of the floor plan lie on the wall, m."""
    face_wall_surface_m: float = 0.02
    """A face whose points (``wall_surface_fraction`` of them) lie this near a wall of the plan,
    by the pose estimate, is on the wall: a head is round, so even one touching a wall holds its
    face 0.1 m or more out from it (the nearest of the survivors' faces seen in sweeps so far:
    0.04 m, seed 1; a CNN 0.53 "face" on a wall heated to 32 °C behind a fire was a false
    report, seed 61)."""
    wall_surface_fraction: float = 0.6
    """A skin-temperature region with at least this share of its points on a wall of the plan is
    the wall, warmed, not a body: a person against a wall shows the camera a front 0.2-0.4 m
    out from it (seed 37: a 1.2 m region on the wall behind a slumped survivor, its top 1.3 m
    up, took her position 1 m onto the wall)."""
    lying_max_top_m: float = 0.6
    """A body region no higher than this lies on the floor (a lying survivor's top is 0.3-0.45 m;
    a sitting one's 0.8-1.0 m), m: its head is at an end of its length (``head_end_fraction``)."""
    lying_min_extent_m: float = 0.9
    """… and a region at least this long shows the body's length, so its ends are its ends, m."""
    head_end_fraction: float | None = 0.3
    """Of a lying body's length (5-95 % along its main horizontal axis), the share at each end
    where its head may be: the largest skin blob there is the head, not a larger hand by the hip
    or an arm stretched out to the side (seed 5: a 1.37 m view of a survivor on her back from
    her feet, placed by a blob 0.5 m beside her body, 0.58 m off). None: the largest blob."""

    def __post_init__(self) -> None:
        lo, hi = self.skin_range_c
        if not lo < hi <= self.hot_min_c + 1e-9 < self.fire_min_c:
            raise ValueError(
                "need skin_range_c low < high <= hot_min_c < fire_min_c, got "
                f"{self.skin_range_c}, {self.hot_min_c}, {self.fire_min_c}"
            )
        if self.grid_stride < 1 or self.min_region_cells < 1 or self.min_thermal_sightings < 1:
            raise ValueError("grid_stride, min_region_cells and min_thermal_sightings must be >= 1")
        if not 0 < self.person_min_extent_m < self.person_max_extent_m:
            raise ValueError("need 0 < person_min_extent_m < person_max_extent_m")
        if self.cluster_radius_m <= 0 or self.touch_distance_m < 0:
            raise ValueError("cluster_radius_m must be > 0 and touch_distance_m >= 0")
        if not 0 < self.partial_min_extent_m <= self.person_min_extent_m:
            raise ValueError("need 0 < partial_min_extent_m <= person_min_extent_m")
        if self.relook_budget < 0 or self.relook_per_track < 0 or self.hint_relook_budget < 0:
            raise ValueError("relook_budget, relook_per_track and hint_relook_budget must be >= 0")
        if not 0 < self.relook_far_m[0] < self.relook_far_m[1] or self.relook_far_clear_m < 0:
            raise ValueError(f"relook_far_m must be (min, max) with 0 < min < max and "
                             f"relook_far_clear_m >= 0, got {self.relook_far_m}, {self.relook_far_clear_m}")
        if self.relook_distance_m <= 0 or self.relook_distance_no_depth_m <= 0:
            raise ValueError("relook distances must be > 0")
        merges = {name: getattr(self, name) for name in ("survivor_merge_radius_m", "part_merge_radius_m",
                                                         "cut_merge_radius_m", "lying_merge_radius_m")}  # fmt: skip
        if any(value < 0 for value in merges.values()):
            raise ValueError(f"merge radii must be >= 0, got {merges}")


# ---------------------------------------------------------------------------- poses
@dataclass(frozen=True)
class PlanarPose:
    """x, y (m) and yaw (rad) of the torso in the world (the robot's ``Pose2D`` has these too)."""

    x: float
    y: float
    yaw: float


def _rot_z(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def estimated_camera_pose(camera: CameraPose, true_pose, estimated_pose) -> CameraPose:
    """The camera where the robot believes it is.

    ``camera`` is the simulator's world pose of the camera. With T_true the torso's true planar
    pose (x, y, yaw; z kept) and T_est the estimate: the camera relative to the torso is
    T_true⁻¹ · camera, and the believed camera is T_est · (T_true⁻¹ · camera). Roll, pitch and
    height stay as the head and IMU measure them; only x, y and yaw come from the estimate.
    """
    r_true, r_est = _rot_z(float(true_pose.yaw)), _rot_z(float(estimated_pose.yaw))
    t_true = np.array([float(true_pose.x), float(true_pose.y), 0.0])
    t_est = np.array([float(estimated_pose.x), float(estimated_pose.y), 0.0])
    offset = r_true.T @ (np.asarray(camera.position, float) - t_true)  # camera in the torso frame
    rotation = r_est @ r_true.T @ np.asarray(camera.rotation, float)
    return CameraPose(position=r_est @ offset + t_est, rotation=rotation)


# ---------------------------------------------------------------------------- observations
@dataclass
class Observation:
    """One sighting in one direction: a face box, a thermal region or a hot region."""

    cue: str
    """``face`` (CNN box), ``thermal`` (skin-temperature region) or ``hot`` (above skin)."""
    verdict: str
    """``person`` (evidence of a survivor), ``fire``, or ``reject``."""
    reason: str
    """Why: the measurements behind the verdict, in words."""
    position: np.ndarray
    """(3,) world m in the robot's estimated frame: the median of ``points``."""
    points: np.ndarray
    """(K, 3) world points of the box / region (subsampled), estimated frame."""
    box: tuple[float, float, float, float]
    """(x0, y0, x1, y1) colour pixels."""
    temperature_c: float
    """The median (faces: the warm quantile) apparent temperature, °C."""
    peak_c: float
    score: float = 0.0
    """CNN face probability (faces); 0 for thermal regions."""
    extent_m: float = 0.0
    top_m: float = 0.0
    kind: str = ""
    """For rejections and fires: what it looks like (``poster``, ``pet``, ``radiator``, ``fire`` …)."""
    viewpoint: int = -1
    pan: float = 0.0
    placement: str = "depth"
    """``depth`` (points from the depth camera) or ``floor_contact`` (no depth: ranged where the
    region's lowest pixels meet the floor; coarse)."""
    contrast_c: float = float("nan")
    """Region median minus the median of its (not hot) border, °C: a body on a room-temperature
    floor stands out; a surface heated by a fire fades into its surroundings."""
    cut_off: bool = False
    """The region touches the edge of the thermal view: part of the body (often the head) may be
    outside, so a cut whole-body view does not place the head as an uncut one does."""
    camera_xy: tuple[float, float] = (float("nan"), float("nan"))
    """Where the (estimated) camera stood, m: a second look comes from another direction."""
    cut_top: bool = False
    """The region touches the top of the thermal view: a sitting or slumped body whose head is
    above the view (the viewpoints' tilt looks down at the floor); the mission looks up."""
    point_temperatures_c: np.ndarray | None = None
    """(K,) °C: each of ``points``' thermal reading (thermal regions placed by depth; else None)."""
    head_cells: int = 0
    """Grid cells of the region's largest bare-skin blob (its head, or a hand), 0 for none: one
    body seen as two regions in one view (cooler clothing between) has its head in the one with
    the larger blob."""

    @property
    def view(self) -> tuple[int, float]:
        """The direction it was seen in: (viewpoint, pan rounded to 1 mrad)."""
        return self.viewpoint, round(self.pan, 3)

    @property
    def range_m(self) -> float:
        """Horizontal distance from the camera to the observation, m."""
        return float(np.hypot(self.position[0] - self.camera_xy[0], self.position[1] - self.camera_xy[1]))

    def summary(self) -> dict:
        return {
            "cue": self.cue, "verdict": self.verdict, "kind": self.kind, "reason": self.reason,
            "position": np.round(self.position, 3).tolist(),
            "box": [round(float(v), 1) for v in self.box],
            "temperature_c": round(float(self.temperature_c), 2),
            "peak_c": round(float(self.peak_c), 2), "score": round(float(self.score), 4),
            "extent_m": round(float(self.extent_m), 3), "top_m": round(float(self.top_m), 3),
            "viewpoint": self.viewpoint, "pan": round(float(self.pan), 4),
            "placement": self.placement, "cut_off": self.cut_off,
            "contrast_c": None if not np.isfinite(self.contrast_c) else round(float(self.contrast_c), 2),
        }  # fmt: skip

    def record(self) -> dict:
        """:meth:`summary` plus what placing and merging read (tracks.json: a track's placement
        can be re-derived from its record)."""
        camera = [None if not np.isfinite(v) else round(float(v), 3) for v in self.camera_xy]
        return {**self.summary(), "cut_top": self.cut_top, "head_cells": int(self.head_cells),
                "camera_xy": camera}  # fmt: skip

    @classmethod
    def from_record(cls, data: dict) -> Observation:
        """The observation back from its :meth:`record` (points are not recorded: empty)."""
        camera = tuple(np.nan if v is None else float(v) for v in data.get("camera_xy", (None, None)))
        contrast = data.get("contrast_c")
        return cls(
            cue=data["cue"], verdict=data["verdict"], reason=data["reason"],
            position=np.asarray(data["position"], float), points=np.zeros((0, 3)),
            box=tuple(data["box"]), temperature_c=data["temperature_c"], peak_c=data["peak_c"],
            score=data["score"], extent_m=data["extent_m"], top_m=data["top_m"], kind=data["kind"],
            viewpoint=data["viewpoint"], pan=data["pan"], placement=data["placement"],
            contrast_c=np.nan if contrast is None else float(contrast), cut_off=data["cut_off"],
            camera_xy=camera, cut_top=data.get("cut_top", False), head_cells=data.get("head_cells", 0),
        )  # fmt: skip


def _subsample(points: np.ndarray, k: int) -> np.ndarray:
    if len(points) <= k:
        return points
    index = np.linspace(0, len(points) - 1, k).round().astype(int)  # deterministic
    return points[index]


def _grid_points(depth: np.ndarray, intrinsics, pose: CameraPose, stride: int):
    """World points (rows, cols, 3) of every ``stride``-th colour pixel; NaN where depth is missing."""
    rows = np.arange(stride // 2, depth.shape[0], stride)
    cols = np.arange(stride // 2, depth.shape[1], stride)
    z = depth[np.ix_(rows, cols)].astype(np.float64)  # (r, c)
    z[z <= 0] = np.nan
    x = (cols[None, :] + 0.5 - intrinsics.cx) / intrinsics.fx * z
    y = (rows[:, None] + 0.5 - intrinsics.cy) / intrinsics.fy * z
    camera = np.stack([x, y, z], axis=-1)  # (r, c, 3) OpenCV camera frame
    world = camera @ np.asarray(pose.rotation).T + np.asarray(pose.position)
    return world, rows, cols, z


def _range_groups(ranges: np.ndarray, gap_m: float) -> list[np.ndarray]:
    """Indices into ``ranges`` (N,) split where neighbouring ranges jump by more than ``gap_m``,
    largest group first (ties in range order)."""
    order = np.argsort(ranges)
    breaks = np.flatnonzero(np.diff(ranges[order]) > gap_m) + 1
    return sorted(np.split(order, breaks), key=len, reverse=True)


def _main_depth_cluster(points: np.ndarray, ranges: np.ndarray, gap_m: float) -> np.ndarray:
    """The points (N, 3) of the largest group of ``ranges`` (N,) with no gap over ``gap_m``
    between neighbours: what the region shows, without the blurred rim pixels that landed on
    the room behind it. A body seen end-on has a continuous range and stays whole."""
    if len(points) < 2:
        return points
    return points[_range_groups(ranges, gap_m)[0]]


def _within(world: np.ndarray, cells: np.ndarray, points: np.ndarray, gap_m: float) -> np.ndarray:
    """(rows, cols) bool: the ``cells`` whose world point (``world`` (rows, cols, 3), NaN without
    depth) lies within ``gap_m`` of any of ``points`` (N, 3)."""
    from scipy.spatial import cKDTree

    out = np.zeros(cells.shape, bool)
    rr, cc = np.nonzero(cells & np.isfinite(world[..., 2]))
    if len(rr) and len(points):
        d, _ = cKDTree(points).query(world[rr, cc], distance_upper_bound=gap_m)
        out[rr[np.isfinite(d)], cc[np.isfinite(d)]] = True
    return out


def _dilate(mask: np.ndarray) -> np.ndarray:
    from scipy import ndimage

    return ndimage.binary_dilation(mask, structure=np.ones((3, 3), bool))


def thermal_regions(
    thermal_c: np.ndarray,
    depth: np.ndarray,
    intrinsics,
    pose: CameraPose,
    ambient_c: float,
    config: PerceptionConfig | None = None,
    occluded: np.ndarray | None = None,
) -> list[Observation]:
    """The thermal cue on one (registered, frame-averaged) view.

    ``thermal_c`` (H, W) °C on the colour pixels (NaN outside the thermal view), ``depth`` (H, W) m
    (0 = missing), ``pose`` the (estimated) colour camera pose, ``occluded`` (H, W) bool: pixels
    whose surface the thermal camera does not see (``RegisteredPair.occluded``), which are never
    part of a skin-temperature region. Returns one observation per warm or hot region with its
    verdict: ``person``, ``fire`` or ``reject`` (with the reason).
    """
    from scipy import ndimage

    cfg = config or PerceptionConfig()
    if thermal_c.shape != depth.shape:
        raise ValueError(
            f"thermal image {thermal_c.shape} and depth {depth.shape} must be registered (same size)"
        )
    s = cfg.grid_stride
    world, rows, cols, z = _grid_points(depth, intrinsics, pose, s)
    temp = thermal_c[np.ix_(rows, cols)].astype(np.float64)  # (r, c) °C, NaN outside
    valid_t = np.isfinite(temp)
    temp0 = np.where(valid_t, temp, -np.inf)
    near = np.isfinite(z) & (z <= cfg.max_depth_m)
    lo, hi = cfg.skin_range_c
    skin = (temp0 >= lo) & (temp0 <= hi)
    hidden = np.zeros(skin.shape, bool) if occluded is None else np.asarray(occluded, bool)[np.ix_(rows, cols)]
    # a near body's reading registered onto what lies behind it (the thermal camera, 3 cm off,
    # sees her there) is no skin of that far surface, nor its surroundings' temperature: seed
    # 355, a survivor's legs 0.4 m away threw a 2.25 m "body" onto the floor 2.5 m away, a false
    # report. Hot readings stay: a halo test asks only that a hot thing touch the region.
    skin &= ~hidden
    hot = temp0 > cfg.hot_min_c
    fire = temp0 > cfg.fire_min_c
    out: list[Observation] = []
    structure = np.ones((3, 3), bool)

    def region_geometry(mask):
        pts = world[mask & near]
        return pts

    contact = None  # floor-contact world points of every grid cell, computed on first need
    # the thermal view's edge on the grid: a region touching it may be cut off
    valid_inner = ndimage.binary_erosion(valid_t, structure=structure, border_value=0)
    view_edge = valid_t & ~valid_inner
    grid_row = np.arange(valid_t.shape[0])[:, None]
    first_valid_row = np.where(valid_t.any(axis=0), np.argmax(valid_t, axis=0), valid_t.shape[0])
    top_edge = valid_t & (grid_row <= first_valid_row[None, :] + 1)
    last_valid_row = valid_t.shape[0] - 1 - np.argmax(valid_t[::-1], axis=0)
    bottom_edge = valid_t & (grid_row >= last_valid_row[None, :] - 1)

    # Hot regions (pets, radiators, stoves, fires): one observation each, never a person.
    hot_labels, n_hot = ndimage.label(hot, structure=structure)
    camera_xyz = np.asarray(pose.position, float)
    cell_range = np.linalg.norm(world - camera_xyz, axis=-1)  # m, NaN without depth
    hot_parts = []  # (hot region, its hottest cells' range from the camera (inf: beyond the
    # depth's reach), a fire's flames' (x, y) or None)
    for k in range(1, n_hot + 1):
        region = hot_labels == k
        if region.sum() < 2:
            continue
        pts = region_geometry(region)
        peak = float(temp0[region].max())
        median_t = float(np.median(temp0[region]))
        rr, cc = np.nonzero(region)
        box = (float(cols[cc.min()] - s / 2), float(rows[rr.min()] - s / 2),
               float(cols[cc.max()] + s / 2), float(rows[rr.max()] + s / 2))  # fmt: skip
        placement = "depth"
        if len(pts) == 0 and not (region & bottom_edge).any():
            # dense smoke: a fire beyond the depth's reach is still seen, and must be known (its
            # heated surroundings read as skin): ranged where it meets the floor
            if contact is None:
                contact = _contact_grid(rows, cols, intrinsics, pose)
            placed = _floor_contact_points(region, contact, cfg)
            if placed is not None:
                pts, placement = placed, "floor_contact"
        if len(pts) == 0:
            continue
        centre = np.median(pts, axis=0)
        extent = _extent(pts)
        top = float(np.quantile(pts[:, 2], 0.95))
        height = float(np.median(pts[:, 2]))
        if peak > cfg.fire_min_c:
            # The flames are the cells near the peak, at any range the depth reaches: the optics'
            # blur lifts a nearer body or sofa beside them past 100 °C too, and a fire 6.3 m away
            # (beyond ``max_depth_m``) was placed at the survivor in front of it (seed 51).
            core = fire & region & (temp0 >= cfg.fire_core_fraction * peak)
            core_pts = world[core & np.isfinite(z)]
            hot_parts.append((region, float(np.median(np.linalg.norm(core_pts - camera_xyz, axis=1)))
                              if len(core_pts) else np.inf,
                              np.median(core_pts[:, :2], axis=0) if len(core_pts) else None))  # fmt: skip
            if len(core_pts) and placement == "depth":
                centre = np.median(core_pts, axis=0)
                height = float(np.median(core_pts[:, 2]))
            if peak < cfg.hob_max_c and height > cfg.hob_min_height_m and placement == "depth":
                verdict, kind = "reject", "appliance"
                reason = (f"hot surface {peak:.0f} °C high and flat ({height:.2f} m above the floor):"
                          " a stove's hob, not a fire")  # fmt: skip
            else:
                verdict, kind = "fire", "fire"
                reason = f"fire: peak {peak:.0f} °C (> {cfg.fire_min_c:.0f} °C)"
        else:
            # its hottest cells place it: a 78 °C wall 3.7 m behind a survivor, seen between her
            # legs and blurred onto them, is not her rim (seed 42)
            core = region & (temp0 >= (cfg.hot_min_c + peak) / 2) & np.isfinite(z)
            if core.any():
                core_range = np.linalg.norm(world[core] - camera_xyz, axis=1)
                hot_parts.append((region, float(np.median(core_range)), None))
            if extent < cfg.person_min_extent_m and median_t < 45.0:
                verdict, kind = "reject", "pet"
                reason = (f"warm shape with no human form: {median_t:.1f} °C (above skin), "
                          f"only {extent:.2f} m across, {top:.2f} m tall: an animal")  # fmt: skip
            else:
                verdict, kind = "reject", "radiator"
                reason = (f"too hot for a person: {median_t:.0f} °C (peak {peak:.0f} °C), "
                          f"{extent:.2f} m across: a radiator, stove or heated surface")  # fmt: skip
        if placement != "depth":
            reason += " (no depth: ranged by floor contact)"
        out.append(Observation(
            cue="hot", verdict=verdict, reason=reason, position=centre,
            points=_subsample(pts, cfg.kept_points), box=box, temperature_c=median_t, peak_c=peak,
            extent_m=extent, top_m=top, kind=kind, placement=placement,
        ))  # fmt: skip

    # Skin-temperature regions: people, or the rims of hot things, or warm floor and walls.
    # A closing first, so a body whose limbs' blurred gaps dip below the band stays one region.
    closed = ndimage.binary_closing(skin, structure=structure) | skin
    labels, n = ndimage.label(closed, structure=structure)
    pieces = []  # (region mask, its points, their °C, placement, encloses hot cells, the points' cells)
    for k in range(1, n + 1):
        region = (labels == k) & skin
        cells = int(region.sum())
        if cells < cfg.min_region_cells:
            continue
        placement = "depth"
        pts = region_geometry(region)
        pts_c = temp0[region & near]  # each point's reading, °C
        measured = region & near  # the cells whose depth points are ``pts``
        others = []
        if len(pts) >= cfg.contact_min_depth_fraction * cells:
            # the largest range group measures the region; the others, when solid (not a
            # blurred rim on the wall behind), are things of their own that touch it in the
            # image: a survivor slumped on furniture 1.7 m behind a warm cabinet (seed 33) was
            # lost inside the cabinet's region, and rejected with it
            rr, cc = np.nonzero(region & near)  # the order of ``pts``
            groups = _range_groups(z[rr, cc], cfg.region_depth_gap_m) if len(pts) >= 2 else []
            if groups:
                pts, pts_c = pts[groups[0]], pts_c[groups[0]]
                measured = np.zeros(region.shape, bool)
                measured[rr[groups[0]], cc[groups[0]]] = True
            for group in groups[1:]:
                other = np.zeros(region.shape, bool)
                other[rr[group], cc[group]] = True
                opened = ndimage.binary_opening(other, structure=structure)
                if int(opened.sum()) < cfg.min_region_cells:
                    continue
                other_pts = world[other]
                enclosed = ndimage.binary_fill_holes(other) & hot & ~other
                enclosed &= _within(world, enclosed, other_pts, cfg.halo_depth_gap_m)
                others.append((other, other_pts, temp0[other], "depth", enclosed, other))
        if len(pts) < cfg.contact_min_depth_fraction * cells:
            # Dense smoke: no depth on most of the region. Range it where it meets the floor,
            # which must be in view: a region cut by the bottom of the view has its lowest
            # pixels on the body, whose rays meet the floor far behind it.
            if (region & bottom_edge).any():
                continue
            if contact is None:
                contact = _contact_grid(rows, cols, intrinsics, pose)
            placed = _floor_contact_points(region, contact, cfg)
            if placed is None:
                continue
            pts, pts_c, placement = placed, None, "floor_contact"
        if len(pts) < cfg.min_region_cells // 2:
            continue
        enclosed = ndimage.binary_fill_holes(closed & (labels == k)) & hot
        pieces += [(region, pts, pts_c, placement, enclosed, measured), *others]
    for region, pts, pts_c, placement, enclosed, measured in pieces:
        rr, cc = np.nonzero(region)
        box = (float(cols[cc.min()] - s / 2), float(rows[rr.min()] - s / 2),
               float(cols[cc.max()] + s / 2), float(rows[rr.max()] + s / 2))  # fmt: skip
        border = _dilate(region) & ~region
        hot_rim = border & hot
        behind = np.zeros(region.shape, bool)  # the blur of hot things farther than the region
        in_front = np.zeros(region.shape, bool)  # skin-warm things nearer than the region
        if placement == "depth":
            # A hot thing (flames, a heated wall) whose hottest cells stand farther than this
            # region lifts the region's edge past 38 °C through the optics' blur; the region is
            # in front of it, not its rim (seeds 51 and 53: survivors 2 m in front of flames,
            # rejected as their halo).
            # behind the whole region: a region reaching back to a radiator is its rim (seed 42)
            nearest, region_range = (float(q) for q in np.quantile(
                np.linalg.norm(pts - camera_xyz, axis=1), [0.1, 0.9]))  # fmt: skip
            # skin-warm things nearer than the region hide part of it: they are not its
            # surroundings (seed 313, not tuned on: the chest of a survivor on her back, 2.0 m
            # away, read +0.4 °C over her legs 1.2 m away, one region with it in the image, and
            # was rejected). A heated wall behind a body is its surroundings, and stays.
            in_front = skin & (cell_range < nearest - cfg.region_depth_gap_m)
            for part, core_range, _ in hot_parts:
                if core_range > region_range + cfg.fire_behind_m and _only_blur_here(
                        part, cell_range, region_range + cfg.fire_behind_m, structure):  # fmt: skip
                    hot_rim &= ~part
                    enclosed = enclosed & ~part
                    # nor is the blur's skin-warm tail her surroundings (seed 53: +0.2 °C over
                    # a border half of which was the flames' blur)
                    behind |= ndimage.binary_dilation(part, structure=structure, iterations=2)
            hot_rim &= _within(world, hot_rim, pts, cfg.halo_depth_gap_m)
            # Hot floor is heated by a fire, not a hot thing's body: a survivor 2 m from flames
            # lies on floor that reads 40 °C on the fire's side (seed 51). A pet's or a
            # radiator's hot cells stand above the floor.
            hot_rim &= ~(world[..., 2] < cfg.floor_height_m)
        encloses_hot = bool(enclosed.sum() >= 2)
        hot_border = float(hot_rim.sum()) / max(1, int((border & valid_t).sum()))
        median_t = float(np.median(temp0[region]))
        cool_border = border & valid_t & ~hot & ~behind & ~in_front & ~hidden
        contrast = (median_t - float(np.median(temp0[cool_border]))) if cool_border.any() else np.nan
        peak = float(temp0[region].max())
        centre = np.median(pts, axis=0)
        extent = _extent(pts)
        top = float(np.quantile(pts[:, 2], 0.95))
        flat = float(np.mean(pts[:, 2] < cfg.floor_height_m)) if placement == "depth" else 0.0
        hot_cells = int(hot_rim.sum())
        head_cells = 0
        if hot_border > cfg.halo_fraction or encloses_hot or hot_cells >= cfg.halo_min_cells:
            verdict, kind = "reject", "halo"
            reason = (f"rim of a hot object: {hot_border:.0%} of its border is above "
                      f"{cfg.hot_min_c:.0f} °C ({hot_cells} cells)"
                      + (", and it surrounds hotter cells" if encloses_hot else ""))  # fmt: skip
        elif contrast < cfg.person_min_contrast_c and not _keeps_own_temperature(
                pts, pts_c, [xy for _, _, xy in hot_parts if xy is not None], cfg):  # fmt: skip
            verdict, kind = "reject", "warm_surface"
            reason = (f"no warmer than its surroundings ({contrast:+.1f} °C over its border): a "
                      "heated surface or the cooler rim of something warmer, not a body")  # fmt: skip
        elif flat > cfg.floor_flat_fraction:
            verdict, kind = "reject", "warm_floor"
            reason = f"warm floor: {flat:.0%} of it lies on the floor (heated by a fire)"
        elif top > cfg.person_max_top_m or extent > cfg.person_max_extent_m:
            verdict, kind = "reject", "warm_wall"
            reason = f"warm surface {extent:.1f} m across reaching {top:.1f} m: a heated wall"
        elif top < cfg.person_min_top_m:
            verdict, kind = "reject", "warm_floor"
            reason = f"warm patch only {top:.2f} m above the floor: no human form"
        elif (median_t > cfg.animal_body_median_c and float(
                np.quantile(temp0[region], cfg.face_animal_quantile)) > cfg.face_max_c):
            verdict, kind = "reject", "pet"
            reason = (f"warm shape above human skin temperature: {median_t:.1f} °C, its warmest "
                      f"{1 - cfg.face_animal_quantile:.0%} above {cfg.face_max_c:.0f} °C "
                      f"(skin reads ≤ 34 °C), {extent:.2f} m across: an animal")  # fmt: skip
        elif extent < cfg.partial_min_extent_m:
            verdict, kind = "reject", "small_warm"
            reason = (f"warm shape with no human form: {extent:.2f} m across "
                      f"(a person spans ≥ {cfg.person_min_extent_m:.1f} m)")  # fmt: skip
        else:
            lying = top <= cfg.lying_max_top_m and extent >= cfg.lying_min_extent_m
            # the head is sought among the cells that measured the region: a hot thing's blur
            # lifts the region's cells at its own, farther range (seed 1: a radiator 1.9 m away,
            # beyond a survivor's legs, placed her on the radiator)
            head, head_cells = (_head_position(region, temp0, world, measured, median_t, cfg,
                                               pts if lying else None)
                                if placement == "depth" else (None, 0))  # fmt: skip
            centre = centre if head is None else head
            where = "" if placement == "depth" else " (no depth: ranged by floor contact)"
            if contrast < cfg.person_min_contrast_c:
                where += ("; no warmer than its surroundings, but a fire in view heats those and"
                          " its reading does not fall off away from the fire")  # fmt: skip
            if extent < cfg.person_min_extent_m:
                verdict, kind = "person", "partial"
                reason = (f"part of a person? skin-temperature region {extent:.2f} m across "
                          f"(< {cfg.person_min_extent_m:.1f} m: hidden or cut off), {median_t:.1f} °C, "
                          f"top {top:.2f} m{where}: worth a second look")  # fmt: skip
            else:
                verdict, kind = "person", "person"
                reason = (f"person-sized region at skin temperature: {median_t:.1f} °C, "
                          f"{extent:.2f} m across, top {top:.2f} m above the floor{where}; "
                          f"{contrast:+.1f} °C over its border")  # fmt: skip
        out.append(Observation(
            cue="thermal", verdict=verdict, reason=reason, position=centre,
            points=_subsample(pts, cfg.kept_points), box=box, temperature_c=median_t, peak_c=peak,
            extent_m=extent, top_m=top, kind=kind, placement=placement, contrast_c=float(contrast),
            cut_off=bool((region & view_edge).any()), cut_top=bool((region & top_edge).any()),
            head_cells=head_cells,
            point_temperatures_c=None if pts_c is None else _subsample(pts_c, cfg.kept_points),
        ))  # fmt: skip
    del ambient_c  # the skin band is absolute; ambient is used by the face check
    return out


def fire_gradient_c_per_m(points: np.ndarray, temperatures_c: np.ndarray, heat_xy, cfg) -> float | None:
    """°C per metre of ``points``' (N, 3) readings against their distance to the nearest of
    ``heat_xy`` (M, 2): the Theil-Sen slope over the points off the floor. A surface heated
    by a fire reads warmer the nearer it is (``FireConfig``'s exponential fall-off,
    ≈ −(T − T_amb) / 0.6 m: −12 °C/m at 29 °C); a body keeps its own temperature. None when the
    points span under ``gradient_min_span_m`` of distance, or are too few."""
    heat_xy = np.asarray(heat_xy, float).reshape(-1, 2)
    if temperatures_c is None or not len(heat_xy):
        return None
    keep = (points[:, 2] >= cfg.floor_height_m) & np.isfinite(temperatures_c)
    if keep.sum() < cfg.min_region_cells:
        return None
    pts, temps = _subsample(points[keep], 300), _subsample(temperatures_c[keep], 300)
    distance = np.min(np.linalg.norm(pts[:, None, :2] - heat_xy[None], axis=2), axis=1)
    lo, hi = np.quantile(distance, [0.1, 0.9])
    if hi - lo < cfg.gradient_min_span_m:
        return None
    # Theil-Sen, not least squares: a few points of a track 2 m off the rest (another view's
    # region) set a least-squares slope on their own (seed 8: −4.5 °C/m for a sofa that falls
    # 14 °C/m over its own points)
    i, j = np.triu_indices(len(distance), k=1)
    run = distance[j] - distance[i]
    apart = np.abs(run) > 1e-3
    return float(np.median((temps[j] - temps[i])[apart] / run[apart]))


BLUR_REACH_CELLS = 3
"""Grid cells (thermal pixels) the optics' blur can push a hot thing's heat past a threshold:
``firebot.mission.robot.HEAT_BLUR_HALO_PX``, on the thermal cue's grid."""


def _only_blur_here(part: np.ndarray, cell_range: np.ndarray, far_m: float, structure) -> bool:
    """True when every cell of the hot region ``part`` nearer than ``far_m`` lies within the
    optics' blur reach (``BLUR_REACH_CELLS``) of its cells beyond it: the heat a far thing's blur
    spread onto nearer things. A pet in front of a far fire joins the fire's region in the
    image, but its hot body reaches beyond the blur: a hot thing of its own (seed 42)."""
    from scipy import ndimage

    far = part & ~(cell_range <= far_m)  # NaN (no depth) counts as far
    reach = ndimage.binary_dilation(far, structure=structure, iterations=BLUR_REACH_CELLS)
    return int((part & ~far & ~reach).sum()) < 2


def _keeps_own_temperature(points, temperatures_c, fires_xy, cfg) -> bool:
    """A region within ``fire_heated_radius_m`` of a fire in the same view whose reading does
    not fall off away from it: a body among the fire's heated surroundings, which read as warm as
    it (seed 53: a survivor sitting against a wall 2 m from flames, +1.0 °C over her border)."""
    near = [xy for xy in fires_xy
            if np.linalg.norm(np.median(points[:, :2], axis=0) - xy) <= cfg.fire_heated_radius_m]  # fmt: skip
    slope = fire_gradient_c_per_m(points, temperatures_c, near, cfg) if near else None
    return slope is not None and slope > -cfg.heated_min_gradient_c_per_m


def _contact_grid(rows, cols, intrinsics, pose: CameraPose):
    """Per grid cell: the camera-frame ray (z = 1) and its world direction and origin."""
    x = (cols[None, :] + 0.5 - intrinsics.cx) / intrinsics.fx
    y = (rows[:, None] + 0.5 - intrinsics.cy) / intrinsics.fy
    ray = np.stack(np.broadcast_arrays(x, y, np.ones_like(x * y)), axis=-1)  # (r, c, 3)
    direction = ray @ np.asarray(pose.rotation).T  # world direction per unit camera z
    return ray, direction, np.asarray(pose.position, float)


def _floor_contact_points(region: np.ndarray, contact, cfg: PerceptionConfig) -> np.ndarray | None:
    """World points of a region without depth, as a billboard at the range where it meets the floor.

    The lowest cell of each of the region's columns is where the body touches the floor (or
    furniture hides it: then the range is too long, on the safe side of a second look). Its ray
    meets the plane ``contact_height_m`` at camera depth t = (h − z₀) / d_z; the median t over the
    columns is the region's depth, and every cell is placed at it. None if the rays miss the floor.
    """
    ray, direction, origin = contact
    rr, cc = np.nonzero(region)
    lowest = np.full(region.shape[1], -1)
    np.maximum.at(lowest, cc, rr)
    used = np.nonzero(lowest >= 0)[0]
    dz = direction[lowest[used], used, 2]
    down = dz < -1e-3  # rays at or above the horizon never meet the floor
    if down.sum() < max(2, len(used) // 2):
        return None
    t = (cfg.contact_height_m - origin[2]) / dz[down]
    depth = float(np.median(t))
    if not 0 < depth <= cfg.contact_max_range_m:
        return None
    return direction[rr, cc] * depth + origin  # (K, 3)


def _head_position(region, temp, world, near, median_t, cfg,
                   body_points: np.ndarray | None = None) -> tuple[np.ndarray | None, int]:
    """The median world point of the region's largest bare-skin blob (the head) and the blob's
    size in grid cells; (None, 0) when there is none. With ``body_points`` (N, 3) of a lying body,
    the largest blob within ``head_end_fraction`` of either end of the body's main horizontal
    axis wins; only when none lies there does the largest blob anywhere."""
    from scipy import ndimage

    warm = region & near & (temp >= median_t + cfg.head_contrast_c)
    if warm.sum() < 2:
        return None, 0
    labels, n = ndimage.label(warm, structure=np.ones((3, 3), bool))
    sizes = np.bincount(labels.ravel())[1:]
    order = np.argsort(-sizes, kind="stable")
    chosen = int(order[0])
    if body_points is not None and cfg.head_end_fraction is not None and n > 1 and len(body_points) >= 2:
        index = np.arange(1, n + 1)
        centres = np.stack([ndimage.median(world[..., 0], labels, index),
                            ndimage.median(world[..., 1], labels, index)], axis=1)  # fmt: skip
        along, (lo, hi) = _along_main_axis(body_points, centres)
        end = cfg.head_end_fraction * (hi - lo)
        at_end = (along <= lo + end) | (along >= hi - end)
        if at_end.any():
            chosen = int(order[np.argmax(at_end[order])])
    blob = labels == chosen + 1
    return np.median(world[blob], axis=0), int(sizes[chosen])


def _along_main_axis(points: np.ndarray, queries: np.ndarray) -> tuple[np.ndarray, tuple[float, float]]:
    """``queries`` (M, 2) projected on the main horizontal axis of ``points`` (N, 3), and the
    points' 5-95 % span along that axis."""
    mean = points[:, :2].mean(axis=0)
    xy = points[:, :2] - mean
    _, vectors = np.linalg.eigh(xy.T @ xy / len(xy))
    along = xy @ vectors[:, -1]
    return (queries - mean) @ vectors[:, -1], (float(np.quantile(along, 0.05)), float(np.quantile(along, 0.95)))


def _extent(points: np.ndarray) -> float:
    """Robust largest span of a point set: the 5–95 % range along its main horizontal axis or
    along z, whichever is larger, m."""
    if len(points) < 2:
        return 0.0
    _, (lo, hi) = _along_main_axis(points, np.zeros((0, 2)))
    span_xy = hi - lo
    span_z = float(np.quantile(points[:, 2], 0.95) - np.quantile(points[:, 2], 0.05))
    return max(span_xy, span_z)


def face_observations(
    detections,
    thermal_c: np.ndarray | None,
    depth: np.ndarray,
    intrinsics,
    pose: CameraPose,
    ambient_c: float,
    config: PerceptionConfig | None = None,
) -> list[Observation]:
    """Localise each CNN face box (median depth inside it) and read its registered thermal.

    With ``thermal_c`` None (the visible-only or thermal-only variants) every box is ``person``
    evidence on the CNN's word alone.
    """
    cfg = config or PerceptionConfig()
    out: list[Observation] = []
    rows, cols = depth.shape
    lo, hi = cfg.skin_range_c
    for d in detections:
        if d.score < cfg.min_face_score:
            continue
        x0, y0, x1, y1 = (float(v) for v in d.box)
        c0, r0 = max(0, int(x0)), max(0, int(y0))
        c1, r1 = min(cols, int(math.ceil(x1))), min(rows, int(math.ceil(y1)))
        if c1 <= c0 or r1 <= r0:
            continue
        dep = depth[r0:r1, c0:c1]
        warm_t, animal_t, peak = float("nan"), float("nan"), float("nan")
        use = dep > 0
        if thermal_c is not None:
            tc = thermal_c[r0:r1, c0:c1]
            finite = np.isfinite(tc)
            if finite.any():
                warm_t = float(np.quantile(tc[finite], 0.75))
                animal_t = float(np.quantile(tc[finite], cfg.face_animal_quantile))
                peak = float(tc[finite].max())
                skin_any = finite & (tc >= lo) & (tc <= hi)
                skin_px = skin_any & (dep > 0)
                if skin_px.sum() >= 4:
                    use = skin_px  # the face's own pixels, not the wall behind it
                elif skin_any.sum() >= max(4, cfg.face_skin_fraction * finite.sum()):
                    # the face's skin has no depth (dense smoke hides it past 1.2 m): what depth
                    # the box holds is something nearer, not the face
                    use = np.zeros_like(use)
        placement = "depth"
        if use.sum() >= 4:
            rr, cc = np.nonzero(use)
            rr, cc = rr + r0, cc + c0
            zz = dep[use].astype(np.float64)
        elif thermal_c is not None and x1 - x0 >= 1:
            # ranged by its size, coarsely (a face's width varies ±15 %): a second look from
            # near, where depth works, places it
            rr, cc = np.array([0.5 * (y0 + y1) - 0.5]), np.array([0.5 * (x0 + x1) - 0.5])
            zz = np.array([intrinsics.fx * cfg.face_width_m / (x1 - x0)])
            placement = "face_size"
        else:
            continue
        z = float(np.median(zz))
        if not 0 < z <= cfg.max_depth_m:
            continue
        camera = np.stack([(cc + 0.5 - intrinsics.cx) / intrinsics.fx * zz,
                           (rr + 0.5 - intrinsics.cy) / intrinsics.fy * zz, zz], axis=1)  # fmt: skip
        pts = camera @ np.asarray(pose.rotation).T + np.asarray(pose.position)
        centre = np.median(pts, axis=0)
        if thermal_c is None:
            verdict, kind, reason = "person", "face", f"face (CNN {d.score:.2f}), no thermal check"
        elif not np.isfinite(warm_t):
            continue  # outside the thermal camera's view: no evidence either way
        elif peak > cfg.hot_min_c + 2.0:
            verdict, kind = "reject", "hot_face"
            reason = f"face-like pattern on a hot surface ({peak:.0f} °C): not skin"
        elif animal_t > cfg.face_max_c:
            verdict, kind = "reject", "animal_face"
            reason = (f"face-like pattern too warm for human skin ({animal_t:.1f} °C > {cfg.face_max_c:.1f} °C, "
                      f"CNN {d.score:.2f}): an animal (38–39 °C)")  # fmt: skip
        elif warm_t >= cfg.face_skin_min_c and centre[2] > 0.05:
            width_m = (x1 - x0) * z / intrinsics.fx
            if placement == "depth" and width_m < cfg.face_min_width_m:
                # a person's bare skin all the same: it confirms, but does not place the head
                verdict, kind = "person", "hand"
                reason = (f"a hand, not a face: {width_m:.2f} m across at {z:.1f} m (CNN "
                          f"{d.score:.2f}), at skin temperature {warm_t:.1f} °C")  # fmt: skip
            else:
                verdict, kind = "person", "face"
                reason = f"face (CNN {d.score:.2f}) at skin temperature {warm_t:.1f} °C" + (
                    "" if placement == "depth" else f" (no depth: ranged by its size, {z:.1f} m)")
        elif warm_t < ambient_c + cfg.room_margin_c:
            verdict, kind = "reject", "poster"
            reason = (f"face at room temperature ({warm_t:.1f} °C, CNN {d.score:.2f}): "
                      "a poster, photo or mannequin")  # fmt: skip
        elif warm_t >= cfg.face_skin_min_c:
            # skin-warm, but at the floor: a head lies higher, so this is a pattern on something
            # warm lying there (a sleeve, a heated floor), not a face
            verdict, kind = "reject", "floor_face"
            reason = (f"face-like pattern at floor level ({centre[2]:.2f} m up, {warm_t:.1f} °C): "
                      "not a head")  # fmt: skip
        else:
            verdict, kind = "reject", "cool_face"
            # as many decimals as it takes to show the gap, not "30.50 °C < 30.50 °C" (seed 323)
            digits = next((d for d in (1, 2, 3) if round(warm_t, d) < round(cfg.face_skin_min_c, d)), 3)
            reason = f"face too cool for skin ({warm_t:.{digits}f} °C < {cfg.face_skin_min_c:.{digits}f} °C)"
        out.append(Observation(
            cue="face", verdict=verdict, reason=reason, position=centre,
            points=_subsample(pts, cfg.kept_points // 4), box=(x0, y0, x1, y1),
            temperature_c=warm_t, peak_c=peak, score=float(d.score), kind=kind,
            extent_m=_extent(pts), top_m=float(centre[2]), placement=placement,
        ))  # fmt: skip
    return out


# ---------------------------------------------------------------------------- one look
@dataclass
class View:
    """What one still look (n frame sets at one head direction) gave."""

    viewpoint: int
    pan: float
    fused: np.ndarray
    """(H, W) float32 [0, 1], the last stream-fused frame (what the CNN read)."""
    rgb: np.ndarray
    thermal_display: np.ndarray
    """(H, W) uint8 registered AGC thermal."""
    thermal_c: np.ndarray
    """(H, W) float32 registered °C averaged over the frames, NaN outside."""
    observations: list[Observation]
    detections: dict[str, list] = field(default_factory=dict)
    """CNN boxes per input (``fused``, and with variants on: ``visible``, ``thermal``)."""
    timing: dict[str, float] = field(default_factory=dict)


class Perception:
    """The detector, the stream filter and the cues, for one mission.

    ``variants=True`` also runs the CNN on the visible and on the thermal image alone, and the
    paired late-fusion pipeline (``firebot.detection.paired``) on the registered pair (for
    ``benchmarks/bench_mission.py``; four times the detection cost). The mission's own decisions
    never read them.

    ``thermal_cue=False`` is the paper's method alone: people are found only as CNN faces on the
    fused frame, checked against their registered skin temperature. The thermal image is still
    read for fires (the robot must keep away from them and report them), but a skin-temperature
    region is never evidence of a person and never asks for a second look.
    """

    def __init__(self, detector=None, config: PerceptionConfig | None = None, variants: bool = False,
                 thermal_cue: bool = True):  # fmt: skip
        if detector is None:
            from firebot.detection.detector import Detector

            detector = Detector.load()
        self.detector = detector
        self.config = config or PerceptionConfig()
        self.variants = variants
        self.thermal_cue = thermal_cue
        self._paired = None  # the late-fusion detector, built on first use (variants only)

    def look(
        self,
        frames,
        true_pose=None,
        estimated_pose=None,
        ambient_c: float | None = None,
        viewpoint: int = -1,
        pan: float = 0.0,
        camera_pose: CameraPose | None = None,
    ) -> View:
        """Fuse ``frames`` (FrameSets of one still head direction), detect, read the thermal cue.

        The believed colour-camera pose is ``camera_pose`` when given (``Robot.camera_poses_estimated``),
        else :func:`estimated_camera_pose` of the last frame's pose with ``true_pose`` and
        ``estimated_pose``. ``ambient_c`` None: the room temperature is read off the image (the
        median registered °C; walls and floor fill most of a view).
        """
        import time

        from firebot.fusion.kalman import KalmanFusionStream
        from firebot.sim.cameras import register_frame

        if not frames:
            raise ValueError("look() needs at least one frame set")
        cfg = self.config
        timing = {"fusion": 0.0, "detection": 0.0}
        start = time.perf_counter()
        stream = KalmanFusionStream()
        temps, fused = [], None
        pair = None
        occluded = None  # pixels hidden from the thermal camera in any frame
        for frame in frames:
            pair = register_frame(frame)
            fused = stream.update(pair.rgb, pair.thermal_display)
            temps.append(pair.thermal_c)
            if pair.occluded is not None:
                occluded = pair.occluded if occluded is None else occluded | pair.occluded
        last = frames[-1]
        with np.errstate(invalid="ignore"):
            thermal_c = np.mean(np.stack(temps), axis=0).astype(np.float32)  # NaN stays NaN
        depth = _median_depth([f.depth for f in frames])
        if camera_pose is not None:
            pose = camera_pose
        elif true_pose is not None and estimated_pose is not None:
            pose = estimated_camera_pose(last.rgbd_pose, true_pose, estimated_pose)
        else:
            raise ValueError("give camera_pose, or both true_pose and estimated_pose")
        if ambient_c is None:
            finite = thermal_c[np.isfinite(thermal_c)]
            ambient_c = float(np.median(finite)) if finite.size else 22.0
        timing["fusion"] = time.perf_counter() - start

        start = time.perf_counter()
        options = {"min_face": cfg.detect_min_face_px, "max_face": cfg.detect_max_face_px}
        detections = {"fused": self.detector.detect_frame(fused, **options)}
        if self.variants:
            detections["visible"] = self.detector.detect(visible=pair.rgb, **options)
            detections["thermal"] = self.detector.detect(thermal=pair.thermal_display, **options)
            if self._paired is None:
                from firebot.detection.paired import PairedDetector

                self._paired = PairedDetector(self.detector)
            detections["paired"] = self._paired.detect(
                visible=pair.rgb, thermal=pair.thermal_display, min_face=cfg.detect_min_face_px
            )
            paired_obs = face_observations(
                detections["paired"], thermal_c, depth, last.rgbd_intrinsics, pose, ambient_c, cfg
            )
            detections["paired_people"] = [o.position.tolist() for o in paired_obs
                                           if o.verdict == "person"]  # fmt: skip
        observations = face_observations(
            detections["fused"], thermal_c, depth, last.rgbd_intrinsics, pose, ambient_c, cfg
        )
        timing["detection"] = time.perf_counter() - start
        start = time.perf_counter()
        regions = thermal_regions(thermal_c, depth, last.rgbd_intrinsics, pose, ambient_c, cfg,
                                  occluded=occluded)  # fmt: skip
        if not self.thermal_cue:
            regions = [ob for ob in regions if ob.verdict == "fire"]
        observations += regions
        timing["fusion"] += time.perf_counter() - start
        camera_xy = (float(pose.position[0]), float(pose.position[1]))
        for ob in observations:
            ob.viewpoint, ob.pan, ob.camera_xy = viewpoint, pan, camera_xy
        return View(viewpoint, pan, fused, pair.rgb, pair.thermal_display, thermal_c,
                    observations, detections, timing)  # fmt: skip

    def variant_observations(self, view: View, depth, intrinsics, pose, ambient_c) -> dict:
        """Face observations of the single-camera variants (no thermal check)."""
        out = {}
        for name in ("visible", "thermal"):
            out[name] = face_observations(
                view.detections.get(name, []), None, depth, intrinsics, pose, ambient_c, self.config
            )
        return out


def _median_depth(depths) -> np.ndarray:
    """Per-pixel median of the measured depths over the frames (0 where none measured)."""
    if len(depths) == 1:
        return depths[0]
    stack = np.stack(depths).astype(np.float32)
    stack[stack <= 0] = np.nan
    with np.errstate(all="ignore"):
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            median = np.nanmedian(stack, axis=0)
    return np.nan_to_num(median, nan=0.0).astype(np.float32)


# ---------------------------------------------------------------------------- tracking
@dataclass
class Track:
    """One thing in the world, seen one or more times."""

    id: int
    verdict: str
    """``person``, ``fire`` or ``reject``."""
    kind: str
    observations: list[Observation] = field(default_factory=list)
    confirmed: bool = False
    reported_reject: bool = False

    @property
    def points(self) -> np.ndarray:
        return np.concatenate([o.points for o in self.observations])

    relooks: int = 0
    """Second looks spent on this track."""
    merged_ids: list[int] = field(default_factory=list)
    """Ids of the tracks folded into this one (the same person seen as two things at first)."""

    def record(self) -> dict:
        """The track and every observation of it, as JSON-ready data (tracks.json)."""
        return {"id": self.id, "verdict": self.verdict, "kind": self.kind,
                "confirmed": self.confirmed, "merged_ids": list(self.merged_ids),
                "position": np.round(self.position, 3).tolist(),
                "observations": [o.record() for o in self.observations]}  # fmt: skip

    @classmethod
    def from_record(cls, data: dict) -> Track:
        """The track back from its :meth:`record` (tracks.json): enough to place it again."""
        return cls(data["id"], data["verdict"], data["kind"], confirmed=data["confirmed"],
                   observations=[Observation.from_record(o) for o in data["observations"]])  # fmt: skip

    @property
    def position(self) -> np.ndarray:
        """Survivors: the median of the best placed evidence, the head. Best first: faces at skin
        temperature with the head blobs of whole-body views (person regions ``whole_body_m``
        across or more, not cut by the view's edge; a view's other region of the same body
        with a larger skin blob stands in for it, :meth:`_view_head`); failing both, faces
        ranged by their size above a body part the depth placed (:meth:`ranged_faces_on_body`,
        near the placed hands if any); failing those, every depth-placed sighting (partial
        regions, hands and cut-off bodies too; uncut ones first, partial regions not among
        them, and none while a cut-off body stands higher than them all), of which the evidence within ``head_band_m``
        of the highest, and of that the bare-skin sightings if any: with only parts of the
        body placed by depth, whole bodies ranged by floor contact from two directions or more
        (dense smoke); with none uncut, the region with the largest skin blob; else the nearest
        views first (within ``near_m`` of the nearest range), then floor-contact ones. Of the
        chosen, the evidence within ``head_band_m`` of the highest. Fires and rejects: the median
        of their observations."""
        if self.verdict != "person":
            return np.median(np.stack([o.position for o in self.observations]), axis=0)
        person = [o for o in self.observations if o.verdict == "person"]
        good = [o for o in person if o.placement == "depth" and o.kind in ("person", "face")]
        # a region wider than a person holds something warm beside the body: its head blob
        # may be that thing's, so it places the survivor only when nothing person-sized did
        good = [o for o in good if o.extent_m <= self.placing_max_extent_m] or good
        faces = [o for o in good if o.kind == "face"]
        # a view of under 0.9 m of a body is often its legs or an arm, whose largest skin blob is
        # a hand (measured on seeds 0-29, 102 views: 59 % of head blobs within 0.5 m under
        # 0.9 m across, 96-100 % at 0.9 m and more; the range, 1.4-3 m, made no difference)
        whole = [o for o in good if o.kind == "person" and o.extent_m >= self.whole_body_m]
        chosen = [self._view_head(o) for o in [*faces, *[o for o in whole if not o.cut_off]]]
        if chosen and all(o.cue == "thermal" and o.head_cells == 0 for o in chosen):
            # the body seen whole only from afar, no bare skin in it: its median is the middle
            # of the body, not the head. Nearer views cut by the view's edge that show skin
            # place the head (seed 149: face down, seen whole from 5 m and placed 0.69 m off,
            # her head's skin in four cut-off views from 1.3-1.5 m)
            skin = [o for o in good if o.cue == "thermal" and o.kind == "person" and o.head_cells > 0]
            if skin:
                chosen = skin
        if not chosen:
            # a face above a body part the depth placed is the head, where the parts (legs
            # below furniture, a shoulder, a hand) lie 0.4-0.7 m off (dense smoke: seeds 0, 1,
            # 4, 8, 9; 243, 244 not tuned on). Where the depth placed bare skin (hands), a ranged
            # face far from all of it is not that body's head (a face box at floor height
            # 0.84 m from the hands, 0.88 m from her head)
            skin = [o.position[:2] for o in person if o.cue == "face" and o.placement == "depth"]
            ranged = [o for o in self.ranged_faces_on_body() if not skin or min(
                np.hypot(*(o.position[:2] - xy)) for xy in skin) <= self.ranged_face_body_m]  # fmt: skip
            if ranged:
                return np.median(np.stack([o.position for o in ranged]), axis=0)
            # no face, no whole body in full view: every depth-placed sighting, hands and bodies
            # cut by the view's edge too (a head seen in part reads as a hand; a cut body's
            # largest skin blob may be a hand, its head out of view: seed 32, a sitting
            # survivor placed 0.55 m off by such a view, her head seen as a "hand" 0.77 m up),
            # the highest first, then the nearest views of it: a near view of the legs must not
            # outvote a farther one of the head (seed 25: 0.92 m off). Uncut sightings come
            # first, skin blobs and person-sized regions, not partial ones: a partial region in
            # full view is a piece of the body, often its legs below furniture (seed 0: a
            # slumped survivor placed 0.73 m off on four such views of her legs, the one view
            # high on her body cut by the view's edge)
            placed = [o for o in person if o.placement == "depth"]
            uncut = [o for o in placed if not o.cut_off and o.kind != "partial"]
            if uncut and any(o.cut_off and o.kind == "person" and o.position[2]
                             > max(u.position[2] for u in uncut) + self.head_band_m
                             for o in placed):  # fmt: skip
                # a body cut by the view's edge higher than all in full view: what is in full
                # view is her lap or the floor beside her (dense seed 4: a sitting survivor's
                # hand on her lap, 0.26 m up, placed her 0.54 m off; her cut body at 0.76 m)
                uncut = []
            if not uncut and not any(o.kind == "person" for o in placed):
                # dense smoke: only parts of the body came within the depth's reach. Whole
                # bodies ranged where they meet the floor from two directions or more place
                # it (seed 9: four such views within 0.2 m of a sitting survivor, who was
                # reported 1 m off by a 0.38 m part in reach of the depth, something warm
                # beside her)
                ground = [o for o in person if o.placement == "floor_contact"
                          and o.kind == "person" and o.extent_m >= self.whole_body_m]  # fmt: skip
                if len({o.view for o in ground}) >= 2:
                    return np.median(np.stack([o.position for o in ground]), axis=0)
            chosen = self._head_band(uncut or placed or person)
            # at the same height, a region under a whole body's size places its own middle,
            # wherever the seen part lies (a sitting survivor's outstretched legs, 0.86 m of
            # them, placed 0.9 m from her torso, seeds 105 and 106); bare skin that the depth
            # placed there marks the body itself: hands, a head
            chosen = [o for o in chosen if o.cue == "face"] or chosen
            # nothing in full view: the region with the largest skin blob shows the head; the
            # nearest views may be of the feet, bare of skin (seed 69: a survivor on her back
            # placed 0.99 m off on them, the views with her head 0.44 m)
            blobs = [] if uncut else [o for o in chosen if o.cue == "thermal" and o.head_cells > 0]
            if blobs:
                return max(blobs, key=lambda o: o.head_cells).position.copy()
            ranges = [o.range_m for o in chosen if np.isfinite(o.range_m)]
            if ranges:
                chosen = [o for o in chosen if not o.range_m > min(ranges) + self.near_m]
        chosen = self._head_band(chosen)
        return np.median(np.stack([o.position for o in chosen or self.observations]), axis=0)

    def _head_band(self, chosen: list[Observation]) -> list[Observation]:
        """The evidence within ``head_band_m`` of the highest: the head is a body's highest bare
        skin, so a sitting person's hands on the floor (found as skin blobs, even as faces) do not
        pull the position off the head."""
        if not chosen:
            return chosen
        top = max(float(o.position[2]) for o in chosen)
        return [o for o in chosen if o.position[2] >= top - self.head_band_m]

    def _view_head(self, ob: Observation) -> Observation:
        """``ob``, or the region of the same view (viewpoint and pan) and track whose bare-skin
        blob is larger: a body seen as two regions, cooler clothing between, has its head in one
        and often only a hand in the other (seed 22: the whole-body region's blob was a hand,
        0.89 m from the head, which was a separate 0.5 m region)."""
        if ob.cue != "thermal":
            return ob
        rivals = [o for o in self.observations
                  if o.cue == "thermal" and o.verdict == "person" and o.placement == "depth"
                  and o.view == ob.view and o.head_cells > ob.head_cells
                  and np.hypot(*(o.position[:2] - ob.position[:2])) <= self.split_body_m]  # fmt: skip
        return max(rivals, key=lambda o: o.head_cells) if rivals else ob

    @property
    def shows_whole(self) -> bool:
        """A face at skin temperature or a whole-body region (not cut by the view's edge: a body
        cut off at the top may be its legs alone) is among its person evidence."""
        return any(o.verdict == "person" and (o.kind == "face" or (o.kind == "person"
                   and o.extent_m >= self.whole_body_m and not o.cut_off))
                   for o in self.observations)  # fmt: skip

    @property
    def part_only(self) -> bool:
        """Person evidence, none of it a face or a whole body (a part of one)."""
        return any(o.verdict == "person" for o in self.observations) and not self.shows_whole

    @property
    def only_cut_off(self) -> bool:
        """Every depth-placed thermal region of this track touches the edge of the view (and no
        face places the head): the position may be the body's visible part, not its head."""
        regions = [o for o in self.observations if o.verdict == "person" and o.cue == "thermal"
                   and o.placement == "depth"]  # fmt: skip
        faces = [o for o in self.observations if o.verdict == "person" and o.cue == "face"]
        return bool(regions) and not faces and all(o.cut_off for o in regions)

    @property
    def spread_m(self) -> float:
        """Largest horizontal distance of a depth-placed person observation from the position, m."""
        person = [o for o in self.observations if o.verdict == "person" and o.placement == "depth"
                  and o.kind in ("person", "face")]  # fmt: skip
        if len(person) < 2:
            return 0.0
        here = self.position[:2]
        return float(max(np.hypot(*(o.position[:2] - here)) for o in person))

    near_m = 0.5
    """Views farther than the nearest by more than this do not place a survivor, m."""
    whole_body_m = 0.9
    """A person region this wide or more shows most of a body (its largest skin blob is the head)."""
    placing_max_extent_m = 1.9
    """Person regions wider than this (a 1.7 m adult plus the blur) do not place the survivor
    while a person-sized one does, m."""
    head_band_m = 0.25
    """Evidence more than this below the highest placed evidence is not the head, m."""
    split_body_m = 1.2
    """Two regions of one view this close may be one body (its head and the rest), m."""

    @property
    def has_depth(self) -> bool:
        """Some person evidence of this track was placed with depth (not floor contact only)."""
        return any(o.placement == "depth" for o in self.observations if o.verdict == "person")

    @property
    def has_body_evidence(self) -> bool:
        """Enough of a body for a thermal-only survivor: one sighting of a whole body
        (``whole_body_m`` across or more), or person-sized regions from two directions. One
        0.6–0.9 m region and partial ones is what a warm pet gives through light smoke (seed 3:
        0.66 m at 34 °C, with 0.57 and 0.37 m partial views); no survivor confirmed on thermal
        alone over seeds 0–9 and 20–29 lacked both."""
        regions = [o for o in self.observations if o.cue == "thermal" and o.kind == "person"]
        if any(o.extent_m >= self.whole_body_m for o in regions):
            return True
        return len({o.view for o in regions}) >= 2

    @property
    def cues(self) -> list[str]:
        return sorted({o.cue for o in self.observations if o.verdict == "person"})

    @property
    def sightings(self) -> int:
        """Distinct (viewpoint, pan) directions with person-sized thermal evidence."""
        return len({o.view for o in self.observations
                    if o.cue == "thermal" and o.verdict == "person"})  # fmt: skip
        # person-sized and partial regions both count; _evidence needs one person-sized

    @property
    def has_skin_face(self) -> bool:
        """A face (or hand) at skin temperature placed by depth is among the evidence. One ranged
        by its size alone does not count: in dense smoke the CNN reads faces into thermal texture
        beyond the depth's reach, and such faces confirmed "survivors" where nothing was (seed 0,
        three); they get a second look from near instead.

        A hand vouches only with more of a person: hands from two directions, or a person-sized
        skin region (``person_min_extent_m``) in the track. The CNN reads faces into a warm pet's
        fur too, and one such box the width of a hand beside a 0.46 m partial region confirmed a
        pet (seed 40, a building not tuned on); the track gets a second look from near instead."""
        if self._skin_face(("face",)):
            return True
        hands = {o.view for o in self.observations if o.cue == "face" and o.verdict == "person"
                 and o.kind == "hand" and o.placement == "depth"}  # fmt: skip
        body = any(o.cue == "thermal" and o.verdict == "person" and o.kind == "person"
                   for o in self.observations)  # fmt: skip
        return bool(hands) and (len(hands) >= 2 or body)

    ranged_face_body_m = 0.6
    """A face ranged by its size this near a depth-placed region of the body is that body's
    head, m (dense smoke, seeds 0 and 4: 0.24-0.39 m between such a face and the nearest
    region of the same survivor)."""

    def ranged_faces_on_body(self) -> list[Observation]:
        """Faces at skin temperature ranged by their size (beyond the depth's reach: dense
        smoke) within ``ranged_face_body_m`` of a person or partial region of this track placed
        by depth from another viewpoint. The CNN reads faces into thermal texture beyond the
        depth's reach, so a ranged face alone confirms nothing; above a body part the depth
        placed, seen from another direction, it is that body's head. Dense 0-9 at ``1fa8a55``:
        two survivors were kept unconfirmed so (seed 0: a face 0.19 m from her head ranged at
        1.4 m above partial regions placed 0.4-0.7 m off, seen from three viewpoints)."""
        regions = [o for o in self.observations if o.cue == "thermal" and o.verdict == "person"
                   and o.kind in ("person", "partial") and o.placement == "depth"]  # fmt: skip
        if not regions:
            return []
        # a head is a body's highest part: a "face" lower than what the depth placed of the
        # body is a box on its legs or on the warm floor by them (seed 0: a box at 0.07 m
        # beside a slumped survivor whose parts were placed at 0.3-0.4 m, her head at 1.1 m)
        top = max(float(o.position[2]) for o in self.observations
                  if o.verdict == "person" and o.placement == "depth")  # fmt: skip
        return [f for f in self.observations
                if f.cue == "face" and f.verdict == "person" and f.kind == "face"
                and f.placement == "face_size" and f.position[2] >= top - self.head_band_m
                and any(r.viewpoint != f.viewpoint and np.hypot(*(r.position[:2] - f.position[:2]))
                        <= self.ranged_face_body_m for r in regions)]  # fmt: skip

    def lying_head(self, max_top_m: float) -> bool:
        """A face at skin temperature placed by depth (:attr:`has_skin_head`) places this track's
        head no higher than ``max_top_m``: a survivor lying on the floor."""
        return self.has_skin_head and float(self.position[2]) <= max_top_m

    def low_body_part(self, max_top_m: float) -> bool:
        """Part of a body (:attr:`part_only`) seen by the thermal cue alone (no face, no hand),
        every depth-placed region of it no higher than ``max_top_m``: part of a body lying on
        the floor. A whole body seen apart from a face is another person (two lie side by side)."""
        if not self.part_only or any(o.cue == "face" and o.verdict == "person"
                                     for o in self.observations):  # fmt: skip
            return False
        regions = [o for o in self.observations if o.verdict == "person" and o.cue == "thermal"
                   and o.placement == "depth"]  # fmt: skip
        return bool(regions) and all(o.top_m <= max_top_m for o in regions)

    @property
    def has_skin_head(self) -> bool:
        """A face at skin temperature placed by depth (not a hand: a hand a body's length from
        a cut-off body is no sign that it is that body's head)."""
        return self._skin_face(("face",))

    def _skin_face(self, kinds: tuple[str, ...]) -> bool:
        return any(o.cue == "face" and o.verdict == "person" and o.kind in kinds
                   and o.placement == "depth" for o in self.observations)  # fmt: skip

    @property
    def peak_c(self) -> float:
        return float(max(o.peak_c for o in self.observations))


class SurvivorTracker:
    """Merge observations into tracks in world coordinates; confirm survivors on evidence.

    Person evidence and rejections are tracked apart, so a poster beside a survivor does not
    veto the survivor, and a survivor's warm body does not turn a poster into a person.
    """

    def __init__(self, config: PerceptionConfig | None = None, face_alone: bool = False):
        self.config = config or PerceptionConfig()
        self.face_alone = face_alone
        """Variant flag: a CNN face seen twice confirms (no thermal check was possible)."""
        self.tracks: list[Track] = []
        self._next_id = 0
        self.walls = None  # WallMap of the plan (set_walls), None: not known
        self.heat_sources = np.zeros((0, 2))
        """(N, 2) world m of places the robot mapped above ``fire_min_c`` (its navigator's heat
        map: fires it walked near without a fire track, e.g. behind a doorway)."""

    def set_walls(self, floor_plan: dict | None) -> None:
        """The plan's walls: observations on the two sides of a wall are never one person (two
        survivors in neighbouring rooms 0.6 m apart through the wall were merged, seed 4)."""
        from firebot.mission.localisation import wall_map

        self.walls = None if floor_plan is None else wall_map(floor_plan, 0.02)

    def across_wall(self, a, b) -> bool:
        """Whether the straight line between world points ``a`` and ``b`` passes through a wall of
        the plan (ends that lie in a wall, placed there by the pose error, do not count)."""
        return bool(self.across_walls(a, np.asarray(b, float)[None, :2])[0])

    def across_walls(self, a, ends) -> np.ndarray:
        """(M,) bool: :meth:`across_wall` from ``a`` to each of ``ends`` (M, 2)."""
        ends = np.asarray(ends, float).reshape(-1, 2)
        if self.walls is None or not len(ends):
            return np.zeros(len(ends), bool)
        a = np.asarray(a, float)[:2]
        n = max(2, int(np.ceil(np.hypot(*(ends - a).T).max() / self.walls.resolution)) + 1)
        steps = np.linspace(0.0, 1.0, n)[None, :, None]
        inside = self.walls.lookup(a + steps * (ends[:, None, :] - a)) == 0  # (M, n)
        free = ~inside
        first = np.argmax(free, axis=1)
        last = n - 1 - np.argmax(free[:, ::-1], axis=1)
        k = np.arange(n)[None, :]
        between = inside & (k >= first[:, None]) & (k <= last[:, None])
        return free.any(axis=1) & between.any(axis=1)

    def _on_a_wall(self, ob: Observation) -> Observation:
        """``ob``, or a ``warm_wall`` rejection of it when a depth-placed thermal person region
        lies on a wall of the plan (``wall_surface_fraction``), or a ``wall_face`` one when a
        face does (``face_wall_surface_m``)."""
        if (self.walls is None or ob.cue not in ("thermal", "face") or ob.verdict != "person"
                or ob.placement != "depth" or not len(ob.points)):  # fmt: skip
            return ob
        cfg = self.config
        face = ob.cue == "face"
        if face and ob.kind != "face":
            return ob  # a hand may rest against a wall
        near_m = cfg.face_wall_surface_m if face else cfg.wall_surface_m
        share = float(np.mean(self.walls.lookup(ob.points[:, :2]) <= near_m))
        if share < cfg.wall_surface_fraction:
            return ob
        if face:
            return replace(ob, verdict="reject", kind="wall_face", reason=(
                f"a face-like pattern on a wall of the floor plan ({share:.0%} of it within "
                f"{near_m:g} m, CNN {ob.score:.2f}, {ob.temperature_c:.1f} °C): "
                "a picture or the warmed wall, not a person's face"))
        return replace(ob, verdict="reject", kind="warm_wall", reason=(
            f"skin-temperature surface {ob.extent_m:.2f} m across, {share:.0%} of it within "
            f"{cfg.wall_surface_m:g} m of a wall on the floor plan: the wall, warmed, not a body"))

    def set_heat_sources(self, xy) -> None:
        """Where the robot's own map holds heat above ``fire_min_c`` (for :meth:`heated_by_fire`)."""
        self.heat_sources = np.asarray(xy, float).reshape(-1, 2)

    def _match(self, ob: Observation) -> Track | None:
        cfg = self.config
        best, best_d = None, np.inf
        for track in self.tracks:
            if track.verdict != ob.verdict or self.across_wall(track.position, ob.position):
                continue
            d = float(np.linalg.norm(track.position[:2] - ob.position[:2]))
            coarse = ob.placement != "depth" or not track.has_depth
            if coarse and d <= cfg.contact_cluster_radius_m and ob.verdict == "person":
                d = min(d, cfg.cluster_radius_m)  # a coarse position: match it more loosely
            if d > cfg.touch_max_distance_m:
                continue
            if d > cfg.cluster_radius_m:
                if ob.kind == "hand":
                    # a hand is no body's head: touching a wide region's edge 1.2 m away is no
                    # sign it belongs to it (seed 25: a survivor's hand confirmed the warm
                    # appliance beside her)
                    continue
                pts = _subsample(track.points, 1024)[:, :2]
                gap = np.sqrt(((pts[:, None, :] - ob.points[None, :, :2]) ** 2).sum(-1)).min()
                if gap > cfg.touch_distance_m:
                    continue
                d = cfg.cluster_radius_m + float(gap)
            if d < best_d:
                best, best_d = track, d
        return best

    def add(self, observations) -> list[tuple[str, Track, Observation]]:
        """Add one view's observations; returns what changed: (``confirm`` | ``reject`` |
        ``fire`` | ``detection``, track, observation) in order, for the event log."""
        changes = []
        for ob in observations:
            ob = self._on_a_wall(ob)
            track = self._match(ob)
            new = track is None
            if new:
                track = Track(self._next_id, ob.verdict, ob.kind)
                self._next_id += 1
                self.tracks.append(track)
            track.observations.append(ob)
            if ob.verdict == "person":
                changes.append(("detection", track, ob))
                merged = self._merge_close(track)
                if merged is not None:
                    track = merged
                    changes.append(("merge", track, ob))
                if not track.confirmed and self._evidence(track):
                    track.confirmed = True
                    changes.append(("confirm", track, ob))
            elif ob.verdict == "fire":
                if new:
                    changes.append(("fire", track, ob))
            elif new:
                changes.append(("reject", track, ob))
        return changes

    def _merge_close(self, track: Track) -> Track | None:
        """Fold ``track`` and any other person track within ``survivor_merge_radius_m`` of it into
        the oldest of them (its id stays); returns that track, or None when nothing was merged.
        The absorbed ids are in the kept track's ``merged_ids``."""
        cfg = self.config

        def belongs(other: Track) -> bool:
            if self.across_wall(other.position, track.position):
                return False
            gap = float(np.linalg.norm(other.position[:2] - track.position[:2]))
            if gap <= cfg.survivor_merge_radius_m:
                return True
            part_of_whole = ((other.part_only and track.shows_whole)
                             or (track.part_only and other.shows_whole))  # fmt: skip
            if gap <= cfg.part_merge_radius_m and part_of_whole:
                return True
            # a body only ever seen cut off by the view (its legs, the head out of view) and
            # a face a body's length away: the face is that body's head
            cut_body_and_face = ((other.part_only and other.only_cut_off and track.has_skin_head)
                                 or (track.part_only and track.only_cut_off and other.has_skin_head))  # fmt: skip
            if gap <= cfg.cut_merge_radius_m and cut_body_and_face:
                return True
            # a lying survivor's face near the floor and her legs apart from it (``lying_head``
            # places the track, so the gap is tested first)
            low = cfg.lying_max_top_m
            return gap <= cfg.lying_merge_radius_m and (
                (other.low_body_part(low) and track.lying_head(low))
                or (track.low_body_part(low) and other.lying_head(low)))  # fmt: skip

        group = [t for t in self.tracks if t.verdict == "person" and t is not track and belongs(t)]
        if not group:
            return None
        group = sorted([*group, track], key=lambda t: t.id)
        kept = group[0]
        for other in group[1:]:
            kept.observations.extend(other.observations)
            kept.relooks += other.relooks
            kept.confirmed = kept.confirmed or other.confirmed
            kept.merged_ids.extend([other.id, *other.merged_ids])
            self.tracks.remove(other)
        return kept

    def current(self, track: Track) -> Track:
        """``track``, or the track it was merged into since."""
        if any(t is track for t in self.tracks):
            return track
        return next((t for t in self.tracks if track.id in t.merged_ids), track)

    def _evidence(self, track: Track) -> bool:
        if self.face_alone:
            faces = {o.view for o in track.observations if o.cue == "face"}
            return len(faces) >= 2
        # thermal-only evidence needs a sighting placed by depth: ranged by floor contact alone
        # (dense smoke, beyond the depth camera's reach) a region's size and place are coarse,
        # and smoke pulls a pet's or a stove body's reading into the skin band; the second look
        # comes from 1.0 m, where depth works
        return track.has_skin_face or bool(track.ranged_faces_on_body()) or (
            track.has_body_evidence and track.sightings >= self.config.min_thermal_sightings
            and track.has_depth
        )

    def heated_by_fire(self, track: Track) -> str | None:
        """Why a thermal-only person track is not a survivor: it lies where a fire the robot has
        seen (or heat on its map) heats surfaces into the skin band, or on a stove's or radiator's
        warm body. None when nothing hot is near, or a face at skin temperature vouches for it."""
        if track.verdict != "person" or track.has_skin_face:
            return None
        cfg, xy = self.config, track.position[:2]
        near = []  # (gap m, limit m, what, heated by a fire)
        for f in self.fires_in_view(xy):
            near.append((float(np.linalg.norm(f.position[:2] - xy)), cfg.fire_heated_radius_m,
                         f"a fire ({f.peak_c:.0f} °C)", True))  # fmt: skip
        heat = self.heat_in_view(xy)
        if len(heat):
            near.append((float(np.hypot(*(heat - xy).T).min()), cfg.fire_heated_radius_m,
                         f"heat above {cfg.fire_min_c:.0f} °C on the robot's map", True))  # fmt: skip
        clothed = self.clothed_body(track)
        for t in self.rejects():
            if t.kind in ("appliance", "radiator") and not clothed:
                near.append((float(np.linalg.norm(t.position[:2] - xy)), cfg.appliance_rim_m,
                             f"a {t.kind} ({t.peak_c:.0f} °C)", False))  # fmt: skip
            elif t.kind == "pet":  # a small warm shape: a pet, or a stove's hottest part
                near.append((float(np.linalg.norm(t.position[:2] - xy)), cfg.animal_veto_m,
                             f"a small warm shape ({t.peak_c:.0f} °C)", False))  # fmt: skip
        near = [n for n in near if n[0] <= n[1]]
        if not near:
            return None
        if all(n[3] for n in near):
            # only a fire's heat is near: a body keeps its own temperature there, a heated
            # surface reads warmer nearer the fire
            slope = self.fire_gradient(track)
            if slope is not None and slope > -cfg.heated_min_gradient_c_per_m:
                return None
        gap, _, what, _ = min(near, key=lambda n: n[0] / n[1])
        return (f"skin-temperature region {gap:.1f} m from {what}: surfaces there are heated "
                "into the skin band, and no face at skin temperature vouches for it")  # fmt: skip

    def clothed_body(self, track: Track) -> bool:
        """A person-sized region placed by depth is among the track's evidence, and every skin
        region of it reads no warmer than a clothed body (median ≤ ``animal_body_median_c``):
        what a stove's or radiator's warm body is not (a 40 °C stove body reads ≥ 36 °C even
        through dense smoke), nor its blurred rim, which surrounds hotter cells (``halo``).
        Such a track beside an appliance is a person there (seed 143: two survivors, one
        sitting and one lying 0.5-0.7 m from a 46-49 °C radiator, their regions 29.1-30.7 °C,
        were rejected as its rim)."""
        regions = [o for o in track.observations if o.cue == "thermal" and o.verdict == "person"]
        whole = any(o.kind == "person" and o.placement == "depth" for o in regions)
        return whole and all(o.temperature_c <= self.config.animal_body_median_c for o in regions)

    def fires_in_view(self, xy) -> list[Track]:
        """The fire tracks with no wall of the plan between them and ``xy``: a wall stops the
        flames' radiation (``FireConfig.through_wall_fraction``)."""
        return [f for f in self.fires() if not self.across_wall(f.position[:2], xy)]

    def heat_in_view(self, xy) -> np.ndarray:
        """(M, 2) the map's hot places (``heat_sources``) within ``fire_heated_radius_m`` of
        ``xy`` with no wall of the plan between: what can heat the surfaces there."""
        if not len(self.heat_sources):
            return np.zeros((0, 2))
        heat = np.asarray(self.heat_sources, float)[:, :2]
        heat = heat[np.hypot(*(heat - np.asarray(xy)[:2]).T) <= self.config.fire_heated_radius_m]
        return heat[~self.across_walls(xy, heat)]

    def fire_gradient(self, track: Track) -> float | None:
        """°C per metre of a thermal-only track's reading against the distance to the nearest
        fire it has seen within ``fire_heated_radius_m`` (or, with none, the map's heat above
        100 °C): the robust slope over the points of its depth-placed person regions that stand
        off the floor.

        A surface heated by a fire reads warmer the nearer it is to the fire (``FireConfig``'s
        exponential fall-off: ≈ −(T − T_amb)/0.6 m, −12 °C/m at 29 °C); a body keeps its own
        temperature wherever it lies. None when the points span under ``gradient_min_span_m`` of
        distance to the heat, or there are too few."""
        # the flames heat the surroundings, so distances run from them; the map's hot cells
        # (surfaces above 100 °C beside the flames) stand in only when no fire was seen near
        xy = track.position[:2]
        heat = [f.position[:2] for f in self.fires_in_view(xy)
                if np.linalg.norm(f.position[:2] - xy) <= self.config.fire_heated_radius_m]  # fmt: skip
        if not heat:
            heat = list(self.heat_in_view(xy))
        obs = [o for o in track.observations if o.cue == "thermal" and o.verdict == "person"
               and o.placement == "depth" and o.point_temperatures_c is not None]  # fmt: skip
        if not heat or not obs:
            return None
        return fire_gradient_c_per_m(np.concatenate([o.points for o in obs]),
                                     np.concatenate([o.point_temperatures_c for o in obs]),
                                     heat, self.config)  # fmt: skip

    def an_animal(self, track: Track) -> str | None:
        """Why a person track seen only as faces is an animal: a face rejected as too warm for
        skin, or a pet-sized warm shape, lies within ``animal_veto_m`` of it. None otherwise."""
        if track.verdict != "person" or track.cues != ["face"]:
            return None
        xy = track.position[:2]
        for t in self.rejects():
            if t.kind in ("animal_face", "pet"):
                gap = float(np.linalg.norm(t.position[:2] - xy))
                if gap <= self.config.animal_veto_m:
                    what = ("a face too warm for human skin" if t.kind == "animal_face"
                            else "a warm shape with no human form")  # fmt: skip
                    return (f"face {gap:.1f} m from {what} ({t.peak_c:.1f} °C peak): "
                            "an animal's face, and no person-sized skin region vouches for it")  # fmt: skip
        return None

    def veto(self, track: Track) -> str | None:
        """Why a confirmed person track is not a survivor after all (:meth:`heated_by_fire`,
        :meth:`an_animal`); None when nothing speaks against it."""
        return self.heated_by_fire(track) or self.an_animal(track)

    def survivors(self) -> list[Track]:
        return [t for t in self.tracks
                if t.verdict == "person" and t.confirmed and self.veto(t) is None]  # fmt: skip

    def vetoed(self) -> list[tuple[Track, str]]:
        """Confirmed tracks rejected after all, with the reason (near a fire, an animal)."""
        out = []
        for t in self.tracks:
            if t.verdict == "person" and t.confirmed:
                why = self.veto(t)
                if why is not None:
                    out.append((t, why))
        return out

    def relook_candidates(self) -> list[Track]:
        """Person tracks worth a second look, oldest first, each with tries left: not yet
        confirmed; in a fire's heated surroundings, where only a face can vouch for it (one look:
        4 of 5 survivors within 2.5 m of a fire were lost so on seeds 0-19); or confirmed with
        sightings that disagree on the position by more than ``cluster_radius_m`` / 2, only cut
        off by the view, or placed without depth (a face ranged by its size)."""
        cfg = self.config
        out = []
        for t in self.tracks:
            if t.verdict != "person" or t.relooks >= cfg.relook_per_track:
                continue
            heated = self.heated_by_fire(t) is not None
            if not t.confirmed and not heated:
                out.append(t)
            elif t.relooks == 0 and (heated or (t.confirmed and (
                    t.spread_m > cfg.cluster_radius_m / 2 or t.only_cut_off or not t.has_depth))):
                # heated: only a face can vouch for it, and from near its face may be in view
                out.append(t)
        return out

    def hint_candidates(self) -> list[Track]:
        """Small skin-temperature shapes worth a look from near, oldest first: ``small_warm``
        rejects never looked at again, farther than ``hint_clear_m`` from every person track
        and than ``appliance_rim_m`` from every hot reject (a radiator's rim), outside every
        fire's ``fire_heated_radius_m``; what lies behind a wall of the plan is not near."""
        cfg = self.config
        people = [t.position[:2] for t in self.tracks if t.verdict == "person"]
        hot = [t.position[:2] for t in self.rejects()
               if t.kind in ("radiator", "appliance", "pet", "halo", "hot_face")]  # fmt: skip
        fires = [t.position[:2] for t in self.fires()]

        def far(xy, places, limit) -> bool:
            # a person (or heat) behind a wall of the plan is another room's: the shape is not
            # its part (seed 179, a building not tuned on: a sitting survivor's lap, cut off at
            # the top of the view, 0.9 m from a body lying in the next room, never looked at)
            return all(float(np.hypot(*(xy - p))) > limit or self.across_wall(xy, p) for p in places)

        out = []
        for t in self.rejects():
            if t.relooks or not any(o.kind == "small_warm" for o in t.observations):
                continue
            xy = t.position[:2]
            if (far(xy, people, cfg.hint_clear_m) and far(xy, hot, cfg.appliance_rim_m)
                    and far(xy, fires, cfg.fire_heated_radius_m)):  # fmt: skip
                out.append(t)
        return out

    def unconfirmed(self) -> list[Track]:
        return [t for t in self.tracks if t.verdict == "person" and not t.confirmed]

    def fires(self) -> list[Track]:
        return [t for t in self.tracks if t.verdict == "fire"]

    def rejects(self) -> list[Track]:
        return [t for t in self.tracks if t.verdict == "reject"]
