"""The episode API: reset to the rest pose, step one control step, read the state.

A small Gymnasium-like interface over one built world, cheap enough to run thousands of
episodes in a worker without rebuilding::

    ep = Episode(body)
    ep.reset()
    while not ep.done:
        ep.step(desired_velocities)     # (body.dof,) rad/s in the file's DOF order; None = motors off
        ep.height, ep.distance          # cheap scalars, updated every step

Per-step scalars are updated by :meth:`step` (``height``: the reference segment's COM over
the ground under it — :meth:`sim.terrain.Ground.height`, 0 on flat ground — over its rest
height, clamped to [0, 1]); the larger observations (segment positions
and velocities relative to the base, joint angles and angular velocities, the whole-body
centre of mass, the base's attitude, which feet touch the ground) and the pose snapshot
are read on demand, into caller-owned buffers when given. :meth:`push` changes the base's
velocity (a shove from outside).

Control (§5.3): the desired velocity of each DOF is a SERVO command, reached with at most
the torque limit; the command is held for ``substeps`` physics steps (``World.step(False)``:
the default ``World.step()`` zeroes the commands after every physics step). ``None``
switches every motor off (PASSIVE joints: the thesis' null-AI).

Replays are bit-identical: :meth:`reset` restores the state and installs a fresh
collision detector (FCL keeps internal caches across steps otherwise).
"""

from __future__ import annotations

import dartpy as dart
import numpy as np

from .body import Body
from .settings import PhysicsSettings
from .world import ROOT_DOFS, BodyWorld, build_world, make_collision_detector

_exp_map_rot = dart.math.expMapRot
_SERVO = dart.dynamics.ActuatorType.SERVO
_PASSIVE = dart.dynamics.ActuatorType.PASSIVE
PUSH_DIRECTIONS = {"forward": 0.0, "left": 90.0, "back": 180.0, "right": -90.0}  # degrees from the facing, ccw
PUSH_BACK = PUSH_DIRECTIONS["back"]


