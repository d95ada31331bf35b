"""The five AI variants: what the network sees (§7.2.4, docs/design.md §4).

=============  ==============================================================  =========
id             input                                                           recurrent
=============  ==============================================================  =========
sin            weighted qualitative encoding of sin(2π t / period)             no
quant-vector   segment positions and velocities relative to the base, plain    yes
qual-vector    the same, weighted-qualitative encoded (§7.2.1–7.2.2)           yes
quant-joint    joint angles and angular velocities, plain                      yes
qual-joint     the same, weighted-qualitative encoded                          yes
=============  ==============================================================  =========

The recurrent variants also get the previous control step's output (the desired joint
velocities). Hidden and output layers are the same for all five (§7.2.4).

Encoding ranges come from the body and the settings, not from magic numbers:

* segment positions (world axes, relative to the base COM): ±R per axis, R = the body's
  extent (largest base-COM-to-corner distance at rest) in metres;
* segment velocities: ±R·ω_max (ω_max = the maximum joint speed), the speed of a point at
  distance R turning at full joint speed;
* joint angles: each DOF's own limits; joint velocities and outputs: ±ω_max.

The data are 3-vectors (a segment's position or velocity; a ball joint's three angles,
velocities or outputs) and scalars (a hinge's; the sin stimulus). Plain ("quant") inputs
map each range linearly onto [-1, 1]. Qualitative ("qual") 3-vectors use the spatial 3-D
encoding of §7.2.2 with (n+1)³ cells (or 3·(n+1) with ``encoding="components"``), scalars
the 1-D encoding of §7.2.1 with n+1 cells. Input layout: all 3-vectors first (in the order
of :meth:`Variant.describe`), then all scalars. Everything is gathered into one buffer
and encoded by at most two encoders per step (the hot loop, a few tens of µs).
"""

from __future__ import annotations

import math

import numpy as np

from evolution.controllers.encoding import MixedQualEncoder, QualEncoder
from evolution.controllers.limits import joint_limits
from evolution.settings import THESIS_VARIANTS, ControllerSettings
from sim.body import Body, JointType
from sim.episode import Episode
from sim.settings import PhysicsSettings


