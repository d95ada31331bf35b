"""Physical constants of a simulation: one settings object, documented defaults (§4, §5.3, §7.1.1).

The thesis ran ODE in its own units (750 "Newton" of motor force for every joint, masses
sqrt(x²+y²+z²) of the file dimensions). Here everything is SI:

* ``unit_length`` 0.08 m per file unit makes the Appendix B humanoid 1.81 m tall.
* ``mass_scale`` 1.8 kg per unit of the §7.1.1 mass sqrt(x²+y²+z²) (head 3x dense) makes it
  73.9 kg, a human weight; other bodies scale the same way.
* ``torque_limit`` 150 N·m for every motor, as the thesis used one limit (750 in ODE's
  units) for all joints: the order of a human knee or hip. Standing still needs far less
  (the `hold` controller keeps the humanoid upright for 5 s with 20 N·m, measured), so
  the margin is for recovering balance, and it is not so large that one joint can
  fling the whole body about.
* ``max_joint_speed`` 5 rad/s (286°/s), the speed a controller's output ±1 maps to:
  brisk human limb motion.
* ``friction`` 1.0 for every shape and the ground (a pair's coefficient is the minimum of
  the two), ``restitution`` 0.
* ``control_dt`` 0.01 s with ``substeps`` 5 physics steps of 2 ms each (§5.3 allows
  several physics steps per control step); ``episode_steps`` 500 control steps = 5 s
  (§7.1.4).
* ``collision_detector`` "fcl" (fastest here); a fresh detector is installed at every
  reset so that replays are bit-identical. "dart", "bullet" and "ode" are accepted.
* ``blowup_speed`` 200 (m/s or rad/s): any generalised velocity above it marks the
  episode as blown up (DART clamps and warns instead of producing NaN).
* ``terrain`` "flat" (the world of docs/design.md §3), or ``slope:DEG``,
  ``steps:HEIGHT_M[:SEED]``, ``rough:AMPLITUDE_M[:SEED]`` (:mod:`sim.terrain`), kept in its
  canonical text; a stored run without it is on flat ground.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from .terrain import Terrain

COLLISION_DETECTORS = ("fcl", "dart", "bullet", "ode")


@dataclass(frozen=True)
class PhysicsSettings:
    unit_length: float = 0.08
    mass_scale: float = 1.8
    head_density: float = 3.0
    torque_limit: float = 150.0
    max_joint_speed: float = 5.0
    friction: float = 1.0
    restitution: float = 0.0
    gravity: float = 9.81
    control_dt: float = 0.01
    substeps: int = 5
    episode_steps: int = 500
    collision_detector: str = "fcl"
    blowup_speed: float = 200.0
    terrain: str = "flat"

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if f.name == "terrain":
                object.__setattr__(self, "terrain", str(Terrain.parse(v)))  # TerrainError: one line
            elif f.name == "collision_detector":
                if v not in COLLISION_DETECTORS:
                    raise ValueError(
                        f"collision_detector must be one of {', '.join(COLLISION_DETECTORS)}, found {v!r}"
                    )
            elif f.name in ("substeps", "episode_steps"):
                if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                    raise ValueError(f"{f.name} must be a positive integer, found {v!r}")
            elif f.name in ("friction", "restitution"):
                if not (isinstance(v, (int, float)) and v >= 0):
                    raise ValueError(f"{f.name} must be a non-negative number, found {v!r}")
            elif not (isinstance(v, (int, float)) and not isinstance(v, bool) and v > 0):
                raise ValueError(f"{f.name} must be a positive number, found {v!r}")

    @property
    def physics_dt(self) -> float:
        return self.control_dt / self.substeps

    @property
    def episode_seconds(self) -> float:
        return self.control_dt * self.episode_steps

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "PhysicsSettings":
        return settings_from_dict(cls, d, "physics")


def settings_from_dict(cls, d: dict, what: str):
    """A settings dataclass from a stored dict, refusing names it does not know."""
    unknown = set(d) - {f.name for f in fields(cls)}
    if unknown:
        raise ValueError(f"unknown {what} settings: {', '.join(sorted(unknown))}")
    return cls(**d)
