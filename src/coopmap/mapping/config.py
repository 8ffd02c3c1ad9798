"""Configuration of the central map builder (``configs/mapping/default.yaml``).

One pydantic model per stage of Algorithm A1: the paper's thresholds at the top of
:class:`MappingConfig`, then :class:`AssociationConfig` (gating and cost),
:class:`ExistenceConfig` (birth, confirmation, free space, deletion),
:class:`ClassConfig` (the class posterior), :class:`YawConfig` (orientation),
:class:`KalmanConfig` (the per-instance filters), :class:`PatchConfig` (occupancy
painting), :class:`LimitsConfig` (sanity limits on input) and :class:`CycleConfig` (when
frames are fused). Times are seconds, distances metres, angles radians. Nothing here is
tuned per scenario.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator

from coopmap.classes import CLASS_NAMES
from coopmap.config import StrictModel, load_config, preset_path

__all__ = [
    "AssociationConfig",
    "ClassConfig",
    "CycleConfig",
    "ExistenceConfig",
    "KalmanConfig",
    "LimitsConfig",
    "MappingConfig",
    "PatchConfig",
    "YawConfig",
    "load_mapping_config",
]


Group = Literal["person", "robot", "object"]


def _per_group(person: float, robot: float, obj: float) -> dict[Group, float]:
    return {"person": person, "robot": robot, "object": obj}


class KalmanConfig(StrictModel):
    """Noise of the constant-velocity filters (state x, y, vx, vy; yaw, yaw rate).

    The position filter's white-noise acceleration spectral density q (m^2/s^3, per
    class group of :mod:`coopmap.classes`: "person", "robot", "object") adapts to the
    track: it is ``accel_noise_min`` while the normalised innovation squared (NIS, an
    exponential average with weight ``nis_alpha``) stays at its expected value 2 or
    below ``nis_low``, and grows geometrically to ``accel_noise`` as the NIS reaches
    ``nis_high`` (a manoeuvre); an update whose own NIS exceeds ``nis_instant`` sets it
    at once, so that a turn-around is answered in the same update (the average alone
    lagged a walker's reversal by 0.3 s: heading and velocity wrong meanwhile), while the
    few centimetres of a robot's localisation noise stay below it. A
    small q gives smooth velocities, a large one lets the track turn and brake. A detection of score s has the measurement variance
    ``pos_sigma**2 / s`` (``yaw_sigma**2 / s``): confident detections weigh more.
    """

    pos_sigma: float = Field(default=0.05, gt=0, description="std of a detection's x and y, m")
    robot_pos_sigma: float = Field(default=0.01, gt=0, description="std of a robot's own pose, m")
    yaw_sigma: float = Field(default=0.08, gt=0, description="std of a detection's yaw, rad")
    robot_yaw_sigma: float = Field(default=0.01, gt=0, description="std of a robot's own yaw, rad")
    init_vel_sigma: float = Field(
        default=1.0, gt=0, description="std of a new track's velocity, m/s"
    )
    accel_noise: dict[Group, float] = Field(
        default_factory=lambda: _per_group(2.0, 1.0, 0.1),
        description="q per class group while manoeuvring, m^2/s^3",
    )
    accel_noise_min: dict[Group, float] = Field(
        default_factory=lambda: _per_group(0.003, 0.003, 0.001),
        description="q per class group at constant velocity, m^2/s^3",
    )
    nis_low: float = Field(default=2.0, gt=0, description="NIS at and below which q is the minimum")
    nis_high: float = Field(
        default=8.0, gt=0, description="NIS at and above which q is the maximum"
    )
    nis_alpha: float = Field(
        default=0.2, gt=0, le=1, description="weight of a new NIS in its average"
    )
    nis_instant: float | None = Field(
        default=13.8,
        gt=0,
        description="an update whose own NIS exceeds this (13.8: a 0.1 % outlier of the "
        "chi-square distribution of 2 degrees of freedom) sets q at once: a turn-around is answered in the same update, not once "
        "the average rose (null: the average alone)",
    )
    yaw_accel_noise: dict[Group, float] = Field(
        default_factory=lambda: _per_group(4.0, 1.0, 0.001),
        description="q of the yaw filter per class group, rad^2/s^3",
    )


class PatchConfig(StrictModel):
    """Occupancy patches: the segmentation pixels of an instance in its own frame.

    Each instance keeps a square evidence grid centred on it (cells of the map's
    resolution), turned with its heading while it moves faster than ``follow_speed``
    and kept in its last orientation otherwise, so that a standing object's patch does
    not turn with a wandering heading estimate. Every matched detection adds one
    observation to the cells inside its footprint (+ ``margin``; for a standing
    instance the circle about its diagonal, + ``margin``) that lie in the sensor's BEV
    region, and one hit where the class map shows an object there (any object class
    with ``class_agnostic``, else the instance's class). A cell is painted when hits /
    observations >= ``occupied_ratio`` (with ``clip_to_box``: and it lies inside the
    filtered box, which bounds the coarse segmentation's blobs).
    """

    size: float = Field(
        default=2.8, gt=0, description="side of the patch, m (>= the largest diagonal)"
    )
    margin: float = Field(
        default=0.1, ge=0, description="crop margin around the detection's box, m"
    )
    decay: float = Field(
        default=0.7, gt=0, le=1, description="evidence kept per update (1 = never forget)"
    )
    occupied_ratio: float = Field(
        default=0.3, gt=0, le=1, description="hits / observations to paint a cell"
    )
    min_observations: float = Field(
        default=0.9, gt=0, description="evidence needed before a cell counts"
    )
    class_agnostic: bool = Field(
        default=True,
        description="a cell is a hit where the class map shows any object (the instance's "
        "class is its posterior's, not the pixel's)",
    )
    follow_speed: float = Field(
        default=0.2,
        ge=0,
        description="m/s: the patch turns with the heading only while the instance moves "
        "faster; a slower one keeps its patch's orientation, whatever its heading estimate",
    )
    clip_to_box: bool = Field(
        default=True, description="a patch paints only inside its instance's filtered box"
    )


class AssociationConfig(StrictModel):
    """Class-agnostic gating and assignment cost (step 3 of Algorithm A1).

    A detection may match any instance whose centre lies within ``gate_scale`` times
    the larger of the two rays ``(w + l) / 2``, whatever the classes; the cost is the
    distance plus ``class_cost`` times (1 - the instance's posterior probability of the
    detection's class), so that a class flip never opens a second instance but two
    neighbours of different classes still get their own detections. A small box of
    another class inside a standing instance is a part of it (``part_area_ratio``).
    """

    gate_scale: float = Field(default=1.0, gt=0, description="gate = this x the larger ray")
    class_cost: float = Field(
        default=0.3, ge=0, description="m added for a detection the posterior finds unlikely"
    )
    lost_cost: float = Field(
        default=0.3, ge=0, description="assignment cost added for a lost instance, m"
    )
    unmatched_factor: float = Field(
        default=1.0,
        gt=0,
        description="a detection stays unmatched in a contested assignment at this x its "
        "largest gated pair's cost at the gate (the solver never takes two poor pairs for one "
        "good one)",
    )
    unmatched_gate: Literal["pair", "instance"] = Field(
        default="pair",
        description="the gate of unmatched_factor's cost: the pair's gate, the larger of the "
        "two rays, or the instance's own (grown) ray ('instance': a large false box beside a "
        "walker is no longer the dearer one to leave unmatched, random_8's two switches; but "
        "a whole box beside a partial one loses to it, random_9's IoU 0.661 -> 0.594)",
    )
    reid_min_probability: float = Field(
        default=0.2,
        ge=0,
        le=1,
        description="a lost instance is re-identified only by a class it holds with this "
        "posterior probability",
    )
    reid_after_birth: bool = Field(
        default=True,
        description="a new instance that, once confirmed, is a lost one (re-identified as a "
        "detection would be) takes the lost one's id: its first detections were of a class "
        "the lost one could not take (coopmap.mapping.association.lost_match)",
    )
    part_area_ratio: float | None = Field(
        default=0.35,
        gt=0,
        le=1,
        description="a detection of a class its standing instance holds with less than "
        "part_probability, whose footprint is smaller than this x the instance's and whose "
        "centre lies inside it, is a part of the instance (a pallet jack's handle seen as a "
        "trash bin): it supports the instance's existence and tells nothing of its position, "
        "size, heading or class (null: every match updates)",
    )
    part_probability: float = Field(default=0.5, ge=0, le=1, description="see part_area_ratio")


class ExistenceConfig(StrictModel):
    """Existence log-odds per instance: birth, support, free space, deletion.

    A detection of score s adds ``hit * s``; a new instance starts at ``hit * s +
    birth``. An instance whose footprint a robot should see this cycle (inside its BEV
    region with ``border`` to spare, within ``max_range`` of the sensor, not hidden
    behind the static map or another object, and moving slower than ``max_speed``) but
    which none of that robot's detections matched loses ``miss``, and ``free`` more when
    that robot's segmentation shows (almost) no object in its footprint grown by
    ``support_margin`` (fewer than ``support_cells`` cells): free-space evidence. The log-odds are clipped to
    ``[delete, cap]``; an instance is confirmed (painted, published, in the instance
    table) once it reaches ``confirm`` and deleted when it falls to ``delete``.
    """

    hit: float = Field(default=1.0, gt=0, description="log-odds per detection of score 1")
    score_floor: float = Field(
        default=0.15,
        ge=0,
        lt=1,
        description="a detection adds hit x (score - score_floor) / (1 - score_floor)",
    )
    birth: float = Field(default=-0.4, description="log-odds added to a new instance's first hit")
    confirm: float = Field(default=2.0, gt=0, description="log-odds at which it is confirmed")
    cap: float = Field(default=4.0, gt=0, description="largest log-odds")
    delete: float = Field(default=-1.0, lt=0, description="log-odds at which it is deleted")
    miss: float = Field(
        default=0.0, ge=0, description="log-odds lost per robot that should see it and does not"
    )
    free: float = Field(
        default=0.8, ge=0, description="log-odds lost more when that robot's segmentation is empty"
    )
    support_cells: int = Field(
        default=3,
        ge=1,
        description="class-map cells with an object or obstacle in the grown footprint that "
        "count as support (about one side of an object seen as a line of cells)",
    )
    support_margin: float = Field(
        default=0.2,
        ge=0,
        description="the footprint is grown by this on every side for the support test, m "
        "(the instance's position error; a seen face may lie just outside it)",
    )
    max_range: float = Field(
        default=8.0, gt=0, description="free-space evidence only within this range of a sensor, m"
    )
    border: float = Field(
        default=0.3, ge=0, description="the footprint must be this far inside the BEV region, m"
    )
    max_speed: float = Field(
        default=0.3, ge=0, description="no free-space evidence for instances moving faster, m/s"
    )
    occlusion_step: float = Field(
        default=0.2, gt=0, description="spacing of the samples of the occlusion test, m"
    )


class ClassConfig(StrictModel):
    """The class posterior of an instance: score-weighted votes with forgetting.

    Each matched detection adds its score to the vote of its class; all votes decay
    with time constant ``memory`` s; the class is the largest vote (kept until another
    class's vote is ``switch_ratio`` times its own) and the posterior the normalised
    votes.
    """

    memory: float = Field(default=4.0, gt=0, description="time constant of the votes, s")
    switch_ratio: float = Field(
        default=1.3,
        ge=1,
        description="an instance's class changes only when another class's vote reaches "
        "this x its own (hysteresis: a table the network calls a cart half the time does not "
        "flicker between the two; 1: the largest vote at once)",
    )


class YawConfig(StrictModel):
    """Orientation robust to the network's flips (step 5).

    The heading filter tracks the box's axis: a detection whose yaw is more than
    ``flip_threshold`` from the heading (pi/2 for yaw-symmetric classes) is a flip and is
    folded back by pi, smaller differences are real turns. For classes that are not
    yaw-symmetric, the direction along the axis is a separate vote with time constant
    ``direction_memory`` (a flip votes against, the others for), each detection weighted
    by its score and by its direction confidence to the power
    ``direction_confidence_power`` (how sure the network is of front and back); an
    instance of a class in ``motion_classes`` (they drive or walk forwards) moving faster
    than ``motion_speed`` takes its heading from the Kalman velocity as well (measurement
    std ``motion_sigma``, fused with the detections' axis by precision) and its direction
    vote gets ``motion_vote`` per update, unless the two disagree (modulo pi) by more
    than ``motion_gate`` standard deviations: then the object is turning, its velocity
    lags the turn, and the detections alone move the heading, for at most
    ``motion_gate_time`` (a turn is over by then; a disagreement that lasts is the
    network's, such as a square robot's axis turned by pi/2). The detections' axis
    noise is learnt per instance (running mean of the squared innovations, weight
    ``noise_alpha``; at least ``kalman.yaw_sigma``). With ``fix_swaps`` a detection whose w / l order disagrees
    with its class's (a box turned by pi/2) is turned back and its w, l swapped.
    A standing instance (slower than ``patch.follow_speed``) whose painted patch and box
    are both at least ``shape_elongation`` times longer than wide takes its axis from
    the patch's second moments (std ``shape_sigma``) instead of the detections' yaw: the
    segmentation's footprint shows the axis of a table or a pallet box more reliably
    than the network's yaw; the detections still vote for the direction along it. A
    standing instance turns slowly: its heading filter's process noise is at most
    ``still_accel_noise`` and a jump beyond ``still_flip_threshold`` from its heading is
    a flip; a moving one (a pushed cart too) turns like a robot: its process noise is at
    least ``moving_accel_noise``. A standing instance turning on the spot (a robot
    rotating in place) is told by its detections' axis: about its own running mean
    (weight ``turn_alpha``) it scatters with a mean near zero while the object stands, with
    a steady sign while it turns (the running mean lags). Where the running mean of that
    deviation (each clipped to +-0.6 rad; those beyond 1.2 rad, about a quarter turn,
    left out) is at least ``turn_ratio`` of its RMS (at least
    ``kalman.yaw_sigma``; once they hold about ``2 / turn_alpha`` updates), the instance counts as turning: it has a moving one's heading
    process noise and flip threshold and keeps no heading histogram.

    With ``still_histogram`` a standing instance also keeps a circular histogram of its
    detections' headings (``histogram_bins`` bins, each detection weighted like its
    direction vote, forgetting with time constant ``histogram_memory``; cleared while
    it moves). Once the histogram holds ``histogram_min_mass`` and its strongest
    three-bin window (modulo pi) at least ``histogram_min_share`` of it, the window's
    circular mean is the axis measurement (std ``histogram_sigma``): the mode of many
    views instead of a filter that every outlier pulls (a round Robotino's yaw is right
    in about a quarter of the views and spread over the circle in the rest). Where the
    full-circle mode's window holds ``histogram_direction_ratio`` times the opposite
    window's weight, it also sets the direction. With ``travel_histogram`` a moving
    instance of a class outside ``motion_classes`` (faster than ``patch.follow_speed``,
    its velocity known to half its speed) keeps the histogram relative to its direction
    of travel instead: a holonomic robot or a pushed cart need not face where it goes,
    but keeps its angle to its path while it drives it; the mode plus the velocity's
    direction is the measurement (std ``sqrt(histogram_sigma**2 + motion_sigma**2)``).
    The histogram starts again whenever its frame changes.
    """

    flip_threshold: float = Field(
        default=3 * math.pi / 4,
        gt=math.pi / 2,
        le=math.pi,
        description="a yaw jump beyond this from the heading is a 180-degree flip, rad",
    )
    still_flip_threshold: float = Field(
        default=1.75,
        gt=math.pi / 2,
        le=math.pi,
        description="flip_threshold of an instance slower than patch.follow_speed, rad",
    )
    direction_memory: float = Field(
        default=3.0, gt=0, description="time constant of the direction votes, s"
    )
    direction_cap: float = Field(
        default=4.0,
        gt=0,
        description="largest direction vote (a real turn-around outvotes it in a few detections)",
    )
    motion_classes: list[str] = Field(
        default_factory=lambda: ["person", "p3dx", "p3at"],
        description="classes whose heading follows their motion",
    )
    motion_speed: float = Field(
        default=0.2, ge=0, description="speed from which the heading follows the motion, m/s"
    )
    motion_sigma: float = Field(
        default=0.08, gt=0, description="std of the motion heading as a measurement, rad"
    )
    motion_vote: float = Field(
        default=2.0, ge=0, description="direction vote of the motion per update"
    )
    motion_gate: float = Field(
        default=3.0,
        gt=0,
        description="the motion heading is used only within this many standard deviations "
        "(sqrt(detection axis variance + motion_sigma**2)) of the detections' axis, modulo pi",
    )
    motion_gate_time: float | None = Field(
        default=1.0,
        gt=0,
        description="s: a motion heading outside the gate this long is used all the same (a "
        "turn is over by then; a lasting disagreement is the network's axis, e.g. a square "
        "robot's turned by pi/2) (null: the gate always holds)",
    )
    direction_confidence_power: float = Field(
        default=1.0,
        ge=0,
        description="a detection's direction vote is its score x its direction confidence "
        "(Boxes.yaw_conf, see coopmap.model.decode) to this power; 0 ignores it",
    )
    fix_swaps: bool = Field(default=True, description="undo w / l swaps (boxes turned by pi/2)")
    shape_elongation: float = Field(
        default=1.25,
        ge=1,
        description="a standing instance whose painted patch and box are this elongated "
        "(long / short side) takes its axis from the patch's shape",
    )
    still_accel_noise: float | None = Field(
        default=0.01,
        ge=0,
        description="q of the heading filter of an instance slower than patch.follow_speed "
        "(at most its class group's), rad^2/s^3 (null: the class group's)",
    )
    moving_accel_noise: float | None = Field(
        default=1.0,
        ge=0,
        description="q of the heading filter of an instance faster than patch.follow_speed "
        "(at least its class group's), rad^2/s^3: a pushed cart or pallet jack turns like a "
        "robot (null: the class group's)",
    )
    turn_ratio: float | None = Field(
        default=0.8,
        gt=0,
        lt=1,
        description="a standing instance turns on the spot where the running mean of its "
        "detections' axis deviation is this fraction of its RMS or more (null: never)",
    )
    turn_alpha: float = Field(
        default=0.2,
        gt=0,
        le=1,
        description="weight of a new detection in the turn test's running means",
    )
    shape_sigma: float = Field(
        default=0.05, gt=0, description="std of the patch-shape axis as a measurement, rad"
    )
    noise_alpha: float = Field(
        default=0.1,
        gt=0,
        le=1,
        description="weight of a new squared axis innovation in the learnt detection yaw noise",
    )
    still_histogram: bool = Field(
        default=True, description="a standing instance's axis is its detections' mode"
    )
    histogram_bins: int = Field(
        default=36, ge=8, multiple_of=2, description="bins of the heading histogram (even)"
    )
    histogram_memory: float = Field(
        default=10.0, gt=0, description="time constant of the heading histogram, s"
    )
    histogram_min_mass: float = Field(
        default=5.0,
        gt=0,
        description="weight (sum of scores x direction confidences) the histogram needs "
        "before its mode is used",
    )
    histogram_min_share: float = Field(
        default=0.2,
        gt=0,
        le=1,
        description="share of the histogram's weight its mode window (3 bins) needs",
    )
    histogram_direction_ratio: float | None = Field(
        default=3.0,
        gt=1,
        description="the histogram's mode sets the direction where its window holds this "
        "many times the opposite window's weight (null: the direction votes alone)",
    )
    histogram_sigma: float = Field(
        default=0.05, gt=0, description="std of the histogram mode as a measurement, rad"
    )
    travel_histogram: bool = Field(
        default=True,
        description="a moving instance of a class not in motion_classes keeps its heading "
        "histogram relative to its direction of travel",
    )

    @field_validator("motion_classes")
    @classmethod
    def _known(cls, v: list[str]) -> list[str]:
        bad = [c for c in v if c not in CLASS_NAMES]
        if bad:
            raise ValueError(f"unknown classes {bad}; expected names from {', '.join(CLASS_NAMES)}")
        return v


class LimitsConfig(StrictModel):
    """Sanity limits on the builder's input: what lies outside is dropped and counted."""

    min_box_size: float = Field(default=0.02, gt=0, description="smallest w or l, m")
    max_box_size: float = Field(default=4.0, gt=0, description="largest w or l, m")
    max_distance: float = Field(
        default=30.0, gt=0, description="largest distance of a detection from its sensor, m"
    )
    max_detections: int = Field(default=2000, ge=1, description="detections kept per frame")
    max_image_side: int = Field(default=4096, ge=1, description="largest class-map side, px")
    max_robot_speed: float = Field(
        default=5.0,
        gt=0,
        description="a robot pose moving faster is a jump (filter restarted), m/s",
    )
    warn_period: float = Field(
        default=10.0, gt=0, description="one warning per kind of problem per this many s"
    )


class CycleConfig(StrictModel):
    """When frames are fused (:class:`coopmap.mapping.cycle.CyclePolicy`)."""

    slop: float = Field(default=0.05, ge=0, description="pairing slop of a robot's two topics, s")
    max_wait: float = Field(
        default=0.5, ge=0, description="a robot this far behind does not hold the watermark, s"
    )
    stale_after: float = Field(
        default=0.5, gt=0, description="a robot silent this long is 'stale', s"
    )


class MappingConfig(StrictModel):
    """Thresholds of the centralized map builder (paper Appendix A, DESIGN.md §2)."""

    # Paper thresholds.
    min_confidence: float = Field(
        default=0.3, ge=0, le=1, description="detections below are dropped"
    )
    double_detection_dt: float = Field(
        default=0.11, ge=0, description="sightings this close in time may be doubles, s"
    )
    double_new_fraction: float = Field(
        default=0.5, ge=0, le=1, description="a double adds at most this fraction of new footprint"
    )
    reid_timeout: float = Field(
        default=1.0,
        gt=0,
        description="unseen longer than this: lost, re-identified by class and ray, s",
    )
    reid_growth: float = Field(
        default=0.5,
        ge=0,
        description="least growth of a lost instance's ray per second unseen (else its last speed), m/s",
    )
    reid_object_growth: float = Field(
        default=0.2,
        ge=0,
        description="reid_growth, once lost (unseen beyond reid_timeout), of the classes that "
        "do not move by themselves (the 'object' group: furniture, bins, pallet boxes, carts, "
        "pallet jacks, the lift): a standing one is moved only by someone, rarely far while "
        "unseen for a few seconds, m/s",
    )
    reid_max_gate: float = Field(
        default=4.0, gt=0, description="largest re-identification radius, m"
    )
    # Beyond the paper.
    coast_time: float = Field(
        default=1.0,
        ge=0,
        description="the filter predicts an unseen track this long, then holds it, s",
    )
    heading_coast_time: float = Field(
        default=0.3,
        ge=0,
        description="the heading of an unseen track turns at its filtered yaw rate this long, "
        "then holds, s (a rate from a few noisy detections must not turn a hidden robot round)",
    )
    edge_margin: float = Field(
        default=0.2,
        ge=0,
        description="a detection whose footprint reaches this close to the border of its "
        "frame's BEV region may be cut by it, m",
    )
    edge_weight: float = Field(
        default=0.25,
        ge=0,
        le=1,
        description="such a detection's score counts this much in the position, size, "
        "heading and class estimates (existence and birth take its full score; the position "
        "at most what edge_sigma allows); 1 with edge_sigma null: off",
    )
    edge_sigma: float | None = Field(
        default=0.3,
        gt=0,
        description="the position filter takes such a detection's centre as known to this "
        "std, m (about an object's half length: the cut moves the centre that far), except "
        "for an instance that moved within edge_still_time; null: edge_weight alone",
    )
    edge_still_time: float = Field(
        default=2.0,
        ge=0,
        description="an instance that moved (faster than patch.follow_speed) at an update "
        "within this long, s, takes its cut boxes with edge_weight in its position too: they "
        "may be all that shows its motion (a turn-around at a view's border); 0: edge_sigma "
        "for all",
    )
    tentative_timeout: float = Field(
        default=0.5, gt=0, description="an unconfirmed instance unseen this long is deleted, s"
    )
    paint_lost_speed: float = Field(
        default=0.1,
        ge=0,
        description="a lost instance last seen moving faster than this is not painted, m/s",
    )
    lost_dynamic_max_age: float | None = Field(
        default=10.0,
        gt=0,
        description="a lost instance last seen moving (paint_lost_speed) is deleted after this, s",
    )
    max_age: float | None = Field(
        default=120.0, gt=0, description="an instance unseen this long is deleted, s (null: never)"
    )
    drop_in_static: bool = Field(
        default=True,
        description="drop detections centred on an occupied cell of the static map (walls, racks)",
    )
    dims_alpha: float = Field(
        default=0.2, gt=0, le=1, description="weight of a new detection in the width/length average"
    )
    confidence_alpha: float = Field(
        default=0.3, gt=0, le=1, description="weight of a new detection in the confidence average"
    )
    association: AssociationConfig = Field(default_factory=lambda: AssociationConfig())
    existence: ExistenceConfig = Field(default_factory=lambda: ExistenceConfig())
    classes: ClassConfig = Field(default_factory=lambda: ClassConfig())
    yaw: YawConfig = Field(default_factory=lambda: YawConfig())
    kalman: KalmanConfig = Field(default_factory=lambda: KalmanConfig())
    patch: PatchConfig = Field(default_factory=lambda: PatchConfig())
    limits: LimitsConfig = Field(default_factory=lambda: LimitsConfig())
    cycle: CycleConfig = Field(default_factory=lambda: CycleConfig())

    @property
    def stale_after(self) -> float:
        """A robot silent this long is 'stale', s (``cycle.stale_after``)."""
        return self.cycle.stale_after


def load_mapping_config(name_or_path: str | Path = "default") -> MappingConfig:
    """Load a preset name (``configs/mapping/<name>.yaml``) or a YAML file path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return load_config(MappingConfig, p)
    return load_config(MappingConfig, preset_path(str(name_or_path), "mapping"))