class Variant:
    """Builds the network input of one variant for one body (docs/design.md §4)."""

    def __init__(
        self,
        variant_id: str,
        body: Body,
        physics: PhysicsSettings | None = None,
        cs: ControllerSettings | None = None,
    ):
        if variant_id not in THESIS_VARIANTS:
            raise ValueError(f"unknown variant {variant_id!r}; choose one of {', '.join(THESIS_VARIANTS)}")
        physics = physics or PhysicsSettings()
        cs = cs or ControllerSettings()
        self.id = variant_id
        self.recurrent = variant_id != "sin"
        self.qual = variant_id.startswith("qual") or variant_id == "sin"
        self._omega = 2.0 * math.pi / cs.sin_period
        w = physics.max_joint_speed
        dof = body.dof

        starts = np.cumsum([0] + [j.dof for j in body.joints])[:-1]
        ball = [int(s) for s, j in zip(starts, body.joints) if j.type == JointType.BALL]
        self._ball_idx = (np.array(ball, dtype=np.intp)[:, None] + np.arange(3)).reshape(-1, 3)
        self._hinge_idx = np.array([int(s) for s, j in zip(starts, body.joints) if j.type == JointType.HINGE],
                                   dtype=np.intp)
        nb, nh = len(self._ball_idx), len(self._hinge_idx)

        vec_lo, vec_hi, sc_lo, sc_hi = [], [], [], []
        self._parts: list[tuple[str, str, int]] = []  # (name, "vectors"|"scalars", count)
        self._sources = []  # callables filling the raw buffers

        def vectors(name, lo, hi):
            vec_lo.append(lo)
            vec_hi.append(hi)
            self._parts.append((name, "vectors", len(lo)))

        def scalars(name, lo, hi):
            sc_lo.append(lo)
            sc_hi.append(hi)
            self._parts.append((name, "scalars", len(lo)))

        per_dof = []  # (name, lo (dof,), hi (dof,)) for joint-space data
        if variant_id == "sin":
            scalars("sin stimulus", np.array([-1.0]), np.array([1.0]))
        elif variant_id.endswith("vector"):
            r = body.extent * physics.unit_length
            n_seg = len(body.segments) - 1
            vectors("segment positions", np.full((n_seg, 3), -r), np.full((n_seg, 3), r))
            vectors("segment velocities", np.full((n_seg, 3), -r * w), np.full((n_seg, 3), r * w))
        else:
            lo, hi = joint_limits(body)
            per_dof.append(("joint angles", lo, hi))
            per_dof.append(("joint velocities", np.full(dof, -w), np.full(dof, w)))
        if self.recurrent:
            per_dof.append(("previous output", np.full(dof, -w), np.full(dof, w)))
        for name, lo, hi in per_dof:
            if nb:
                vectors(f"{name} (ball joints)", lo[self._ball_idx], hi[self._ball_idx])
        for name, lo, hi in per_dof:
            if nh:
                scalars(f"{name} (hinges)", lo[self._hinge_idx], hi[self._hinge_idx])
        self._per_dof = [name for name, _, _ in per_dof]

        self._vlo = np.concatenate(vec_lo) if vec_lo else np.zeros((0, 3))
        self._vhi = np.concatenate(vec_hi) if vec_hi else np.zeros((0, 3))
        self._slo = np.concatenate(sc_lo) if sc_lo else np.zeros(0)
        self._shi = np.concatenate(sc_hi) if sc_hi else np.zeros(0)
        self._vec = np.zeros_like(self._vlo)
        self._sc = np.zeros_like(self._slo)
        self._dofbuf = np.zeros(dof)

        # where each source writes in the raw buffers
        self._vec_at: dict[str, slice] = {}
        self._sc_at: dict[str, slice] = {}
        v0 = s0 = 0
        for name, kind, count in self._parts:
            if kind == "vectors":
                self._vec_at[name] = slice(v0, v0 + count)
                v0 += count
            else:
                self._sc_at[name] = slice(s0, s0 + count)
                s0 += count

        self._venc = self._senc = None
        self._step = 0
        if variant_id == "sin":  # one scalar with its own n; its encoding per step, tabulated
            self._senc = QualEncoder(self._slo, self._shi, cs.sin_subdivisions, "scalar")
            self._vsize, self._ssize = 0, self._senc.size
            t = np.arange(physics.episode_steps + 1) * physics.control_dt
            self._sin_table = np.array([self._senc.encode(np.array([math.sin(self._omega * x)])) for x in t])
        elif self.qual:  # vectors and scalars in one pass, sharing n
            self._venc = MixedQualEncoder(self._vlo, self._vhi, self._slo, self._shi, cs.subdivisions, cs.encoding)
            self._vec = self._venc.vectors  # the raw buffers are the encoder's own
            self._sc = self._venc.scalars
            self._vsize = self._venc.vector_size
            self._ssize = self._venc.size - self._vsize
        else:
            lo = np.concatenate([self._vlo.reshape(-1), self._slo])
            hi = np.concatenate([self._vhi.reshape(-1), self._shi])
            self._mid = (lo + hi) / 2.0
            self._inv = 2.0 / (hi - lo)
            self._vsize = self._vlo.size
            self._ssize = self._slo.size
            self._raw = np.zeros(self._vsize + self._ssize)
            self._vec = self._raw[: self._vsize].reshape(-1, 3)  # sources write straight into it
            self._sc = self._raw[self._vsize :]
        self.size = self._vsize + self._ssize

        # per-DOF data: the views of the raw buffers its ball and hinge parts go to
        self._targets = {
            name: (
                self._vec[self._vec_at[f"{name} (ball joints)"]] if nb else None,
                self._sc[self._sc_at[f"{name} (hinges)"]] if nh else None,
            )
            for name in self._per_dof
        }
        if variant_id.endswith("vector"):
            sp, sv = self._vec_at["segment positions"], self._vec_at["segment velocities"]
            self._pos = self._vec[sp]
            self._vel = self._vec[sv]

    # ---- the hot path ---------------------------------------------------------------
    def _scatter(self, targets, x: np.ndarray) -> None:
        ball, hinge = targets
        if ball is not None:
            np.take(x, self._ball_idx, out=ball)
        if hinge is not None:
            np.take(x, self._hinge_idx, out=hinge)

    def read(self, ep: Episode, prev: np.ndarray) -> None:
        """Gather this step's raw data (the episode's state, the previous output)."""
        vid = self.id
        if vid == "sin":
            self._step = ep.steps
            self._sc[0] = math.sin(self._omega * ep.time)
        elif vid.endswith("vector"):
            ep.segment_positions(self._pos)
            ep.segment_velocities(self._vel)
        else:
            t = self._targets
            self._scatter(t["joint angles"], ep.joint_angles(self._dofbuf))
            self._scatter(t["joint velocities"], ep.joint_velocities(self._dofbuf))
        if self.recurrent:
            self._scatter(self._targets["previous output"], prev)

    def encode(self, out: np.ndarray) -> np.ndarray:
        """Encode the gathered data into the network input ``out`` (length ``size``)."""
        if self._venc is not None:
            self._venc.encode(out)
        elif self._senc is not None:
            if self._step < len(self._sin_table):
                np.copyto(out, self._sin_table[self._step])
            else:  # beyond the settings' episode length (simulate --seconds)
                self._senc.encode(self._sc, out)
        else:
            np.subtract(self._raw, self._mid, out=out)
            np.multiply(out, self._inv, out=out)
        return out

    def build(self, ep: Episode, prev: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Write the input for the episode's current state into ``out`` (length ``size``)."""
        self.read(ep, prev)
        return self.encode(out)

    # ---- description ----------------------------------------------------------------
    def describe(self) -> list[dict]:
        """The input's parts in layout order: name, kind, count, inputs."""
        out = []
        per_vec = self._vsize // max(len(self._vlo), 1) if self.qual else 3
        per_sc = self._ssize // max(len(self._slo), 1) if self.qual else 1
        for name, kind, count in self._parts:
            out.append({"name": name, "kind": kind, "count": count,
                        "inputs": count * (per_vec if kind == "vectors" else per_sc)})
        return out
