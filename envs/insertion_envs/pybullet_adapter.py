"""PyBullet adapter: the same iiwa URDF, the peg as fixed links after link 7, the hole block.

PyBullet is not MuJoCo with other names, so the scene is built for Bullet's contact model
(values come from the scenario's ``pybullet`` section; defaults and measurements are in
docs/physics.md):

- Bullet puts a collision margin around every convex hull: the effective shape is the
  hull grown by the margin, and URDF meshes get 1 mm by default, ten times the cross's
  clearance (bullet3 issue 2148). Every piece is therefore shrunk by the margin before it
  is handed to Bullet (``_erode``), so hull + margin is the part itself; the margin is
  set on the shared shapes before the robot is built with them (``_mesh_shape``).
- The contact breaking threshold (how far apart cached contact points survive) is set
  small, so contacts do not linger across the clearance gap.
- Robot links carry no collision shapes (as in the MuJoCo scene): only the peg touches
  the block.
- The robot is torque driven: the URDF's default velocity motors are switched off.
- Bullet has no reflected rotor inertia (armature); ``robot.armature`` is not modelled
  here, which is one of the engine differences the comparison measures.
"""

import os
import tempfile
import xml.etree.ElementTree as ET

import numpy as np
import pybullet

from . import robot
from .env import require
from .errors import ConfigError
from .transforms import mat_to_quat, quat_to_mat


