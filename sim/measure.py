"""What an episode achieved, measured while it runs: upright time, forward distance, gait, style.

* ``upright_s`` — the time before the reference segment (the head) first drops below
  75 % of its rest height (:data:`DROP_HEIGHT`, the §7.1.4 line): the time of the last
  control step it was still above, the whole simulated time if it never dropped;
* ``forward_m`` — the forward displacement (+x, the body's initial facing) of the whole
  body's centre of mass, in metres, up to the last step it was upright;
* ``gait`` — for bodies with feet (:attr:`sim.body.Body.feet`: the segments touching the
  ground at rest), while upright: touchdowns per foot (a foot that was off the ground for
  at least :data:`MIN_SWING_S` touches it again, from DART's contacts: shorter gaps are
  contact chatter of a rocking foot, not steps), cadence (all touchdowns per upright second),
  mean stride (horizontal distance a foot travels between its consecutive touchdowns, the
  first measured from where it stood) and the fraction of upright steps with no foot on
  the ground (hopping, running, falling). ``None`` for a body without feet.
* ``style`` (:class:`Style`; the README's table) — how it moved, from DART's state over the
  same upright steps, on the legs, knees, arms and torso that :mod:`sim.anatomy` finds in
  the body's geometry. The *facing* is the base's x axis on the ground (+x at rest,
  :meth:`~sim.episode.Episode.heading`); a *swing* is a foot's time off the ground that
  ends in a touchdown (as the gait counts them). Angles are geometric — between segment
  axes in DART's world transforms, or a hinge's rotation magnitude — never depending on
  the sign conventions of joint axes:

  - ``knee_flexion_deg``: per swing, the peak rotation of the shin relative to the thigh
    from rest (a hinge: the magnitude of its angle, whatever its axis' sign), mean over the
    swings of legs with a knee;
  - ``arm_swing_deg``: per arm, the range (max − min) of the upper arm's pitch — its angle
    out of the frontal plane of the segment it hangs from, + forward — mean over arms;
  - ``arm_hang_deg``: the angle between the upper arm (shoulder joint → its centre of
    mass) and the down axis of the segment it hangs from: 90 T-pose, 0 along the trunk;
    mean over steps and arms;
  - ``stride_m``: per touchdown, how far the foot moved since its previous one (the first
    from where it stood) along the facing; ``cadence_hz``: touchdowns per upright second;
    ``step_width_m``: per touchdown, the foot's sideways distance (across the facing) from
    its mirror-image foot; ``foot_clearance_m``: per swing, the foot's peak centre-of-mass
    height above its height standing at rest (the ground is flat); each a mean;
  - ``trunk_lean_deg``: the torso's rest-vertical axis from the vertical, in the plane of
    the facing, + forward; mean over steps;
  - ``lateral_m``: the centre of mass's sideways (world +y, left of the initial facing)
    displacement; ``heading_deg``: the facing's turn, + counter-clockwise seen from above
    (left), unwrapped step by step; ``speed_mps``: ``forward_m / upright_s``.

  ``None`` where the body has no feet (stride, cadence, step width, clearance, knee), no
  knee, no arm or no pair of mirror-image feet (step width), and for a mean over nothing
  (no touchdown, no swing of a knee's leg, no upright step).

:class:`Tracker` is fed one :class:`~sim.episode.Episode` step at a time (the COM, a
contact lookup per foot; with the style, DART's raw reads: the generalised coordinates, the
torso's world transform, the upper arms' COMs, a swinging foot's COM — the arithmetic is
done once, in :meth:`Tracker.result`, which gives the plain-data :class:`Measurements`).
``tests/benchmarks/bench_style.py`` times it in the walker's hot loop.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from .anatomy import find_anatomy
from .episode import Episode
from .frames import to_world

DROP_HEIGHT = 0.75  # §7.1.4: below 75 % of standing height the body has fallen
MIN_SWING_S = 0.04  # s off the ground before a contact counts as a touchdown (a quick step swings ~0.25 s)


@dataclass(frozen=True)
class Gait:
    touchdowns: dict[str, int]  # foot segment id (as text, a JSON key) -> touchdowns
    cadence_hz: float  # touchdowns of all feet per upright second
    mean_stride_m: float
    airborne_fraction: float  # of upright control steps with no foot on the ground

    def to_dict(self) -> dict:
        return {
            "touchdowns": dict(self.touchdowns),
            "cadence_hz": self.cadence_hz,
            "mean_stride_m": self.mean_stride_m,
            "airborne_fraction": self.airborne_fraction,
        }

    @classmethod
    def from_dict(cls, d: dict | None) -> "Gait | None":
        if d is None:
            return None
        return cls({str(k): int(v) for k, v in d["touchdowns"].items()}, float(d["cadence_hz"]),
                   float(d["mean_stride_m"]), float(d["airborne_fraction"]))


@dataclass(frozen=True)
class Style:
    """How an episode moved (see the module docstring); None: not measurable on this body."""

    knee_flexion_deg: float | None
    arm_swing_deg: float | None
    arm_hang_deg: float | None
    stride_m: float | None
    cadence_hz: float | None
    step_width_m: float | None
    trunk_lean_deg: float | None
    foot_clearance_m: float | None
    lateral_m: float | None
    heading_deg: float | None
    speed_mps: float | None

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict | None) -> "Style | None":
        """From stored JSON: keys it does not know (a newer store) are left out, missing ones None."""
        if d is None:
            return None
        return cls(**{k: None if d.get(k) is None else float(d[k]) for k in STYLE_KEYS})


STYLE_KEYS = tuple(Style.__dataclass_fields__)


def mean_style(styles) -> dict | None:
    """Per key, the mean of the styles' values that are not None (None where none is);
    None for no style at all."""
    styles = [s for s in styles if s is not None]
    if not styles:
        return None
    out = {}
    for k in STYLE_KEYS:
        v = [getattr(s, k) for s in styles if getattr(s, k) is not None]
        out[k] = sum(v) / len(v) if v else None
    return out


@dataclass(frozen=True)
class Measurements:
    upright_s: float
    forward_m: float
    gait: Gait | None
    style: Style | None = None  # None from a Tracker told not to measure it

    def to_dict(self) -> dict:
        return {"upright_s": self.upright_s, "forward_m": self.forward_m,
                "gait": None if self.gait is None else self.gait.to_dict(),
                "style": None if self.style is None else self.style.to_dict()}


def _facing(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(x, y) of the base's x axis R e_x for its rotation vectors ``w`` (..., 3): the free
    root's rotation coordinates are its exponential map (:meth:`Episode.base_rotation`),
    R e_x by Rodrigues' formula."""
    t2 = np.einsum("...i,...i", w, w)
    t = np.sqrt(t2)
    small = t < 1e-12
    t, t2 = np.where(small, 1.0, t), np.where(small, 1.0, t2)
    c = 1.0 - np.cos(t)
    fx = 1.0 - c * (w[..., 1] ** 2 + w[..., 2] ** 2) / t2
    fy = np.sin(t) * w[..., 2] / t + c * w[..., 0] * w[..., 1] / t2
    return np.where(small, 1.0, fx), np.where(small, 0.0, fy)


