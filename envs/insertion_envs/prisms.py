"""Convex prism pieces as the harness sends them, and what an engine without native
prisms needs of them: the plan outline, erosion by a collision margin, mass properties
and an OBJ file per piece.

A piece is a list of ``[x, y, z]`` vertices (metres, part frame): a convex outline at the
bottom, then the same outline at the top (the harness's ``Prism::vertices``). Here it
becomes ``(outline, z0, z1)`` with a counter-clockwise ``outline`` of shape ``(n, 2)``.

The OBJ writer exists because PyBullet builds a compound of convex hulls only from mesh
files (``createCollisionShapeArray`` takes ``fileNames``; it refuses ``vertices``), and the
pieces it needs are the eroded ones, computed here; ``harness part show --export`` writes
the unmodified pieces for people.
"""

import numpy as np

from .errors import ConfigError


def _cross2(a, b):
    return a[0] * b[1] - a[1] * b[0]


def convex_polygon(points):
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


def prism(vertices):
    """A piece (a convex prism along z, as the harness builds them): outline and z range."""
    v = np.asarray(vertices, dtype=float)
    if v.ndim != 2 or v.shape[1] != 3:
        raise ConfigError("a part piece is a list of [x, y, z] vertices")
    return convex_polygon(v[:, :2]), float(v[:, 2].min()), float(v[:, 2].max())


def clip(polygon, normal, offset):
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


def erode(outline, z0, z1, margin, name="a part piece"):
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
        eroded = clip(eroded, normal, normal @ a - margin)
        if len(eroded) < 3:
            break
    if z1 - z0 <= 2 * margin:
        raise ConfigError(
            f"pybullet.collision_margin: {margin * 1e3:.3f} mm is more than half the height of "
            f"{name} ({(z1 - z0) * 1e3:.3f} mm); use a smaller margin"
        )
    if len(eroded) < 3:
        return None  # a sliver narrower than two margins: its neighbours' margins cover it
    return convex_polygon(eroded), z0 + margin, z1 - margin


def erode_all(prisms, margin, name):
    """Every piece shrunk by the margin; slivers that vanish are left out (the
    decomposition makes a few at offset corners, a hundredth of a millimetre wide)."""
    eroded = [erode(*piece, margin, f"{name} piece {k}") for k, piece in enumerate(prisms)]
    kept = [piece for piece in eroded if piece is not None]
    if not kept:
        raise ConfigError(f"pybullet.collision_margin: {margin * 1e3:.3f} mm leaves nothing of the {name}")
    return kept


def prism_vertices(outline, z0, z1):
    return [[x, y, z] for z in (z0, z1) for x, y in outline]


def write_obj(path, outline, z0, z1):
    """A prism as OBJ: its two rings of vertices, triangle caps and quad sides."""
    n = len(outline)
    with open(path, "w") as f:
        for x, y, z in prism_vertices(outline, z0, z1):
            f.write(f"v {x:.9f} {y:.9f} {z:.9f}\n")
        for i in range(1, n - 1):
            f.write(f"f 1 {i + 2} {i + 1}\n")
            f.write(f"f {n + 1} {n + i + 1} {n + i + 2}\n")
        for i in range(n):
            j = (i + 1) % n
            f.write(f"f {i + 1} {j + 1} {n + j + 1} {n + i + 1}\n")


def prism_inertia(outline, z0, z1, density):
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


def inertial(prisms, density):
    """Mass, centre of mass and principal inertia (values, axes) of a set of pieces (the peg)."""
    mass, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for outline, z0, z1 in prisms:
        m, f, s = prism_inertia(outline, z0, z1, density)
        mass, first, second = mass + m, first + f, second + s
    com = first / mass
    second_c = second - mass * np.outer(com, com)
    inertia = np.trace(second_c) * np.eye(3) - second_c
    values, axes = np.linalg.eigh(inertia)
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]
    return mass, com, values, axes


