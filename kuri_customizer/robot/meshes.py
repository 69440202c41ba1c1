"""Triangle meshes of our own primitive-geometry Kuri (docs/robot.md, "The model").

Every function returns ``(vertices (V, 3) float64 metres, faces (F, 3) int64)`` with
counter-clockwise faces seen from outside. Nothing here is copied from Mayfield's meshes.
"""

from __future__ import annotations

import numpy as np

Mesh = tuple[np.ndarray, np.ndarray]

BODY_PROFILE: tuple[tuple[float, float], ...] = (
    (0.00, 0.144),
    (0.04, 0.152),
    (0.09, 0.154),
    (0.11, 0.154),
    (0.15, 0.147),
    (0.21, 0.137),
    (0.25, 0.123),
    (0.29, 0.110),
    (0.32, 0.094),
)
"""Body radius (m) at height z (m) above the bottom of the body (Kuri's lathe profile)."""


def body_radius(z: np.ndarray | float) -> np.ndarray:
    """Radius of the body's lathe profile at height ``z`` (body frame), shape like ``z``.

    A monotone cubic (PCHIP) through the profile's points: smooth, and it never bulges past
    the measured widest radius.
    """
    from scipy.interpolate import PchipInterpolator

    zs, rs = np.array(BODY_PROFILE).T
    return np.asarray(PchipInterpolator(zs, rs)(np.clip(z, zs[0], zs[-1])))


def lathe(z_lo: float, z_hi: float, *, n_z: int, n_theta: int, cap_lo: bool, cap_hi: bool) -> Mesh:
    """The body's surface of revolution between two heights, optionally closed by flat caps."""
    zs = np.linspace(z_lo, z_hi, n_z)
    rs = body_radius(zs)
    th = np.linspace(0.0, 2 * np.pi, n_theta, endpoint=False)
    ring = np.stack([np.cos(th), np.sin(th)], axis=1)
    verts = [np.column_stack([ring * r, np.full(n_theta, z)]) for z, r in zip(zs, rs, strict=True)]
    v = np.concatenate(verts)
    faces = []
    for i in range(n_z - 1):
        a = i * n_theta + np.arange(n_theta)
        b = i * n_theta + (np.arange(n_theta) + 1) % n_theta
        c, d = a + n_theta, b + n_theta
        faces += [np.column_stack([a, b, d]), np.column_stack([a, d, c])]
    f = np.concatenate(faces)
    extra_v, extra_f = [], []
    n = len(v)
    if cap_lo:
        extra_v.append([0.0, 0.0, z_lo])
        k = np.arange(n_theta)
        extra_f.append(np.column_stack([np.full(n_theta, n), (k + 1) % n_theta, k]))
        n += 1
    if cap_hi:
        extra_v.append([0.0, 0.0, z_hi])
        k = (n_z - 1) * n_theta + np.arange(n_theta)
        k2 = (n_z - 1) * n_theta + (np.arange(n_theta) + 1) % n_theta
        extra_f.append(np.column_stack([np.full(n_theta, n), k, k2]))
    if extra_v:
        v = np.concatenate([v, np.array(extra_v)])
        f = np.concatenate([f, *extra_f])
    return v, f.astype(np.int64)


