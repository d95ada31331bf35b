"""The force-animation hybrid (§8.6.4): a periodic target posture with balance reflexes.

The thesis closes (§8.6.4) by recommending a *force animation* — a precomputed periodic
motion — that the AI learns to adapt. Variant ``cpg`` is that animation, evolved:

* a target angle per DOF, ``offset + amplitude · sin(2π f t + phase)``, one shared
  frequency f; the genome holds each oscillator in Cartesian form
  ``offset + a·sin(2π f t) + b·cos(2π f t)`` (amplitude = √(a² + b²), phase =
  atan2(b, a)), which is the same set of motions without the (amplitude, phase)
  redundancy a search dislikes. Left and right are mirror images half a period apart:
  for a mirror pair (:mod:`sim.symmetry`) with sign convention s, the left target is
  ``s · (offset − a·sin − b·cos)`` of the right one's genes. A DOF on the sagittal
  plane obeys the same rule with itself: a symmetric one (pitch, s = +1) may only move
  at 2f (``offset + a·sin 4πft + b·cos 4πft``), an antisymmetric one (roll, yaw, s = −1)
  only at f and about 0 (``a·sin + b·cos``, no offset). Unpaired DOFs of an asymmetric
  body get a free oscillator at f;
* every DOF oscillates, in three gene groups (:data:`GROUPS`): ``legs`` — the joints on
  the paths from the base to the feet and the joints of the base segment itself (the
  humanoid's waist → pelvis and waist → lower chest); ``trunk`` — the other DOFs on the
  sagittal plane (chest, neck); ``arms`` — every other mirror pair (shoulders, elbows).
  Each group has its own unit (rad per gene unit) and initial spread, so that the first
  population holds visibly different postures and arm swings while its legs stay close to
  a stance that stands (measured in the README);
* one *turn* gene breaks the mirror symmetry (a symmetric gait cannot turn): it adds an
  antisymmetric offset to the legs' yaw DOFs (rest axis within 30° of vertical), so a
  positive value turns the walker to its left;
* balance reflexes shift the targets of the legs' hip and ankle joints in proportion to
  eight measured features, each gain evolved: ankle pitch ← the horizontal offset and
  velocity of the centre of mass relative to the feet (forward), hip pitch ← the trunk's
  (the base segment's) pitch and pitch rate, hip roll ← its roll and roll rate, ankle
  roll ← the COM's lateral offset and velocity. A leg's *hip* is the first joint on its
  path not shared with another foot's path, its *ankle* the joint of the foot; pitch and
  roll DOFs are those whose rest axis lies within 30° of the lateral / forward axis. A
  symmetric feature (forward offset, pitch) moves mirrored DOFs as mirror images, an
  antisymmetric one (lateral offset, roll) as opposite ones;
* a *swing* flexes each leg while its foot is off the ground (the swing/stance phases of
  SIMBICON-style gait controllers; docs/design.md §4): for the first T_s seconds after the
  foot leaves the ground its knee's target (the leg's knee, :mod:`sim.anatomy`) adds
  ``K · sin(π τ / T_s)``, τ the time since lift-off, towards the knee's larger range
  (flexion), and its hip's pitch target adds the mirrored ``H · sin(π τ / T_s)``: the knee
  bends early in the swing and is straight again before the foot lands, so the stance leg
  never buckles. A symmetric oscillator cannot do this (a knee that bends at a fixed phase
  bends in stance as often as in swing): with the knee taste in the fitness, walking knees
  reached 9.4° in 28 generations without the swing genes and 14.7° in 25 with them
  (README "Steering");
* *foot placement* moves each swinging leg's hip while its foot is off the ground, SIMBICON's
  balance feedback (Yin, Loken and van de Panne 2007: θ = θ₀ + c_d·d + c_v·v; docs/design.md
  §4): the hip's pitch target adds ``c_d·d_fwd + c_v·(v_fwd − v_ref)`` and its roll target
  the antisymmetric ``c_d'·d_lat + c_v'·v_lat``, d the centre of mass's horizontal offset from
  the feet on the ground (relative to that offset at rest), v its velocity, in the facing's
  frame, v_ref an evolved reference speed: a walker shoved backwards steps back under its
  falling body instead of tipping over its ankles. Zero-shot on the bundled walker (which
  never had it) c_v = 0.2 rad per m/s about v_ref = 0.5 m/s took its survival of a 0.6 m/s
  backward push from 0 to 9 of 10 trials while it still walked 10 s (README "Walking:
  robustness");
* the targets are clipped to the joint limits and driven through the velocity servos:
  ``v = k · (target − angle)``, k the evolved servo gain.

With every gene 0 (amplitudes 0, offsets at rest, no reflexes, no turn, no swing, no placement,
k = 10/s) this *is*
the ``hold`` controller, bit for bit: evolution starts from a body that stands.

Genome (gene units chosen so that 1 is a large but plausible value; the initial
population spreads :data:`CPG_INIT_SIGMA` around 0):

====================  ==============================================  ===============
genes                 meaning                                         1 unit
====================  ==============================================  ===============
0                     frequency f = f₀ · exp(0.3 g)                   ×1.35
1                     servo gain k = 10/s · exp(0.5 g)                ×1.65
2 …                   ``legs`` oscillators: (offset, a, b) per right/ 0.1 rad
                      central-symmetric/unpaired DOF, (a, b) per
                      central-antisymmetric DOF, in DOF order
next 8                reflex gains, in :data:`REFLEXES` order         see the table
then                  ``trunk`` oscillators, likewise                 0.1 rad
then                  ``arms`` oscillators, likewise                  0.3 rad
then                  turn: yaw offset of the legs, antisymmetric     0.05 rad
next 3                swing: knee flexion K, hip pitch H, duration    1 rad, 0.3 rad,
                      T_s = 0.15 s · exp(0.5 g)                       ×1.65
last 5                placement: c_d, c_v (hip pitch ← COM forward    1 rad/m, 0.2 rad
                      offset, velocity), c_d', c_v' (hip roll ←       per m/s, 1, 0.2,
                      lateral), reference speed v_ref                 0.5 m/s
====================  ==============================================  ===============

The genomes of the earlier layouts (legs and reflexes only; then without the swing genes;
then without the placement genes) are this genome's prefixes: :meth:`CpgLayout.extend` pads them with zeros (the same motion).

Variant ``hybrid`` (:class:`HybridController`) is the same plus a network of the thesis'
kind (§7.2; input variant ``ControllerSettings.hybrid_input``) whose output, scaled by
``hybrid_correction``, is *added* to the servo commands: the animation walks, the
network may learn to adapt it (the thesis' "hybrid approach"). Its genome is the cpg
genome followed by the network's; an all-zero network outputs exactly 0, so with zero
correction the hybrid is the cpg controller.

One module although long: the layout (:class:`CpgLayout`, which gene drives which DOF) and the
controllers that read it implement the one genome table above and change together.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from evolution.controllers.limits import joint_limits
from evolution.settings import ControllerSettings
from sim.anatomy import find_anatomy
from sim.body import Body, JointType
from sim.controllers import HOLD_GAIN
from sim.episode import Episode
from sim.settings import PhysicsSettings
from sim.symmetry import Symmetry, find_symmetry
from sim.world import dof_axes

CPG_INIT_SIGMA = 0.3  # initial spread of the cpg genes around 0 (hold), gene units
OSC_UNIT = 0.1  # rad per gene unit of a leg oscillator's offset and coefficients


@dataclass(frozen=True)
class Group:
    """A group of oscillators: its unit and its initial spread relative to CPG_INIT_SIGMA."""

    unit: float  # rad per gene unit of offset and coefficients
    offset_scale: float  # relative initial spread of the offsets
    swing_scale: float  # relative initial spread of the coefficients a, b


#: the legs, reflexes, frequency and gain spread narrowly (most of generation 0 stands 3 s),
#: trunk and arms widely (visibly different postures): measured by
#: ``tests/benchmarks/bench_gen0_styles.py``, figures in the README
GROUPS = {"legs": Group(OSC_UNIT, 0.35, 0.35), "knees": Group(0.5, 0.2, 0.2), "trunk": Group(0.1, 1.0, 1.0),
          "arms": Group(0.4, 1.5, 1.2)}
TURN_UNIT = 0.05  # rad of antisymmetric leg-yaw offset per gene unit
TURN_SCALE = 1.0  # relative initial spread of the turn gene
SWING_UNITS = (1.0, 0.3)  # rad per gene unit of the swing's knee flexion K and hip pitch H
SWING_T0 = 0.15  # s: the swing's flexion lasts T_s = SWING_T0 exp(SWING_T_UNIT g)
SWING_T_UNIT = 0.5
SWING_SCALE = 0.3  # relative initial spread of the swing genes (README "Generation 0"; 1.0 slowed time-to-walk)
PLACE_UNITS = (1.0, 0.2, 1.0, 0.2, 0.5)  # placement: rad per m, rad per m/s (pitch; roll likewise), v_ref m/s
PLACE_SCALE = 0.5  # relative initial spread of the placement genes
REFLEX_SCALE = 0.5  # relative initial spread of the reflex gains
BASE_SCALE = 0.5  # relative initial spread of the frequency and servo-gain genes
FREQ_UNIT = 0.3  # f = f0 exp(FREQ_UNIT g)
GAIN_UNIT = 0.5  # k = HOLD_GAIN exp(GAIN_UNIT g)
AXIS_COS = math.cos(math.radians(30.0))  # a "pitch" axis is within 30° of the lateral axis

FEATURES = ("com_dx", "com_dvx", "com_dy", "com_dvy", "pitch", "pitch_rate", "roll", "roll_rate")
PARITY = {"com_dx": 1, "com_dvx": 1, "pitch": 1, "pitch_rate": 1,
          "com_dy": -1, "com_dvy": -1, "roll": -1, "roll_rate": -1}

#: (name, joint role, DOF role, feature, gain per gene unit)
REFLEXES = (
    ("ankle pitch ← COM forward offset", "ankle", "pitch", "com_dx", 2.0),  # rad per m
    ("ankle pitch ← COM forward velocity", "ankle", "pitch", "com_dvx", 0.5),  # rad per m/s
    ("hip pitch ← trunk pitch", "hip", "pitch", "pitch", 1.0),  # rad per rad
    ("hip pitch ← trunk pitch rate", "hip", "pitch", "pitch_rate", 0.2),  # rad per rad/s
    ("hip roll ← trunk roll", "hip", "roll", "roll", 1.0),
    ("hip roll ← trunk roll rate", "hip", "roll", "roll_rate", 0.2),
    ("ankle roll ← COM lateral offset", "ankle", "roll", "com_dy", 2.0),
    ("ankle roll ← COM lateral velocity", "ankle", "roll", "com_dvy", 0.5),
)


@dataclass(frozen=True)
class Oscillator:
    """One oscillator's genes and the DOFs it drives."""

    kind: str  # "pair", "symmetric", "antisymmetric", "unpaired"
    dof: int  # the right (or only) DOF
    left: int  # the mirrored DOF of a pair, else -1
    sign: float  # the pair's sign convention (1 otherwise)
    genes: tuple[int, ...]  # (offset, a, b) or (a, b)
    group: str = "legs"  # a key of GROUPS


