"""The parameter objects of the fixed-design API (codesign.evaluate, codesign.evaluate_path,
codesign.grid): one design, what it is evaluated on, and the payload it holds.

The functions take these objects, and also their fields as keywords (`evaluate("gen3",
ratio=120)`), which `gather` sorts into the objects; a keyword that is no field of any of them is
a TypeError that lists the fields. All quantities SI.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from codesign.records.readings import DEFAULT_READINGS, Readings


@dataclass(frozen=True)
class DesignPoint:
    """One fixed design.

    technologies: one catalogue name for every joint, or one per joint; ratio: one gear ratio for
    every joint (-), or ratios: one per joint (-) (default: the arm's calibration ratio);
    torques: the torque each actuator is sized for (N m per joint; default: the arm's rated
    torques); reach: m (default: the arm's own); wrist_position: wrist delocalisation, 0 = wrist
    actuators at the wrist, 1 = at the elbow (-); wrist_at_elbow: delocalise the wrist actuators
    (implied by a wrist_position; alone it places them at 1, the elbow).
    """
    technologies: str | tuple = "hd"
    ratio: float | None = None
    ratios: tuple | None = None
    torques: tuple | None = None
    reach: float | None = None
    wrist_position: float | None = None
    wrist_at_elbow: bool = False

    @property
    def wrist_delocalised(self) -> bool:
        """Whether the model needs a delocalisable wrist (the design vector's wrist_position)."""
        return bool(self.wrist_at_elbow or self.wrist_position is not None)

    def per_joint(self, n: int) -> tuple:
        """The technology names, one per joint of an n-joint arm."""
        return (self.technologies,) * n if isinstance(self.technologies, str) else tuple(self.technologies)

    def vector(self, layout):
        """The design vector p (SI, codesign.model.design.DesignLayout) of this design."""
        return layout.pack(ratio=self.ratio, ratios=self.ratios, torques=self.torques, reach=self.reach,
                           wrist_position=self.wrist_position)


@dataclass(frozen=True)
class Setup:
    """What a design is evaluated on. arm: an ArmData record, the path of an arm file or a
    packaged name (None: the UR5e); catalogue: a Catalogue (codesign.records.catalogue; None: the
    packaged one, or the cache's when a cache is given); readings: the paper's open readings
    (codesign.Readings)."""
    arm: object = None
    catalogue: object = None
    readings: Readings = DEFAULT_READINGS


@dataclass(frozen=True)
class Payload:
    """A payload held still at the tool point. mass_kg: kg; com_m: its centre from the tool point
    (m, flange axes; None: at the tool point)."""
    mass_kg: float = 0.0
    com_m: tuple | None = None

    def __post_init__(self):
        object.__setattr__(self, "mass_kg", float(self.mass_kg))
        if self.com_m is not None:
            object.__setattr__(self, "com_m", tuple(float(x) for x in self.com_m))


# keyword -> (object, field): the keyword spellings of the objects' fields
_KEYWORDS = {**{f.name: ("design", f.name) for f in dataclasses.fields(DesignPoint)},
             **{f.name: ("setup", f.name) for f in dataclasses.fields(Setup)},
             "payload_kg": ("payload", "mass_kg"), "payload_com": ("payload", "com_m")}


def gather(function: str, design, setup: Setup | None, payload: Payload | None, keywords: dict,
           accepted: tuple = tuple(_KEYWORDS)) -> tuple:
    """(DesignPoint, Setup, Payload) of one call of `function`: design is a DesignPoint or the
    technologies (a name or one per joint); a keyword field replaces the object's. Raises
    TypeError naming the keyword and the accepted ones."""
    parts = {"design": design if isinstance(design, DesignPoint) else DesignPoint(technologies=design),
             "setup": setup or Setup(), "payload": payload or Payload()}
    changes = {"design": {}, "setup": {}, "payload": {}}
    for key, value in keywords.items():
        if key not in accepted:
            raise TypeError(f"{function}() got an unexpected keyword argument {key!r}; expected the "
                            f"fields {', '.join(accepted)}")
        part, field = _KEYWORDS[key]
        changes[part][field] = value
    if changes["setup"].get("readings", 0) is None:
        changes["setup"]["readings"] = DEFAULT_READINGS
    return tuple(dataclasses.replace(parts[k], **changes[k]) if changes[k] else parts[k]
                 for k in ("design", "setup", "payload"))