class Tracker:
    """Accumulates :class:`Measurements` over one episode; :meth:`reset` after the
    episode's own reset, :meth:`observe` after every control step. ``style=False`` leaves
    the style out (for stand-ins of an episode without a DART world).

    Per upright step the style keeps DART's raw reads (the generalised coordinates, the
    torso's world transform, the upper arms' centres of mass: fresh arrays, kept by
    reference) and :meth:`result` does the arithmetic on all steps at once with numpy: in
    the hot loop a step costs the reads, not the trigonometry."""

    def __init__(self, episode: Episode, style: bool = True):
        self.ep = episode
        self.n_feet = len(episode.feet)
        self._min_air = max(1, round(MIN_SWING_S / episode.settings.control_dt))
        self._style = style
        if style:
            self._init_style()
        self.reset()

    def _init_style(self) -> None:
        ep, body, bw = self.ep, self.ep.body, self.ep.bw
        an = find_anatomy(body)
        node = {s: n for s, n in zip(body.order, bw.body_nodes)}
        unit = ep.settings.unit_length
        starts = np.cumsum([0] + [j.dof for j in body.joints])
        # per foot: DART coordinate of its knee (or -1), index of its mirror-image foot (or -1)
        self._knee_q = [int(bw.dof_index[starts[leg.knee]]) if leg.knee is not None else -1 for leg in an.legs]
        self._partner = [body.feet.index(leg.partner) if leg.partner is not None else -1 for leg in an.legs]
        # the segments whose world transform is read each step: the torso first, then the arms' parents
        frames = [an.torso] + sorted({a.parent for a in an.arms} - {an.torso})
        self._frames = [node[f].getTransform for f in frames]  # the world's (cheaper than getWorldTransform)
        self._arm_com = [node[a.upper].getCOM for a in an.arms]
        self._arm_frame = [frames.index(a.parent) for a in an.arms]
        # per arm: the shoulder in its parent's frame (m), and the length of the upper arm's
        # axis, shoulder → its COM (rigid in the upper arm: of constant length)
        self._shoulder = [to_world(body.joints[a.shoulder].position) * unit for a in an.arms]
        self._arm_len = [float(np.linalg.norm(body.segment(a.upper).position)) * unit for a in an.arms]
        self._skel_q = bw.skeleton.getPositions
        self.anatomy = an

    def reset(self) -> None:
        ep = self.ep
        com = ep.com()
        self._x0 = float(com[0])
        self.upright = True
        self.forward = 0.0
        self.upright_steps = 0
        self.airborne_steps = 0
        self.touchdowns = [0] * self.n_feet
        self.stride_sum = 0.0
        self._air = [0] * self.n_feet  # consecutive steps off the ground, per foot
        self._last_xy = [tuple(ep.foot_com(k)[:2]) for k in range(self.n_feet)]
        if not self._style:
            return
        self._y0 = float(com[1])
        self._com = com  # the last upright step's
        self._qs: list = []  # per upright step: the generalised coordinates
        self._tfs: list = [[] for _ in self._frames]  # per frame, per upright step: its world transform
        self._coms: list = [[] for _ in self._arm_com]  # per arm, per upright step: its upper arm's COM
        self._rest_z = [float(ep.foot_com(k)[2]) for k in range(self.n_feet)]
        self._peak_z = [-math.inf] * self.n_feet  # in the current swing
        self._peak_knee = [0.0] * self.n_feet
        self.progress_sum = 0.0  # strides along the facing
        self.width_sum, self.widths = 0.0, 0
        self.clearance_sum = 0.0
        self.knee_sum, self.knee_swings = 0.0, 0

    def observe(self) -> None:
        if not self.upright:
            return
        ep = self.ep
        if ep.height < DROP_HEIGHT:
            self.upright = False
            return
        self.upright_steps += 1
        com = ep.com()
        self.forward = float(com[0]) - self._x0
        style = self._style
        if style:
            self._com = com
            q = self._skel_q()
            self._qs.append(q)
            for rows, tf in zip(self._tfs, self._frames):
                rows.append(tf())  # an Isometry3 copy: turned into a matrix in result()
            for rows, c in zip(self._coms, self._arm_com):
                rows.append(c())
        if not self.n_feet:
            return
        down = ep.feet_down()
        if not any(down):
            self.airborne_steps += 1
        air = self._air
        for k, d in enumerate(down):
            if not d:
                air[k] += 1
                if style:  # the swing's peaks: foot height, knee angle
                    z = float(ep.foot_com(k)[2])
                    if z > self._peak_z[k]:
                        self._peak_z[k] = z
                    i = self._knee_q[k]
                    if i >= 0:
                        a = abs(float(q[i]))
                        if a > self._peak_knee[k]:
                            self._peak_knee[k] = a
                continue
            if air[k] >= self._min_air:  # back on the ground after a swing: a touchdown
                p = ep.foot_com(k)
                x0, y0 = self._last_xy[k]
                self.stride_sum += math.hypot(p[0] - x0, p[1] - y0)
                self._last_xy[k] = (p[0], p[1])
                self.touchdowns[k] += 1
                if style:
                    self._touchdown(k, p, x0, y0, q)
            if style:
                self._peak_z[k] = -math.inf
                self._peak_knee[k] = 0.0
            air[k] = 0

    def _touchdown(self, k: int, p, x0: float, y0: float, q) -> None:
        fx, fy = (float(v) for v in _facing(q[:3]))
        n = math.hypot(fx, fy)
        fx, fy = (fx / n, fy / n) if n > 1e-9 else (1.0, 0.0)
        self.progress_sum += float((p[0] - x0) * fx + (p[1] - y0) * fy)
        self.clearance_sum += self._peak_z[k] - self._rest_z[k]
        j = self._partner[k]
        if j >= 0:
            o = self.ep.foot_com(j)
            self.width_sum += abs(float(-(p[0] - o[0]) * fy + (p[1] - o[1]) * fx))
            self.widths += 1
        if self._knee_q[k] >= 0:
            self.knee_sum += self._peak_knee[k]
            self.knee_swings += 1

    def result(self) -> Measurements:
        ep = self.ep
        upright_s = self.upright_steps * ep.settings.control_dt
        gait = None
        if self.n_feet:
            total = sum(self.touchdowns)
            gait = Gait(
                touchdowns={str(f): int(n) for f, n in zip(ep.feet, self.touchdowns)},
                cadence_hz=total / upright_s if upright_s > 0 else 0.0,
                mean_stride_m=self.stride_sum / total if total else 0.0,
                airborne_fraction=self.airborne_steps / self.upright_steps if self.upright_steps else 0.0,
            )
        style = self._style_result(gait, upright_s) if self._style else None
        return Measurements(float(upright_s), self.forward, gait, style)

    def _style_result(self, gait: Gait | None, upright_s: float) -> Style:
        n = len(self._qs)
        total = sum(self.touchdowns)
        lean = hang = swing = None
        heading = 0.0
        if n:
            fx, fy = _facing(np.array(self._qs)[:, :3])
            yaw = np.arctan2(fy, fx)
            faced = np.hypot(fx, fy) > 1e-9
            if not faced.all():  # a base pointing straight up or down has no facing: it keeps its last one
                last = np.maximum.accumulate(np.where(faced, np.arange(n), -1))
                yaw = np.where(last >= 0, yaw[np.maximum(last, 0)], 0.0)
            fx, fy = np.cos(yaw), np.sin(yaw)  # unit, on the ground
            heading = float(np.unwrap(np.concatenate([[0.0], yaw]))[-1])  # from the rest pose's 0
            tfs = [np.array([t.matrix() for t in rows]) for rows in self._tfs]  # (n, 4, 4) each
            up = tfs[0][:, :3, 2]  # the torso's rest-vertical axis
            lean = float(np.degrees(np.arctan2(up[:, 0] * fx + up[:, 1] * fy, up[:, 2]).mean()))
            if self._coms:
                hangs, swings = [], []
                for rows, f, s, length in zip(self._coms, self._arm_frame, self._shoulder, self._arm_len):
                    m = tfs[f]
                    # the upper arm's axis: from the shoulder joint (fixed in its parent) to its COM
                    v = (np.array(rows) - m[:, :3, 3] - m[:, :3, :3] @ s) / length
                    down = -np.einsum("ij,ij->i", v, m[:, :3, 2])  # cosine to the parent's down axis
                    fwd = np.einsum("ij,ij->i", v, m[:, :3, 0])  # sine of the angle out of its frontal plane
                    hangs.append(np.arccos(np.clip(down, -1.0, 1.0)).mean())
                    pitch = np.arcsin(np.clip(fwd, -1.0, 1.0))
                    swings.append(pitch.max() - pitch.min())
                hang = float(np.degrees(np.mean(hangs)))
                swing = float(np.degrees(np.mean(swings)))
        return Style(
            knee_flexion_deg=math.degrees(self.knee_sum / self.knee_swings) if self.knee_swings else None,
            arm_swing_deg=swing,
            arm_hang_deg=hang,
            stride_m=self.progress_sum / total if total else None,
            cadence_hz=None if gait is None else gait.cadence_hz,
            step_width_m=self.width_sum / self.widths if self.widths else None,
            trunk_lean_deg=lean,
            foot_clearance_m=self.clearance_sum / total if total else None,
            lateral_m=float(self._com[1]) - self._y0,
            heading_deg=math.degrees(heading),
            speed_mps=self.forward / upright_s if upright_s > 0 else None,
        )