def _disc_grid(n_rho: int, n_alpha: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Polar grid on the unit disc: (rho (V,), alpha (V,), faces (F, 3)), centre vertex 0."""
    rho = [0.0]
    alpha = [0.0]
    al = np.linspace(0.0, 2 * np.pi, n_alpha, endpoint=False)
    for i in range(1, n_rho + 1):
        rho += [i / n_rho] * n_alpha
        alpha += list(al)
    faces = []
    k = np.arange(n_alpha)
    faces.append(np.column_stack([np.zeros(n_alpha, int), 1 + k, 1 + (k + 1) % n_alpha]))
    for i in range(1, n_rho):
        a = 1 + (i - 1) * n_alpha + k
        b = 1 + (i - 1) * n_alpha + (k + 1) % n_alpha
        faces += [
            np.column_stack([a, a + n_alpha, b + n_alpha]),
            np.column_stack([a, b + n_alpha, b]),
        ]
    return np.array(rho), np.array(alpha), np.concatenate(faces)


def side_panel(side: float, *, z_lo: float, z_hi: float, half_width: float, offset: float) -> Mesh:
    """An oval patch lying ``offset`` outside the body surface on the +y (side=1) or −y side."""
    rho, alpha, f = _disc_grid(8, 48)
    zc, hz = 0.5 * (z_lo + z_hi), 0.5 * (z_hi - z_lo)
    phi0 = side * np.pi / 2
    z = zc + rho * hz * np.sin(alpha)
    r = body_radius(z) + offset
    phi = phi0 + side * rho * (half_width / float(body_radius(zc))) * np.cos(alpha)
    v = np.column_stack([r * np.cos(phi), r * np.sin(phi), z])
    return v, _orient_outward(v, f, np.column_stack([np.cos(phi), np.sin(phi), np.zeros_like(z)]))


def _orient_outward(v: np.ndarray, f: np.ndarray, outward: np.ndarray) -> np.ndarray:
    """Flip faces whose normal points against the per-vertex ``outward`` direction."""
    n = np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]])
    out = outward[f].mean(axis=1)
    flip = np.einsum("ij,ij->i", n, out) < 0
    f = f.copy()
    f[flip] = f[flip][:, ::-1]
    return f


def uv_sphere(radius: float, *, n_lat: int, n_lon: int) -> Mesh:
    """A closed UV sphere centred at the origin."""
    lat = np.linspace(-np.pi / 2, np.pi / 2, n_lat + 1)[1:-1]
    lon = np.linspace(-np.pi, np.pi, n_lon, endpoint=False)
    la, lo = np.meshgrid(lat, lon, indexing="ij")
    v = np.column_stack(
        [(np.cos(la) * np.cos(lo)).ravel(), (np.cos(la) * np.sin(lo)).ravel(), np.sin(la).ravel()]
    )
    v = np.concatenate([[[0, 0, -1.0]], v, [[0, 0, 1.0]]]) * radius
    faces = []
    k = np.arange(n_lon)
    top = len(v) - 1
    faces.append(np.column_stack([np.zeros(n_lon, int), 1 + (k + 1) % n_lon, 1 + k]))
    for i in range(n_lat - 2):
        a = 1 + i * n_lon + k
        b = 1 + i * n_lon + (k + 1) % n_lon
        faces += [np.column_stack([a, b, b + n_lon]), np.column_stack([a, b + n_lon, a + n_lon])]
    last = 1 + (n_lat - 2) * n_lon
    faces.append(np.column_stack([last + k, last + (k + 1) % n_lon, np.full(n_lon, top)]))
    f = np.concatenate(faces)
    return v, _orient_outward(v, f, v / radius)


def eye_directions(azimuth: float) -> np.ndarray:
    """Unit directions of the two eye openings at ±``azimuth`` (rad) from +x, level, (2, 3)."""
    return np.array([[np.cos(azimuth), s * np.sin(azimuth), 0.0] for s in (1.0, -1.0)])


def sphere_with_holes(
    radius: float, holes: np.ndarray, hole_radius: float, *, n_lat: int, n_lon: int
) -> Mesh:
    """A UV sphere with round openings: ``holes`` (K, 3) unit centres, ``hole_radius`` metres.

    Faces wholly inside an opening are dropped; vertices inside an opening that still belong to
    a kept face are moved onto the opening's rim, so the rim is a clean circle.
    """
    v, f = uv_sphere(radius, n_lat=n_lat, n_lon=n_lon)
    a = np.arcsin(hole_radius / radius)
    u = v / radius
    inside = np.zeros(len(v), bool)
    for c in holes:
        inside |= np.arccos(np.clip(u @ c, -1, 1)) < a
    f = f[~inside[f].all(axis=1)]
    for c in holes:
        ang = np.arccos(np.clip(u @ c, -1, 1))
        move = np.unique(f[(ang[f] < a).any(axis=1)])
        move = move[ang[move] < a]
        for i in move:
            t = u[i] - (u[i] @ c) * c
            t = t / np.linalg.norm(t) if np.linalg.norm(t) > 1e-9 else np.cross(c, [0, 0, 1.0])
            v[i] = radius * (np.cos(a) * c + np.sin(a) * t)
    f = f[
        np.linalg.norm(np.cross(v[f[:, 1]] - v[f[:, 0]], v[f[:, 2]] - v[f[:, 0]]), axis=1) > 1e-12
    ]
    return _compact(v, f)


def spherical_patch(
    radius: float, *, el_lo: float, el_hi: float, az_half: float, n_el: int, n_az: int
) -> Mesh:
    """A patch of a sphere between two elevations and within ±``az_half`` of +x (radians)."""
    el = np.linspace(el_lo, el_hi, n_el)
    az = np.linspace(-az_half, az_half, n_az)
    e, a = np.meshgrid(el, az, indexing="ij")
    u = np.column_stack(
        [(np.cos(e) * np.cos(a)).ravel(), (np.cos(e) * np.sin(a)).ravel(), np.sin(e).ravel()]
    )
    faces = []
    for i in range(n_el - 1):
        p = i * n_az + np.arange(n_az - 1)
        faces += [
            np.column_stack([p, p + 1, p + n_az + 1]),
            np.column_stack([p, p + n_az + 1, p + n_az]),
        ]
    f = np.concatenate(faces)
    return u * radius, _orient_outward(u, f, u)


def _compact(v: np.ndarray, f: np.ndarray) -> Mesh:
    used = np.unique(f)
    remap = np.full(len(v), -1, np.int64)
    remap[used] = np.arange(len(used))
    return v[used], remap[f]


def shell_mass_properties(mesh: Mesh, mass: float) -> tuple[np.ndarray, np.ndarray]:
    """Centre of mass (3,) and inertia about it (3, 3) of a thin shell of total ``mass``."""
    v, f = mesh
    p0, p1, p2 = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(p1 - p0, p2 - p0), axis=1)
    w = area / area.sum() * mass
    # Each triangle's second moment: exact for a uniform triangle (vertex/midpoint rule).
    mids = [(p0 + p1) / 2, (p1 + p2) / 2, (p2 + p0) / 2]
    com = (w[:, None] * (p0 + p1 + p2) / 3).sum(axis=0) / mass
    inertia = np.zeros((3, 3))
    for m in mids:
        r = m - com
        inertia += (
            (w / 3)[:, None, None]
            * (
                np.einsum("ij,ij->i", r, r)[:, None, None] * np.eye(3)
                - np.einsum("ij,ik->ijk", r, r)
            )
        ).sum(axis=0)
    return np.round(com, 7) + 0.0, np.round(inertia, 9) + 0.0


def obj_text(mesh: Mesh, *, comment: str) -> str:
    """Wavefront OBJ text of ``mesh`` (vertices to 0.1 mm)."""
    v, f = mesh
    lines = [f"# {comment}", f"# {len(v)} vertices, {len(f)} faces; generated, do not edit"]
    lines += [f"v {x:.4f} {y:.4f} {z:.4f}" for x, y, z in v]
    lines += [f"f {a + 1} {b + 1} {c + 1}" for a, b, c in f]
    return "\n".join(lines) + "\n"