class Episode:
    """One body in one world, stepped one control step at a time."""

    def __init__(self, body: Body, settings: PhysicsSettings | None = None):
        self.bw: BodyWorld = build_world(body, settings)
        self.body = body
        self.settings = self.bw.settings
        self._world = self.bw.world
        self._skel = self.bw.skeleton
        self._nodes = self.bw.body_nodes
        self._ref = self._nodes[self.bw.reference_index]
        self._base = self._nodes[0]
        self._com_fns = [n.getCOM for n in self._nodes[1:]]
        self._vel_fns = [n.getCOMLinearVelocity for n in self._nodes[1:]]
        self._solver = self._world.getConstraintSolver()
        self._substeps = self.settings.substeps
        self._n_gen = int(self._skel.getNumDofs())
        self._cmd = np.zeros(self._n_gen)
        self._scratch = np.zeros(body.dof)
        self._idx = self.bw.dof_index
        self._sign = self.bw.dof_sign
        self._max_speed = self.settings.max_joint_speed
        self._h0 = self.bw.rest_reference_height
        # the head's height over the ground under it (sim.terrain); the flat world's is z itself
        self._surface = self.bw.terrain.height if self.bw.terrain is not None else None
        self._x0 = float(self.bw.rest_base_com[0])
        self._inv_unit = 1.0 / self.settings.unit_length
        self._blowup = self.settings.blowup_speed
        self._motors_on = True
        self._root = self._skel.getJoint(0)
        self._ground = self.bw.ground
        self._feet = [self._nodes[body.order.index(f)] for f in body.feet]
        self._foot_names = {n.getName(): k for k, n in enumerate(self._feet)}
        self.feet = body.feet  # segment ids of the feet (the segments touching the ground at rest)
        self._feet_step = -1  # the step feet_down() last looked at, and what it found
        self._feet_now: tuple[bool, ...] = ()
        self.n_segments = len(self._nodes)
        self.dof = body.dof
        self.rest_com = np.array(self._skel.getCOM(), dtype=float)  # (3,) m, whole body at rest
        self.reset()

    # ---- episode control -----------------------------------------------------------
    def reset(self) -> None:
        """Back to the rest pose, zero velocity, time 0; motors on."""
        skel = self._skel
        skel.setPositions(self.bw.rest_positions)
        skel.setVelocities(np.zeros(self._n_gen))
        skel.resetAccelerations()
        skel.clearExternalForces()
        skel.clearInternalForces()
        skel.clearConstraintImpulses()
        self._cmd[:] = 0.0
        skel.setCommands(self._cmd)
        self._set_motors(True)
        self._world.reset()
        self._solver.setCollisionDetector(make_collision_detector(self.settings.collision_detector))
        self.steps = 0
        self._feet_step = -1
        self.blown_up = False
        self.height = 1.0
        self.distance = 0.0

    def _set_motors(self, on: bool) -> None:
        if on == self._motors_on:
            return
        kind = _SERVO if on else _PASSIVE
        for j in self.bw.joints:
            j.setActuatorType(kind)
        self._motors_on = on

    def step(self, velocities: np.ndarray | None) -> None:
        """Advance one control step with the desired joint velocities (rad/s, file DOF order,
        clipped to ±max_joint_speed); ``None`` = all motors off."""
        if velocities is None:
            self._set_motors(False)
        else:
            if not self._motors_on:
                self._set_motors(True)
            v = self._scratch
            np.minimum(velocities, self._max_speed, out=v)  # clip, without np.clip's overhead
            np.maximum(v, -self._max_speed, out=v)
            np.multiply(v, self._sign, out=v)
            self._cmd[self._idx] = v
            self._skel.setCommands(self._cmd)
        step = self._world.step
        for _ in range(self._substeps):
            # step(False): World.step() resets every joint command to 0 after each step,
            # which would leave the SERVO motors braking to a standstill for all but the
            # first sub-step; we apply no other forces that would need clearing
            step(False)
        self.steps += 1
        if self._surface is None:
            h = self._ref.getCOM()[2] / self._h0
        else:
            c = self._ref.getCOM()
            h = (c[2] - self._surface(c[0], c[1])) / self._h0
        self.height = 0.0 if h < 0.0 else (1.0 if h > 1.0 else h)
        self.distance = (self._base.getCOM()[0] - self._x0) * self._inv_unit
        vel = self._skel.getVelocities()
        if not (np.abs(vel, out=vel).max() < self._blowup):  # also catches NaN
            self.blown_up = True

    @property
    def last_command(self) -> np.ndarray | None:
        """The last step's desired velocities after clipping (file DOF order; a DOF's sign
        may be DART's), or None when the motors were off. A view: do not keep it."""
        return self._scratch if self._motors_on else None

    @property
    def time(self) -> float:
        return self.steps * self.settings.control_dt

    @property
    def done(self) -> bool:
        return self.blown_up or self.steps >= self.settings.episode_steps

    # ---- observations (on demand) ---------------------------------------------------
    def joint_angles(self, out: np.ndarray | None = None) -> np.ndarray:
        """(dof,) rad, file DOF order and sign."""
        q = self._skel.getPositions()
        out = np.empty(self.dof) if out is None else out
        np.take(q, self._idx, out=out)
        np.multiply(out, self._sign, out=out)
        return out

    def joint_velocities(self, out: np.ndarray | None = None) -> np.ndarray:
        """(dof,) rad/s, file DOF order and sign."""
        dq = self._skel.getVelocities()
        out = np.empty(self.dof) if out is None else out
        np.take(dq, self._idx, out=out)
        np.multiply(out, self._sign, out=out)
        return out

    def segment_positions(self, out: np.ndarray | None = None) -> np.ndarray:
        """(n_segments - 1, 3) COM of every non-base segment minus the base COM, world axes,
        in metres (tree order without the base). World axes keep the direction of gravity
        in the data, which a balancing controller needs."""
        out = np.empty((self.n_segments - 1, 3)) if out is None else out
        np.subtract(np.array([f() for f in self._com_fns]), self._base.getCOM(), out=out)
        return out

    def segment_velocities(self, out: np.ndarray | None = None) -> np.ndarray:
        """(n_segments - 1, 3) COM velocity of every non-base segment minus the base's, m/s."""
        out = np.empty((self.n_segments - 1, 3)) if out is None else out
        np.subtract(np.array([f() for f in self._vel_fns]), self._base.getCOMLinearVelocity(), out=out)
        return out

    def pose(self) -> tuple[np.ndarray, np.ndarray]:
        """World transform of every segment (tree order): positions (S, 3) m and unit
        quaternions (S, 4) wxyz — the snapshot a renderer draws."""
        pos = np.empty((self.n_segments, 3))
        quat = np.empty((self.n_segments, 4))
        for i, n in enumerate(self._nodes):
            t = n.getWorldTransform()
            pos[i] = t.translation()
            quat[i] = t.quaternion().wxyz()
        return pos, quat

    def positions(self) -> np.ndarray:
        """The skeleton's generalised coordinates (root 6 + joints): the whole physical
        configuration in one cheap read (~1 µs), what episodes record for replay."""
        return self._skel.getPositions()

    def poses_from_positions(self, positions: np.ndarray) -> np.ndarray:
        """(F, S, 7) float32 poses (xyz, wxyz per segment) of recorded generalised
        coordinates (F, n): DART's own forward kinematics of the simulated states, so the
        frames are exactly what the episode would have read at those steps. Uses this
        episode's skeleton: call it between episodes (the next :meth:`reset` restores it)."""
        frames = np.empty((len(positions), self.n_segments, 7), dtype=np.float32)
        for k, q in enumerate(positions):
            self._skel.setPositions(q)
            pos, quat = self.pose()
            frames[k, :, :3] = pos
            frames[k, :, 3:] = quat
        self._skel.setPositions(self.bw.rest_positions)
        return frames

    def com(self) -> np.ndarray:
        """(3,) whole-body centre of mass, world frame, m."""
        return self._skel.getCOM()

    def com_velocity(self) -> np.ndarray:
        """(3,) whole-body centre-of-mass velocity, world frame, m/s."""
        return self._skel.getCOMLinearVelocity()

    def foot_com(self, k: int) -> np.ndarray:
        """(3,) centre of mass of foot k (index into :attr:`feet`), world frame, m."""
        return self._feet[k].getCOM()

    def foot_velocity(self, k: int) -> np.ndarray:
        return self._feet[k].getCOMLinearVelocity()

    def base_rotation(self) -> np.ndarray:
        """(3, 3) world orientation of the base segment (identity at rest): the exponential
        map of the free root's rotation coordinates (its parent offset has no rotation), the
        same matrix as the body node's world transform at a third of the cost."""
        return _exp_map_rot(self._skel.getPositions()[:3])

    def base_velocity(self) -> np.ndarray:
        """(3,) world linear velocity of the base segment, m/s (what :meth:`push` changes)."""
        return np.array(self._base.getLinearVelocity(), dtype=float)

    def base_angular_velocity(self) -> np.ndarray:
        """(3,) world angular velocity of the base segment, rad/s."""
        return self._base.getAngularVelocity()

    def feet_down(self) -> tuple[bool, ...]:
        """Which feet touch the ground (one bool per foot of :attr:`feet`), from DART's
        contacts of the last physics step; at rest, before any step, every foot is down by
        definition. Cheap, and computed once per step however often it is asked: one set
        lookup per foot, and the contacts are walked one by one only when some other
        segment is in contact too (then a foot touching a segment is not "down")."""
        if self._feet_step == self.steps:
            return self._feet_now
        self._feet_step = self.steps
        if self.steps == 0:
            self._feet_now = (True,) * len(self._feet)
            return self._feet_now
        r = self._world.getLastCollisionResult()
        now = tuple(r.inCollision(f) for f in self._feet)
        n = sum(now)
        if n and len(r.getCollidingBodyNodes()) > n + 1:  # something besides feet and ground
            hit = [False] * len(self._feet)
            ground, feet = self._ground, self._foot_names
            for i in range(r.getNumContacts()):
                c = r.getContact(i)
                a = c.collisionObject1.getShapeFrame().getBodyNodePtr().getName()
                b = c.collisionObject2.getShapeFrame().getBodyNodePtr().getName()
                if a == ground and b in feet:
                    hit[feet[b]] = True
                elif b == ground and a in feet:
                    hit[feet[a]] = True
            now = tuple(hit)
        self._feet_now = now
        return now

    def heading(self) -> np.ndarray:
        """(3,) unit horizontal direction the base faces (its x axis on the ground plane;
        +x at rest)."""
        f = self.base_rotation()[:, 0].copy()
        f[2] = 0.0
        n = float(np.hypot(f[0], f[1]))
        return f / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])

    def push(self, dv: float, angle_deg: float = PUSH_BACK) -> None:
        """A shove: the base's velocity changes by ``dv`` m/s horizontally in the direction
        ``angle_deg`` from the way it faces (:meth:`heading`), counter-clockwise seen from
        above: 0 forward, 90 to its left, 180 backwards (the default), −90 to its right
        (:data:`PUSH_DIRECTIONS`). The other segments' joint velocities are relative to the
        base, so they move with it: the whole body's momentum changes by M·dv. A push of 0
        leaves the state bit for bit (setting the velocity back through the free joint's
        coordinates would round its last bits, and a chaotic gait would grow them)."""
        if dv == 0:
            return
        h = self.heading()
        a = np.radians(angle_deg)
        towards = np.array([h[0] * np.cos(a) - h[1] * np.sin(a), h[0] * np.sin(a) + h[1] * np.cos(a), 0.0])
        v = self._base.getLinearVelocity() + dv * towards
        self._root.setLinearVelocity(v)

__all__ = ["Episode", "ROOT_DOFS", "PUSH_BACK", "PUSH_DIRECTIONS"]