def leg_chains(body: Body) -> list[list[int]]:
    """For each foot, the joints (indices into body.joints) from the base down to it."""
    index = {j.child: k for k, j in enumerate(body.joints)}
    chains = []
    for f in body.feet:
        chain, s = [], f
        while s != body.base:
            k = index[s]
            chain.append(k)
            s = body.joints[k].parent
        chains.append(chain[::-1])
    return chains


class CpgLayout:
    """Where each gene of the cpg genome is and what it drives, for one body."""

    def __init__(self, body: Body, symmetry: Symmetry | None = None):
        self.body = body
        sym = symmetry or find_symmetry(body, shapes=False)  # a motion mirrors by its joints
        self.symmetry = sym
        chains = leg_chains(body)
        joints = sorted({k for c in chains for k in c} | {k for k, j in enumerate(body.joints) if j.parent == body.base})
        legs = {i for k in joints for i in sym.joint_dofs[k]}
        legs |= {sym.dof_partner[i] for i in legs if sym.dof_partner[i] >= 0}
        self.lefts = {l for _, l, _ in sym.dof_pairs}
        self.oscillators: list[Oscillator] = []
        knees = {i for k in joints if body.joints[k].type == JointType.HINGE for i in sym.joint_dofs[k]}
        g = self._add_oscillators(sorted(legs), "legs", 2, knees)
        self.legacy_length = None  # set below: the legs-and-reflexes genome's length
        # reflexes: per leg, its hip and ankle joints' pitch / roll DOFs
        shared = {k for a, ca in enumerate(chains) for b, cb in enumerate(chains) if a != b for k in set(ca) & set(cb)}
        hips = [next((k for k in c if k not in shared), None) for c in chains]  # per foot, or None
        roles = [{"hip": h, "ankle": c[-1]} for h, c in zip(hips, chains) if h is not None]
        self.n_reflex = len(REFLEXES) if roles else 0
        self.reflex_genes = tuple(range(g, g + self.n_reflex))
        g += self.n_reflex
        self.legacy_length = g
        rest = [i for i in range(body.dof) if i not in legs]
        g = self._add_oscillators([i for i in rest if sym.dof_partner[i] == i], "trunk", g)
        g = self._add_oscillators([i for i in rest if sym.dof_partner[i] != i], "arms", g)
        # the turn gene: the legs' yaw DOFs (right / unpaired +1, left −s: antisymmetric)
        yaw = {}
        for role in roles:
            for jrole in ("hip", "ankle"):
                i = self.role_dof(role[jrole], "yaw")
                if i is not None:
                    yaw[i] = 1.0
        for i in list(yaw):
            if i in self.lefts:
                yaw[i] = -sym.dof_sign[i]
        self.turn_dofs = np.array(sorted(yaw), dtype=np.intp)
        self.turn_signs = np.array([yaw[i] for i in sorted(yaw)])
        self.turn_gene = g if len(yaw) else None
        g += 1 if len(yaw) else 0
        self.turn_length = g  # the genome's length before the swing genes
        side = {l: s for _, l, s in sym.dof_pairs}  # a left DOF -> its pair's sign convention
        self._add_swing(hips, side, g)
        g += len(self.swing_genes)
        self.swing_length = g  # the genome's length before the placement genes
        self._add_placement(hips, side, g)
        self.length = g + len(self.place_genes)
        lefts = self.lefts
        entries: dict[int, np.ndarray] = {}
        for role in roles:
            for r, (_, jrole, drole, feat, unit) in enumerate(REFLEXES):
                i = self.role_dof(role[jrole], drole)
                if i is None:
                    continue
                parity = PARITY[feat]
                p, s = sym.dof_partner[i], sym.dof_sign[i]
                if p == i:  # on the plane: only a feature of the DOF's own parity
                    if s * parity < 0:
                        continue
                    coef = 1.0
                else:  # a right (or unpaired) DOF: +1; a left one mirrors its right partner's response
                    coef = side[i] * parity if i in lefts else 1.0
                row = entries.setdefault(i, np.zeros(len(REFLEXES)))
                row[r] = coef * unit
        self.reflex_dofs = np.array(sorted(entries), dtype=np.intp)
        self.reflex_matrix = (np.array([entries[i] for i in sorted(entries)]) if entries
                              else np.zeros((0, len(REFLEXES))))

    def _add_swing(self, hips: list[int | None], side: dict[int, float], g: int) -> None:
        """The swing genes and, per foot (body.feet order), its knee DOF and flexion sign and
        its hip's pitch DOF (``hips``: the reflexes' hip joint) and mirror sign (``side``: a left
        DOF's pair sign), -1 where the leg has none; no genes without a leg that has a knee or
        a hip pitch."""
        lo, hi = joint_limits(self.body)
        legs = {leg.foot: leg for leg in find_anatomy(self.body).legs}
        knee, ksign, hip, hsign = [], [], [], []
        for f, hj in zip(self.body.feet, hips):
            k = legs[f].knee
            i = self.symmetry.joint_dofs[k][0] if k is not None else -1
            knee.append(i)
            ksign.append(0.0 if i < 0 else (1.0 if hi[i] >= -lo[i] else -1.0))
            h = self.role_dof(hj, "pitch") if hj is not None else None
            hip.append(-1 if h is None else h)
            hsign.append(0.0 if h is None else (side[h] if h in self.lefts else 1.0))
        self.swing_knee, self.swing_knee_sign = np.array(knee, dtype=np.intp), np.array(ksign)
        self.swing_hip, self.swing_hip_sign = np.array(hip, dtype=np.intp), np.array(hsign)
        self.swing_dofs = np.array([i for i in knee + hip if i >= 0], dtype=np.intp)  # every DOF the swing moves
        self.swing_genes = (g, g + 1, g + 2) if len(self.swing_dofs) else ()

    def _add_placement(self, hips: list[int | None], side: dict[int, float], g: int) -> None:
        """The placement genes and, per foot, its hip's roll DOF and the antisymmetric sign of
        its response (a left DOF responds as its pair's sign × −1, the lateral offset's parity,
        as the reflexes do), -1 where the leg has none; the pitch is the swing's hip pitch. No
        genes without a leg that has a hip pitch or roll."""
        roll, rsign = [], []
        for hj in hips:
            r = self.role_dof(hj, "roll") if hj is not None else None
            roll.append(-1 if r is None else r)
            rsign.append(0.0 if r is None else (-side[r] if r in self.lefts else 1.0))
        self.place_roll, self.place_roll_sign = np.array(roll, dtype=np.intp), np.array(rsign)
        self.place_dofs = np.array(sorted({i for i in roll + self.swing_hip.tolist() if i >= 0}), dtype=np.intp)
        self.place_genes = tuple(range(g, g + len(PLACE_UNITS))) if len(self.place_dofs) else ()

    def _add_oscillators(self, dofs: list[int], group: str, g: int, knees: set[int] = frozenset()) -> int:
        """Oscillators for these DOFs (the right one of each pair), genes from g on; the
        ``knees`` among them (the legs' hinges) in their own group."""
        sym = self.symmetry
        for i in dofs:
            p, s = sym.dof_partner[i], sym.dof_sign[i]
            if i in self.lefts:
                continue
            grp = "knees" if i in knees else group
            if p == i and s < 0:
                self.oscillators.append(Oscillator("antisymmetric", i, -1, 1.0, (g, g + 1), grp))
                g += 2
                continue
            kind = "symmetric" if p == i else ("unpaired" if p < 0 else "pair")
            self.oscillators.append(Oscillator(kind, i, p if kind == "pair" else -1, s if kind == "pair" else 1.0,
                                               (g, g + 1, g + 2), grp))
            g += 3
        return g

    def gene_scale(self) -> np.ndarray:
        """Relative initial spread of each gene (:data:`GROUPS`; 1 for frequency, gain, reflexes)."""
        scale = np.ones(self.length)
        scale[:2] = BASE_SCALE
        scale[list(self.reflex_genes)] = REFLEX_SCALE
        for o in self.oscillators:
            grp = GROUPS[o.group]
            scale[list(o.genes[-2:])] = grp.swing_scale
            if len(o.genes) == 3:
                scale[o.genes[0]] = grp.offset_scale
        if self.turn_gene is not None:
            scale[self.turn_gene] = TURN_SCALE
        scale[list(self.swing_genes)] = SWING_SCALE
        scale[list(self.place_genes)] = PLACE_SCALE
        return scale

    def extend(self, genome: np.ndarray) -> np.ndarray:
        """A genome of an earlier layout padded with zeros: the same motion, bit for bit. One
        without the swing or the placement genes is this one's prefix; one of the legs-and-reflexes layout also
        has its knee genes rescaled to their unit (the ratio 0.1/0.5 = 0.2 is exact up to a
        power of two)."""
        n = genome.shape[0] if genome.ndim == 1 else -1
        if n not in self.earlier_lengths:
            return genome
        out = np.concatenate([genome, np.zeros(self.length - n)])
        if n == self.legacy_length:
            for o in self.oscillators:
                if o.group == "knees":
                    out[list(o.genes)] *= OSC_UNIT / GROUPS["knees"].unit
        return out

    @property
    def earlier_lengths(self) -> tuple[int, ...]:
        """The lengths of the earlier layouts' genomes that :meth:`extend` takes."""
        return tuple(dict.fromkeys(n for n in (self.legacy_length, self.turn_length, self.swing_length)
                                   if n != self.length))

    def role_dof(self, joint: int, role: str) -> int | None:
        """The joint's DOF whose rest axis is the lateral (pitch), forward (roll) or vertical (yaw) axis."""
        axes = dof_axes(self.body.joints[joint])
        comp = {"pitch": 1, "roll": 0, "yaw": 2}[role]
        best = int(np.argmax(np.abs(axes[:, comp])))
        if abs(axes[best, comp]) < AXIS_COS:
            return None
        return self.symmetry.joint_dofs[joint][best]

    def describe(self) -> list[dict]:
        """The genome layout, gene by gene range, for the README and the UI."""
        out = [{"genes": [0], "what": "frequency f = f0·exp(0.3 g)"},
               {"genes": [1], "what": "servo gain k = 10/s·exp(0.5 g)"}]
        for o in self.oscillators:
            names = "offset, a, b" if len(o.genes) == 3 else "a, b"
            what = {"pair": f"DOF {o.dof} and its mirror DOF {o.left} (sign {o.sign:+.0f}), half a period apart",
                    "symmetric": f"DOF {o.dof} on the sagittal plane, symmetric: at 2f",
                    "antisymmetric": f"DOF {o.dof} on the sagittal plane, antisymmetric: at f about 0",
                    "unpaired": f"DOF {o.dof}, no mirror image"}[o.kind]
            out.append({"genes": list(o.genes), "what": f"{o.group}: {names} ({GROUPS[o.group].unit} rad/unit): {what}"})
        for g, (name, *_rest, unit) in zip(self.reflex_genes, REFLEXES):
            out.append({"genes": [g], "what": f"reflex {name} ({unit}/unit)"})
        if self.turn_gene is not None:
            out.append({"genes": [self.turn_gene],
                        "what": f"turn: antisymmetric yaw offset of DOFs {self.turn_dofs.tolist()} ({TURN_UNIT} rad/unit)"})
        if self.swing_genes:
            k, h, t = self.swing_genes
            out += [{"genes": [k], "what": f"swing: knee flexion of DOFs {self.swing_knee.tolist()} while the foot is"
                                            f" off the ground ({SWING_UNITS[0]} rad/unit)"},
                    {"genes": [h], "what": f"swing: hip pitch of DOFs {self.swing_hip.tolist()}, mirrored"
                                            f" ({SWING_UNITS[1]} rad/unit)"},
                    {"genes": [t], "what": f"swing: duration T_s = {SWING_T0} s·exp({SWING_T_UNIT} g)"}]
        if self.place_genes:
            cd, cv, ld, lv, vr = self.place_genes
            u = PLACE_UNITS
            out += [{"genes": [cd], "what": f"placement: swing hip pitch of DOFs {self.swing_hip.tolist()} ← COM forward"
                                             f" offset from the stance feet ({u[0]} rad/m/unit)"},
                    {"genes": [cv], "what": f"placement: swing hip pitch ← COM forward velocity − v_ref ({u[1]} rad"
                                             f" per m/s/unit)"},
                    {"genes": [ld], "what": f"placement: swing hip roll of DOFs {self.place_roll.tolist()} ← COM"
                                             f" lateral offset, antisymmetric ({u[2]} rad/m/unit)"},
                    {"genes": [lv], "what": f"placement: swing hip roll ← COM lateral velocity ({u[3]} rad per"
                                             f" m/s/unit)"},
                    {"genes": [vr], "what": f"placement: reference speed v_ref ({u[4]} m/s/unit)"}]
        return sorted(out, key=lambda d: d["genes"][0])


