"""The grasp-and-lift protocol as values: perception error, friction, shaking.

A :class:`SimProtocol` says everything a simulated trial does to the object
and the hand besides the grasp itself, so that a run can be repeated
exactly and a benchmark can sweep one disturbance at a time. The named
levels (:data:`PERCEPTION_LEVELS`, :data:`FRICTION_LEVELS`, :data:`SHAKE`)
are fixed from what a robot at a table faces, not from what any method
needs:

* perception error: the hand executes the plan made for the *perceived*
  pose while the object stays at its true pose. Level 0 is exact; levels
  1–3 are σ = 5 mm / 5°, 10 mm / 10°, 20 mm / 15° of position (x and y)
  and turn about the vertical, the error of a depth camera's object pose
  from good to poor segmentation. Objects that stand (not lying flat) are
  also perceived tilted, σ one third of the turn's, about a random
  horizontal axis through the centre of mass.
* friction between the hand and the object: μ = 1.0 (rubber pads), 0.5
  (dry plastic), 0.2 (wet or oily).
* shaking after the lift: the wrist moves ±3 cm at 2 Hz along a horizontal
  axis and turns ±20° about another for 2 s, then holds still; the object
  must still be in the hand, moved less than ``max_slip`` relative to the
  palm.

Units are metres, radians, seconds and hertz.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace

from ..io.files import json_ready


@dataclass(frozen=True)
class Perception:
    """σ of the perceived pose's error.

    position : float, metres in x and in y (the table plane)
    yaw : float, radians about the vertical through the centre of mass
    tilt : float, radians about a random horizontal axis through the centre
        of mass, applied to objects that do not lie flat
    """

    position: float = 0.002
    yaw: float = math.radians(1.0)
    tilt: float = 0.0


def perception_level(level: int) -> Perception:
    """The named perception level 0–3 (see the module docstring)."""
    if level not in range(len(PERCEPTION_LEVELS)):
        raise ValueError(f"perception level must be 0 to {len(PERCEPTION_LEVELS) - 1}, got {level!r}")
    return PERCEPTION_LEVELS[level]


def _level(position_mm: float, yaw_deg: float) -> Perception:
    return Perception(position_mm / 1000.0, math.radians(yaw_deg), math.radians(yaw_deg) / 3.0)


PERCEPTION_LEVELS = (_level(0, 0), _level(5, 5), _level(10, 10), _level(20, 15))
FRICTION_LEVELS = (1.0, 0.5, 0.2)


@dataclass(frozen=True)
class Shake:
    """The wrist's motion after the lift: ``amplitude`` metres along the
    world x axis and ``angle`` radians about the world y axis, both
    sinusoidal at ``frequency`` hertz for ``duration`` seconds (whole
    periods, so the hand ends where it began)."""

    amplitude: float = 0.03
    angle: float = math.radians(20.0)
    frequency: float = 2.0
    duration: float = 2.0


SHAKE = Shake()


@dataclass(frozen=True)
class SimProtocol:
    """Everything a trial does besides the grasp.

    perception : Perception, error of the pose the hand is commanded from
    friction : float, μ between the hand (fingers, palm) and the object
    shake : Shake or None, the wrist's motion after the lift
    shift : float, metres: largest shift of the object in the table plane
        between trials (uniform over the disc)
    lift : float, metres along +z
    hold : float, seconds held still at the end
    squeeze : float, radians: every stopped finger joint is commanded this
        far past where it stopped, so its servo presses with up to its
        torque limit
    max_slip : float, metres: largest motion of the object's centre of mass
        relative to the palm, from closing to the end, of a success
    min_rise : float, metres: least rise of the object's centre of mass
    timestep : float, seconds of physics per step
    """

    perception: Perception = field(default_factory=Perception)
    friction: float = 1.0
    shake: Shake | None = None
    shift: float = 0.02
    lift: float = 0.10
    hold: float = 2.0
    squeeze: float = math.radians(10.0)
    max_slip: float = 0.03
    min_rise: float = 0.05
    timestep: float = 0.002

    def __post_init__(self):
        checks = [("friction", self.friction, 0.0, 5.0), ("shift", self.shift, 0.0, 1.0),
                  ("lift", self.lift, 0.0, 1.0), ("hold", self.hold, 0.0, 60.0),
                  ("timestep", self.timestep, 1e-5, 0.02), ("perception position", self.perception.position, 0.0, 1.0),
                  ("perception yaw", self.perception.yaw, 0.0, math.pi),
                  ("perception tilt", self.perception.tilt, 0.0, math.pi / 2)]
        for name, value, lo, hi in checks:
            if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{name} must be from {lo:g} to {hi:g}, got {value!r}")
        if self.friction <= 0.0 or self.timestep <= 0.0:
            raise ValueError("friction and timestep must be above 0")

    def with_levels(self, perception: int | None = None, friction: int | None = None,
                    shake: bool | None = None) -> "SimProtocol":
        """A copy at the named levels given (perception 0–3, friction 0–2,
        shake on or off); the others unchanged."""
        out = self
        if perception is not None:
            out = replace(out, perception=perception_level(perception))
        if friction is not None:
            if friction not in range(len(FRICTION_LEVELS)):
                raise ValueError(f"friction level must be 0 to {len(FRICTION_LEVELS) - 1}, got {friction!r}")
            out = replace(out, friction=FRICTION_LEVELS[friction])
        if shake is not None:
            out = replace(out, shake=SHAKE if shake else None)
        return out

    def describe(self) -> dict:
        """The protocol as JSON-ready values: lengths in metres, angles in
        radians, and the named levels it matches (None when it matches
        none)."""
        doc = asdict(self)
        doc["levels"] = {"perception": next((k for k, p in enumerate(PERCEPTION_LEVELS) if p == self.perception), None),
                         "friction": next((k for k, m in enumerate(FRICTION_LEVELS) if m == self.friction), None),
                         "shake": self.shake is not None}
        return json_ready(doc)


def wilson_interval(successes: int, trials: int, z: float = 1.959964) -> tuple:
    """95% Wilson score interval (lo, hi) of a success rate, both in [0, 1];
    (0, 1) for no trials."""
    if trials <= 0:
        return 0.0, 1.0
    p = successes / trials
    denom = 1.0 + z * z / trials
    centre = (p + z * z / (2 * trials)) / denom
    half = z * math.sqrt(p * (1 - p) / trials + z * z / (4 * trials * trials)) / denom
    lo = 0.0 if successes == 0 else max(0.0, centre - half)
    hi = 1.0 if successes == trials else min(1.0, centre + half)
    return lo, hi