def _cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def _convex_polygon(points):
    """Counter-clockwise convex hull of 2-D points (monotone chain)."""
    pts = sorted(set(map(tuple, np.round(points, 12))))
    if len(pts) < 3:
        raise ConfigError("a part piece has fewer than three distinct corners in plan")

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and _cross2(np.subtract(out[-1], out[-2]), np.subtract(p, out[-2])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _prism(vertices):
    """A piece (a convex prism along z, as the harness builds them): outline and z range."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ConfigError("a part piece is a list of [x, y, z] vertices")
    return _convex_polygon(v[:, :2]), float(v[:, 2].min()), float(v[:, 2].max())


def _clip(polygon, normal, offset):
    """The part of a convex polygon where ``normal . x <= offset`` (Sutherland-Hodgman)."""
    out = []
    n = len(polygon)
    for i in range(n):
        a, b = polygon[i], polygon[(i + 1) % n]
        da, db = normal @ a - offset, normal @ b - offset
        if da <= 0:
            out.append(a)
        if da * db < 0:
            out.append(a + (b - a) * (da / (da - db)))
    return np.array(out)


def _erode(outline, z0, z1, margin, name="a part piece"):
    """Moves every face of a convex prism inwards by ``margin`` (Bullet adds it back).

    The intersection of the shifted half-planes, so edges shorter than the margin
    allows simply vanish."""
    if margin <= 0.0:
        return outline, z0, z1
    eroded = outline
    n = len(outline)
    for i in range(n):
        a, b = outline[i], outline[(i + 1) % n]
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / np.linalg.norm(edge)  # outward for CCW
        eroded = _clip(eroded, normal, normal @ a - margin)
        if len(eroded) < 3:
            break
    if z1 - z0 <= 2 * margin:
        raise ConfigError(
            f"pybullet.collision_margin: {margin * 1e3:.3f} mm is more than half the height of "
            f"{name} ({(z1 - z0) * 1e3:.3f} mm); use a smaller margin"
        )
    if len(eroded) < 3:
        return None  # a sliver narrower than two margins: its neighbours' margins cover it
    return _convex_polygon(eroded), z0 + margin, z1 - margin


def _chunks(items, size=16):
    return [items[k:k + size] for k in range(0, len(items), size)]


def _erode_all(prisms, margin, name):
    """Every piece shrunk by the margin; slivers that vanish are left out (the
    decomposition makes a few at offset corners, a hundredth of a millimetre wide)."""
    eroded = [_erode(*piece, margin, f"{name} piece {k}") for k, piece in enumerate(prisms)]
    kept = [piece for piece in eroded if piece is not None]
    if not kept:
        raise ConfigError(f"pybullet.collision_margin: {margin * 1e3:.3f} mm leaves nothing of the {name}")
    return kept


def _prism_vertices(outline, z0, z1):
    return [[x, y, z] for z in (z0, z1) for x, y in outline]


def _write_obj(path, outline, z0, z1):
    """A prism as OBJ: its two rings of vertices, triangle caps and quad sides."""
    n = len(outline)
    with open(path, "w") as f:
        for x, y, z in _prism_vertices(outline, z0, z1):
            f.write(f"v {x:.9f} {y:.9f} {z:.9f}\n")
        for i in range(1, n - 1):
            f.write(f"f 1 {i + 2} {i + 1}\n")
            f.write(f"f {n + 1} {n + i + 1} {n + i + 2}\n")
        for i in range(n):
            j = (i + 1) % n
            f.write(f"f {i + 1} {j + 1} {n + j + 1} {n + i + 1}\n")


def _prism_inertia(outline, z0, z1, density):
    """Mass, first moment and second moments (about the origin) of a uniform prism."""
    x, y = outline[:, 0], outline[:, 1]
    xn, yn = np.roll(x, -1), np.roll(y, -1)
    c = x * yn - xn * y
    area = c.sum() / 2
    sx = ((x + xn) * c).sum() / 6  # integral of x dA
    sy = ((y + yn) * c).sum() / 6
    sxx = ((x * x + x * xn + xn * xn) * c).sum() / 12
    syy = ((y * y + y * yn + yn * yn) * c).sum() / 12
    sxy = ((x * yn + 2 * x * y + 2 * xn * yn + xn * y) * c).sum() / 24
    h = z1 - z0
    iz, izz = (z1 * z1 - z0 * z0) / 2, (z1**3 - z0**3) / 3
    mass = density * area * h
    first = density * np.array([sx * h, sy * h, area * iz])
    # Second moments E[r r^T] * mass.
    second = density * np.array(
        [[sxx * h, sxy * h, sx * iz], [sxy * h, syy * h, sy * iz], [sx * iz, sy * iz, area * izz]]
    )
    return mass, first, second


def _peg_inertial(prisms, density):
    """Mass, centre of mass and principal inertia (values, axes) of the peg pieces."""
    mass, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for outline, z0, z1 in prisms:
        m, f, s = _prism_inertia(outline, z0, z1, density)
        mass, first, second = mass + m, first + f, second + s
    com = first / mass
    second_c = second - mass * np.outer(com, com)
    inertia = np.trace(second_c) * np.eye(3) - second_c
    values, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return mass, com, values, axes


def _floats(text):
    return [float(v) for v in text.split()]


def _urdf_chain():
    """The iiwa URDF's links from the base outwards: joint and inertial data per link.

    Read here rather than loaded with ``loadURDF`` because the URDF importer gives every
    mesh a fixed 1 mm collision margin that ``changeDynamics`` cannot reach inside a
    compound shape; ``createMultiBody`` builds the same tree with shapes made here.
    """
    root = ET.parse(robot.urdf_path()).getroot()
    links = {}
    for link in root.findall("link"):
        inertial = link.find("inertial")
        inertia = inertial.find("inertia").attrib
        if any(float(inertia.get(k, 0.0)) != 0.0 for k in ("ixy", "ixz", "iyz")):
            raise ConfigError("the robot URDF has off-diagonal link inertia, which this adapter does not build")
        origin = inertial.find("origin")
        links[link.get("name")] = {
            "mass": float(inertial.find("mass").get("value")),
            "com": _floats(origin.get("xyz", "0 0 0")),
            "com_rpy": _floats(origin.get("rpy", "0 0 0")),
            "inertia": [float(inertia[k]) for k in ("ixx", "iyy", "izz")],
        }
    chain = []
    for joint in root.findall("joint"):
        origin = joint.find("origin")
        limit = joint.find("limit")
        chain.append({
            "name": joint.get("name"),
            "parent": joint.find("parent").get("link"),
            "child": joint.find("child").get("link"),
            "xyz": _floats(origin.get("xyz", "0 0 0")),
            "rpy": _floats(origin.get("rpy", "0 0 0")),
            "axis": _floats(joint.find("axis").get("xyz")),
            "limits": (float(limit.get("lower")), float(limit.get("upper"))),
            **links[joint.find("child").get("link")],
        })
    base = robot.LINK_NAMES[0]
    return links[base], chain


def _xyzw(r):
    w, x, y, z = mat_to_quat(r)
    return [float(x), float(y), float(z), float(w)]


def _mesh_shape(client, folder, name, prisms, margin):
    """One compound of convex hulls, one OBJ per piece, with the given collision margin.

    Bullet gives mesh hulls a 1 mm margin and ``changeDynamics(collisionMargin=...)``
    reaches a compound's hulls only on a body's base, not on a multibody link (measured:
    envs/tests/test_pybullet.py). The shape is shared, so it gets its margin through a
    parked base-only body that never collides, before the robot is built with it.
    """
    files = []
    for k, piece in enumerate(prisms):
        files.append(os.path.join(folder, f"{name}_{k}.obj"))
        _write_obj(files[-1], *piece)
    shape = pybullet.createCollisionShapeArray([pybullet.GEOM_MESH] * len(files), fileNames=files,
                                               physicsClientId=client)
    holder = pybullet.createMultiBody(0.0, shape, basePosition=[0.0, 0.0, -10.0], physicsClientId=client)
    pybullet.setCollisionFilterGroupMask(holder, -1, 0, 0, physicsClientId=client)
    pybullet.changeDynamics(holder, -1, collisionMargin=margin, physicsClientId=client)
    return shape


class PybulletAdapter:
    # PyBullet's wheels are single precision: poses resolve to ~1e-7 m near the hole.
    ik_tolerance = 1e-6

    def __init__(self, config):
        self.dt = float(require(config, "physics.timestep"))
        self.margin = float(require(config, "pybullet.collision_margin"))
        friction = float(require(config, "physics.friction")[0])
        density = float(require(config, "peg_density"))
        peg = [_prism(v) for v in require(config, "peg_pieces")]
        hole = [_prism(v) for v in require(config, "hole_pieces")]
        peg_eroded = _erode_all(peg, self.margin, "peg")
        hole_eroded = _erode_all(hole, self.margin, "hole")

        self.client = pybullet.connect(pybullet.DIRECT)
        c = self.client
        pybullet.setGravity(0.0, 0.0, -9.81, physicsClientId=c)
        pybullet.setPhysicsEngineParameter(
            fixedTimeStep=self.dt,
            numSubSteps=0,
            numSolverIterations=int(require(config, "pybullet.solver_iterations")),
            erp=float(require(config, "pybullet.erp")),
            contactERP=float(require(config, "pybullet.contact_erp")),
            frictionERP=float(require(config, "pybullet.friction_erp")),
            contactBreakingThreshold=float(require(config, "pybullet.contact_breaking_threshold")),
            enableConeFriction=int(bool(require(config, "pybullet.cone_friction"))),
            # Split impulse is left at its default: its threshold did not change the
            # penetration of an aligned push (docs/physics.md).
            deterministicOverlappingPairs=1,
            physicsClientId=c,
        )
        peg_p, peg_r = robot.flange_to_peg(float(require(config, "peg_length_m")))
        base, chain = _urdf_chain()
        # A compound holds at most 16 shapes (MAX_COMPOUND_CHILD_SHAPES; more are dropped
        # without a word), so the peg is several fixed links and the block several bodies.
        peg_chunks = _chunks(peg_eroded)
        with tempfile.TemporaryDirectory(prefix="insertion_envs_") as folder:
            try:
                peg_shapes = [_mesh_shape(c, folder, f"peg{k}", chunk, self.margin) for k, chunk in enumerate(peg_chunks)]
                hole_shapes = [_mesh_shape(c, folder, f"hole{k}", chunk, self.margin)
                               for k, chunk in enumerate(_chunks(hole_eroded))]
            except pybullet.error as exc:
                raise ConfigError(f"PyBullet could not build the part shapes: {exc}") from exc
        # Inertia from the pieces as given (not eroded): the mass is the part's.
        peg_inertials = [_peg_inertial(chunk, density) for chunk in _chunks(peg)]
        names = [j["name"] for j in chain]
        link_names = [j["child"] for j in chain]
        parents = [link_names.index(j["parent"]) + 1 if j["parent"] in link_names else 0 for j in chain]
        flange_index = link_names.index(robot.FLANGE_LINK)
        n_peg = len(peg_shapes)
        self.body = pybullet.createMultiBody(
            baseMass=0.0,  # fixed base
            baseInertialFramePosition=base["com"],
            linkMasses=[j["mass"] for j in chain] + [m for m, _, _, _ in peg_inertials],
            linkCollisionShapeIndices=[-1] * len(chain) + peg_shapes,
            linkVisualShapeIndices=[-1] * (len(chain) + n_peg),
            linkPositions=[j["xyz"] for j in chain] + [peg_p.tolist()] * n_peg,
            linkOrientations=[pybullet.getQuaternionFromEuler(j["rpy"]) for j in chain] + [_xyzw(peg_r)] * n_peg,
            linkInertialFramePositions=[j["com"] for j in chain] + [com.tolist() for _, com, _, _ in peg_inertials],
            linkInertialFrameOrientations=[pybullet.getQuaternionFromEuler(j["com_rpy"]) for j in chain]
            + [_xyzw(axes) for _, _, _, axes in peg_inertials],
            linkParentIndices=parents + [flange_index + 1] * n_peg,
            linkJointTypes=[pybullet.JOINT_REVOLUTE] * len(chain) + [pybullet.JOINT_FIXED] * n_peg,
            linkJointAxis=[j["axis"] for j in chain] + [[0.0, 0.0, 1.0]] * n_peg,
            physicsClientId=c,
        )
        self.holes = [pybullet.createMultiBody(0.0, shape, physicsClientId=c) for shape in hole_shapes]
        self.joints = [names.index(n) for n in robot.JOINT_NAMES]
        self.dof = len(self.joints)
        self.peg_link = len(chain)  # the first peg link; its origin is the TCP
        self.peg_links = list(range(len(chain), len(chain) + n_peg))
        self.flange_link = flange_index
        damping = float(require(config, "robot.joint_damping"))
        for index, j in zip(range(len(chain)), chain):
            # createMultiBody derives inertia from the (absent) collision shape: set the URDF's.
            pybullet.changeDynamics(
                self.body, index, localInertiaDiagonal=j["inertia"], jointDamping=damping,
                jointLowerLimit=j["limits"][0], jointUpperLimit=j["limits"][1],
                linearDamping=0.0, angularDamping=0.0, physicsClientId=c,
            )
        for link, (_, _, values, _) in zip(self.peg_links, peg_inertials):
            pybullet.changeDynamics(
                self.body, link, localInertiaDiagonal=values.tolist(), lateralFriction=friction,
                linearDamping=0.0, angularDamping=0.0, physicsClientId=c,
            )
        pybullet.setJointMotorControlArray(
            self.body, self.joints, pybullet.VELOCITY_CONTROL, forces=[0.0] * self.dof, physicsClientId=c
        )
        for hole in self.holes:
            pybullet.changeDynamics(hole, -1, lateralFriction=friction, physicsClientId=c)
        self._hole = ([0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0])
        self._initial = pybullet.saveState(physicsClientId=c)
        self._time = 0.0
        self._q = np.zeros(self.dof)
        self._qd = np.zeros(self.dof)
        self._contacts = ()

    # --- state -----------------------------------------------------------------
    def q(self):
        return self._q.copy()

    def qd(self):
        return self._qd.copy()

    def time(self):
        return self._time

    def _read_joints(self):
        states = pybullet.getJointStates(self.body, self.joints, physicsClientId=self.client)
        self._q = np.array([s[0] for s in states])
        self._qd = np.array([s[1] for s in states])

    def reset_state(self, q):
        c = self.client
        # Restoring the saved state clears contact caches and solver warm starts, so a
        # reset is the same whatever ran before it.
        pybullet.restoreState(self._initial, physicsClientId=c)
        self._place_hole()
        self.set_kinematic_state(q)
        self._time = 0.0
        self._contacts = ()

    def set_kinematic_state(self, q):
        for j, angle in zip(self.joints, q):
            pybullet.resetJointState(self.body, j, float(angle), 0.0, physicsClientId=self.client)
        self._read_joints()

    def set_hole_pose(self, p, r):
        self._hole = ([float(v) for v in p], _xyzw(r))
        self._place_hole()

    def _place_hole(self):
        for hole in self.holes:
            pybullet.resetBasePositionAndOrientation(hole, *self._hole, physicsClientId=self.client)

    # --- kinematics and dynamics at the current state ---------------------------
    def prepare(self):
        self._read_joints()

    def _link_pose(self, link):
        s = pybullet.getLinkState(self.body, link, computeForwardKinematics=True, physicsClientId=self.client)
        x, y, z, w = s[5]
        return np.array(s[4]), quat_to_mat([w, x, y, z])

    def tcp_pose(self):
        return self._link_pose(self.peg_link)

    def flange_pose(self):
        p, r = self._link_pose(self.flange_link)
        return p + r @ np.array([0.0, 0.0, robot.FLANGE_OFFSET_M]), r

    def tcp_jacobian(self):
        q = self._q.tolist()
        zeros = [0.0] * self.dof
        lin, ang = pybullet.calculateJacobian(
            # The point is in the link's URDF frame (its docs say the centre-of-mass frame; a
            # finite-difference test says otherwise), and the TCP is the peg link's origin.
            self.body, self.peg_link, [0.0, 0.0, 0.0], q, zeros, zeros, physicsClientId=self.client
        )
        return np.vstack([np.asarray(lin), np.asarray(ang)])

    def mass_matrix(self):
        return np.asarray(pybullet.calculateMassMatrix(self.body, self._q.tolist(), physicsClientId=self.client))

    def bias_forces(self):
        return np.asarray(
            pybullet.calculateInverseDynamics(
                self.body, self._q.tolist(), self._qd.tolist(), [0.0] * self.dof, physicsClientId=self.client
            )
        )

    def apply_torque_and_step(self, tau):
        c = self.client
        pybullet.setJointMotorControlArray(
            self.body, self.joints, pybullet.TORQUE_CONTROL, forces=[float(t) for t in tau], physicsClientId=c
        )
        pybullet.stepSimulation(physicsClientId=c)
        self._time += self.dt
        # Only peg links carry shapes on the robot, so every robot contact is the peg's.
        self._contacts = [pt for hole in self.holes for pt in pybullet.getContactPoints(self.body, hole, physicsClientId=c)]
        self._read_joints()

    # --- contact ----------------------------------------------------------------
    def in_contact(self):
        return len(self._contacts) > 0

    def penetration(self):
        if not self._contacts:
            return 0.0
        return max(0.0, -min(c[8] for c in self._contacts))

    def contact_wrench(self):
        """Force and torque that the hole exerts on the peg: world frame, torque about the
        flange origin."""
        origin, _ = self.flange_pose()
        wrench = np.zeros(6)
        for c in self._contacts:
            # Body A is the robot (the peg link); the normal points from B (hole) to A.
            f = (
                np.asarray(c[7]) * c[9]
                + np.asarray(c[11]) * c[10]
                + np.asarray(c[13]) * c[12]
            )
            wrench[:3] += f
            wrench[3:] += np.cross(np.asarray(c[5]) - origin, f)
        return wrench

    def warnings(self):
        return []  # Bullet reports nothing; Env's NaN and penetration checks still apply

    def close(self):
        if self.client is not None and pybullet.isConnected(self.client):
            pybullet.disconnect(self.client)
        self.client = None