class CpgController:
    """Variant ``cpg``: the controller protocol of :mod:`sim.controllers` over a genome."""

    init_sigma = CPG_INIT_SIGMA

    def __init__(
        self,
        body: Body,
        physics: PhysicsSettings | None = None,
        settings: ControllerSettings | None = None,
        genome: np.ndarray | None = None,
        layout: CpgLayout | None = None,
    ):
        self.physics = physics or PhysicsSettings()
        self.settings = settings or ControllerSettings()
        self.layout = layout or CpgLayout(body)
        self.body = body
        self.dof = body.dof
        lo, hi = joint_limits(body)
        self._lo, self._hi = lo, hi
        self._dt = self.physics.control_dt
        osc = self.layout.oscillators
        h1 = [o for o in osc if o.kind != "symmetric"]
        h2 = [o for o in osc if o.kind == "symmetric"]
        # harmonic-1 targets: right/unpaired/antisymmetric DOFs and the pairs' left DOFs
        self._idx1 = np.array([o.dof for o in h1] + [o.left for o in h1 if o.kind == "pair"], dtype=np.intp)
        self._idx2 = np.array([o.dof for o in h2], dtype=np.intp)
        self._osc1, self._osc2 = h1, h2
        n1, n2 = len(self._idx1), len(self._idx2)
        self._o1, self._a1, self._b1 = np.zeros(n1), np.zeros(n1), np.zeros(n1)
        self._o2, self._a2, self._b2 = np.zeros(n2), np.zeros(n2), np.zeros(n2)
        self._buf1, self._buf2 = np.zeros(n1), np.zeros(n2)
        self._rdofs = self.layout.reflex_dofs
        self._rmat = np.zeros_like(self.layout.reflex_matrix)
        self._rbuf = np.zeros(len(self._rdofs))
        self._feat = np.zeros(len(REFLEXES))
        self._feat_index = np.array([FEATURES.index(r[3]) for r in REFLEXES], dtype=np.intp)
        self._features = np.zeros(len(FEATURES))
        self._rest = np.zeros(len(FEATURES))
        self._tdofs = self.layout.turn_dofs
        self._turn = np.zeros(len(self._tdofs))
        self._swing = (0.0, 0.0)  # (K, H) in rad: both 0 = no swing
        self._swing_steps = 1.0  # T_s in control steps
        self._air = [0] * len(body.feet)  # control steps since each foot left the ground
        self._place = (0.0, 0.0, 0.0, 0.0)  # (c_d, c_v, c_d', c_v'): all 0 = no placement
        self._vref = 0.0
        self._foot_rest = np.zeros((len(body.feet), 2))  # the COM's offset from each foot at rest (forward, left)
        self._target = np.zeros(self.dof)
        self._q = np.zeros(self.dof)
        self._v = np.zeros(self.dof)
        self.omega = 2.0 * math.pi * self.settings.cpg_frequency
        self.gain = HOLD_GAIN
        self.genome: np.ndarray | None = None
        if genome is not None:
            self.set_genome(genome)

    @property
    def genome_length(self) -> int:
        return self.layout.length

    @property
    def gene_scale(self) -> np.ndarray:
        """Relative initial spread per gene (:meth:`CpgLayout.gene_scale`)."""
        return self.layout.gene_scale()

    def random_genome(self, rng: np.random.Generator) -> np.ndarray:
        return rng.normal(0.0, self.init_sigma, self.genome_length) * self.gene_scale

    def upgrade(self, genome: np.ndarray) -> np.ndarray:
        """``genome`` in this layout: as it is, or one of an earlier layout padded
        (:meth:`CpgLayout.extend`: the same motion); ValueError for anything else."""
        g = self.layout.extend(genome) if isinstance(genome, np.ndarray) and genome.ndim == 1 else genome
        if not isinstance(g, np.ndarray) or g.dtype != np.float64 or g.shape != (self.genome_length,):
            raise ValueError(f"a genome for this controller is a float64 vector of length {self.genome_length}")
        return g

    def set_genome(self, genome: np.ndarray) -> None:
        """Take a genome of this layout, or of an earlier one (:meth:`upgrade`), so that a run
        stored before a layout grew resumes and replays as it ran."""
        g = self.upgrade(genome)
        self.omega = 2.0 * math.pi * self.settings.cpg_frequency * math.exp(FREQ_UNIT * float(g[0]))
        self.gain = HOLD_GAIN * math.exp(GAIN_UNIT * float(g[1]))

        def fill(oscs, o, a, b):
            n = len(oscs)
            for k, osc in enumerate(oscs):
                gs, unit = osc.genes, GROUPS[osc.group].unit
                off = g[gs[0]] * unit if len(gs) == 3 else 0.0
                ca, cb = g[gs[-2]] * unit, g[gs[-1]] * unit
                o[k], a[k], b[k] = off, ca, cb
            lefts = [osc for osc in oscs if osc.kind == "pair"]
            for m, osc in enumerate(lefts):  # the mirror image, half a period later
                k = oscs.index(osc)
                o[n + m], a[n + m], b[n + m] = osc.sign * o[k], -osc.sign * a[k], -osc.sign * b[k]

        fill(self._osc1, self._o1, self._a1, self._b1)
        fill(self._osc2, self._o2, self._a2, self._b2)
        if self.layout.n_reflex:
            gains = g[list(self.layout.reflex_genes)]
            np.multiply(self.layout.reflex_matrix, gains, out=self._rmat)
        tg = self.layout.turn_gene
        self._turn = self.layout.turn_signs * (TURN_UNIT * float(g[tg])) if tg is not None else self._turn
        if self.layout.swing_genes:
            k, h, ts = self.layout.swing_genes
            self._swing = (SWING_UNITS[0] * float(g[k]), SWING_UNITS[1] * float(g[h]))
            self._swing_steps = SWING_T0 * math.exp(SWING_T_UNIT * float(g[ts])) / self._dt
        if self.layout.place_genes:
            pg = [float(g[i]) * u for i, u in zip(self.layout.place_genes, PLACE_UNITS)]
            self._place, self._vref = tuple(pg[:4]), pg[4]
        self.genome = genome

    # ---- the controller protocol ------------------------------------------------------
    def reset(self, episode: Episode) -> None:
        self._rest[:] = 0.0
        self._air = [0] * len(self._air)
        com = episode.com()
        fx, fy = _facing(episode)
        for k in range(len(self._air)):
            p = episode.foot_com(k)
            dx, dy = com[0] - p[0], com[1] - p[1]
            self._foot_rest[k] = (dx * fx + dy * fy, -dx * fy + dy * fx)
        if len(self._rdofs):
            self._read_features(episode)  # at rest: the offsets the reflexes are relative to
            self._rest[:] = self._features

    def _read_features(self, ep: Episode) -> None:
        com, comv = ep.com(), ep.com_velocity()
        nf = len(ep.feet)
        px = py = vx = vy = 0.0
        for k in range(nf):
            p, v = ep.foot_com(k), ep.foot_velocity(k)
            px += p[0]
            py += p[1]
            vx += v[0]
            vy += v[1]
        dx, dy = com[0] - px / nf, com[1] - py / nf
        dvx, dvy = comv[0] - vx / nf, comv[1] - vy / nf
        rot = ep.base_rotation()
        w = ep.base_angular_velocity()
        fx, fy = rot[0, 0], rot[1, 0]
        n = math.hypot(fx, fy) or 1.0
        fx, fy = fx / n, fy / n  # heading (forward) on the ground; left = (-fy, fx)
        ux, uy, uz = rot[0, 2], rot[1, 2], rot[2, 2]
        f = self._features
        f[0] = dx * fx + dy * fy
        f[1] = dvx * fx + dvy * fy
        f[2] = -dx * fy + dy * fx
        f[3] = -dvx * fy + dvy * fx
        f[4] = math.atan2(ux * fx + uy * fy, uz)
        f[5] = -w[0] * fy + w[1] * fx
        f[6] = math.atan2(ux * fy - uy * fx, uz)
        f[7] = w[0] * fx + w[1] * fy

    def targets(self, episode: Episode) -> np.ndarray:
        """This step's target angles (the internal buffer)."""
        t = episode.steps * self._dt
        tg = self._target
        if len(self._idx1):
            wt = self.omega * t
            b = self._buf1
            np.multiply(self._a1, math.sin(wt), out=b)
            b += self._o1
            b += self._b1 * math.cos(wt)
            tg[self._idx1] = b
        if len(self._idx2):
            wt = 2.0 * self.omega * t
            b = self._buf2
            np.multiply(self._a2, math.sin(wt), out=b)
            b += self._o2
            b += self._b2 * math.cos(wt)
            tg[self._idx2] = b
        if len(self._rdofs):
            self._read_features(episode)
            feat = self._feat
            np.subtract(self._features, self._rest, out=self._features)
            np.take(self._features, self._feat_index, out=feat)
            np.dot(self._rmat, feat, out=self._rbuf)
            tg[self._rdofs] += self._rbuf
        if len(self._tdofs):
            tg[self._tdofs] += self._turn
        if self._swing != (0.0, 0.0) or self._place != (0.0, 0.0, 0.0, 0.0):
            self._add_swing(episode, tg)
        np.minimum(tg, self._hi, out=tg)
        np.maximum(tg, self._lo, out=tg)
        return tg

    def _add_swing(self, episode: Episode, tg: np.ndarray) -> None:
        """Each foot off the ground: its knee and hip pitch targets flex by the swing's bump,
        and its hip's pitch and roll targets move by the placement feedback."""
        kf, hf = self._swing
        lay, air = self.layout, self._air
        feet = episode.feet_down()
        place = self._placement(episode, feet) if self._place != (0.0, 0.0, 0.0, 0.0) else None
        for k, down in enumerate(feet):
            if down:
                air[k] = 0
                continue
            air[k] += 1
            if place is not None:
                i = lay.swing_hip[k]
                if i >= 0:
                    tg[i] += lay.swing_hip_sign[k] * place[0]
                i = lay.place_roll[k]
                if i >= 0:
                    tg[i] += lay.place_roll_sign[k] * place[1]
            if air[k] >= self._swing_steps or (kf == 0.0 and hf == 0.0):
                continue
            bump = math.sin(math.pi * air[k] / self._swing_steps)
            i = lay.swing_knee[k]
            if i >= 0:
                tg[i] += lay.swing_knee_sign[k] * kf * bump
            i = lay.swing_hip[k]
            if i >= 0:
                tg[i] += lay.swing_hip_sign[k] * hf * bump

    def _placement(self, ep: Episode, feet: tuple[bool, ...]) -> tuple[float, float] | None:
        """(pitch, roll) shifts of a swinging hip: c_d·d + c_v·(v − v_ref) forward and
        c_d'·d + c_v'·v sideways, d the COM's offset from the mean of the feet on the ground
        less the same feet's mean at rest, v the COM's velocity, both in the facing's frame
        (forward, left); None with every foot down or none (no swing leg, or no stance to
        place from)."""
        n = sum(feet)
        if n == 0 or n == len(feet):
            return None
        com, v = ep.com(), ep.com_velocity()
        px = py = rf = rl = 0.0
        for k, down in enumerate(feet):
            if down:
                p, r = ep.foot_com(k), self._foot_rest[k]
                px += p[0]
                py += p[1]
                rf += r[0]
                rl += r[1]
        dx, dy = com[0] - px / n, com[1] - py / n
        fx, fy = _facing(ep)
        cd, cv, ld, lv = self._place
        pitch = cd * (dx * fx + dy * fy - rf / n) + cv * (v[0] * fx + v[1] * fy - self._vref)
        roll = ld * (-dx * fy + dy * fx - rl / n) + lv * (-v[0] * fy + v[1] * fx)
        return pitch, roll

    def act(self, episode: Episode) -> np.ndarray:
        tg = self.targets(episode)
        q = episode.joint_angles(self._q)
        v = self._v
        np.subtract(tg, q, out=v)
        v *= self.gain
        return v


def _facing(ep: Episode) -> tuple[float, float]:
    """The base's forward axis projected on the ground, unit length (x, y); left is (−y, x)."""
    rot = ep.base_rotation()
    fx, fy = rot[0, 0], rot[1, 0]
    n = math.hypot(fx, fy) or 1.0
    return fx / n, fy / n


class HybridController:
    """Variant ``hybrid``: the cpg controller plus a thesis network correcting its commands."""

    init_sigma = CPG_INIT_SIGMA

    def __init__(
        self,
        body: Body,
        physics: PhysicsSettings | None = None,
        settings: ControllerSettings | None = None,
        genome: np.ndarray | None = None,
    ):
        from evolution.controllers.neural import NeuralController

        self.settings = settings or ControllerSettings()
        self.cpg = CpgController(body, physics, self.settings)
        self.net = NeuralController(body, self.settings.hybrid_input, physics, self.settings)
        self._n_cpg = self.cpg.genome_length
        self._scale = self.settings.hybrid_correction
        self._v = np.zeros(body.dof)
        self.genome: np.ndarray | None = None
        if genome is not None:
            self.set_genome(genome)

    @property
    def genome_length(self) -> int:
        return self._n_cpg + self.net.genome_length

    @property
    def gene_scale(self) -> np.ndarray:
        """The network's genes start HYBRID_NET_SCALE as spread as the cpg's: near zero
        correction, so that generation 0 stands like the cpg's."""
        return np.concatenate([np.ones(self._n_cpg), np.full(self.net.genome_length, HYBRID_NET_SCALE)])

    def random_genome(self, rng: np.random.Generator) -> np.ndarray:
        return rng.normal(0.0, self.init_sigma, self.genome_length) * self.gene_scale

    def upgrade(self, genome: np.ndarray) -> np.ndarray:
        """``genome`` in this layout: as it is, or one whose cpg part is of an earlier layout
        with that part padded (:meth:`CpgController.upgrade`); ValueError for anything else."""
        if not isinstance(genome, np.ndarray) or genome.dtype != np.float64 or genome.ndim != 1:
            raise ValueError(f"a genome for this controller is a float64 vector of length {self.genome_length}")
        n = genome.shape[0] - self.net.genome_length
        if n == self._n_cpg:
            return genome
        if n not in self.cpg.layout.earlier_lengths:
            raise ValueError(f"a genome for this controller is a float64 vector of length {self.genome_length}")
        return np.concatenate([self.cpg.upgrade(genome[:n]), genome[n:]])

    def set_genome(self, genome: np.ndarray) -> None:
        """Take a genome of this layout, or one whose cpg part is of an earlier layout (:meth:`upgrade`)."""
        g = self.upgrade(genome)
        self.cpg.set_genome(g[: self._n_cpg].copy())
        self.net.set_genome(g[self._n_cpg:].copy())
        self.genome = genome

    def reset(self, episode: Episode) -> None:
        self.cpg.reset(episode)
        self.net.reset(episode)

    def act(self, episode: Episode) -> np.ndarray:
        base = self.cpg.act(episode)
        corr = self.net.act(episode)  # the network sees its own previous output (recurrent variants)
        v = self._v
        np.multiply(corr, self._scale, out=v)
        v += base
        return v


HYBRID_NET_SCALE = 0.1  # the hybrid network's initial spread relative to the cpg genes
