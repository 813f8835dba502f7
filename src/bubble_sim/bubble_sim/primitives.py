"""Solid primitives the simulated tools are built of: capsules, boxes, ellipsoids.

Each primitive lives in its tool's frame (metres). Each answers, vectorised over many
rays or points: where a ray first hits it, whether points lie inside it, and its lowest
point along a direction (its support), and it gives a trimesh mesh.
"""

from dataclasses import dataclass

import numpy as np
import trimesh

_EPS = 1e-12


def _first_positive(*candidates):
    """Return, per ray, the smallest candidate t > 0 (inf where none)."""
    t = np.full(candidates[0].shape, np.inf)
    for c in candidates:
        t = np.where((c > _EPS) & (c < t), c, t)
    return t


@dataclass(frozen=True)
class Capsule:
    """The points within `radius` of the segment a-b."""

    a: tuple
    b: tuple
    radius: float

    def ray_hit(self, origins, directions):
        """Return t (N,) of the first hit of rays o + t d (N, 3 each); inf for a miss."""
        a, b, r = np.asarray(self.a), np.asarray(self.b), self.radius
        ba = b - a
        baba = ba @ ba
        oa = origins - a
        bard = directions @ ba
        baoa = oa @ ba
        rdoa = np.einsum('ij,ij->i', directions, oa)
        oaoa = np.einsum('ij,ij->i', oa, oa)
        dd = np.einsum('ij,ij->i', directions, directions)
        qa = baba * dd - bard * bard
        qb = baba * rdoa - baoa * bard
        qc = baba * oaoa - baoa * baoa - r * r * baba
        disc = qb * qb - qa * qc
        with np.errstate(invalid='ignore', divide='ignore'):
            t_side = (-qb - np.sqrt(disc)) / qa
            along = baoa + t_side * bard
            t_side = np.where((disc >= 0) & (qa > _EPS) & (along > 0) & (along < baba),
                              t_side, np.inf)
            caps = []
            for centre in (a, b):
                oc = origins - centre
                hb = np.einsum('ij,ij->i', directions, oc)
                hc = np.einsum('ij,ij->i', oc, oc) - r * r
                h = hb * hb - dd * hc
                caps.append(np.where(h >= 0, (-hb - np.sqrt(h)) / dd, np.inf))
        return _first_positive(t_side, *caps)

    def contains(self, points):
        """Return a (N,) mask of the points (N, 3) inside."""
        a, b = np.asarray(self.a), np.asarray(self.b)
        ba = b - a
        s = np.clip((points - a) @ ba / (ba @ ba), 0.0, 1.0)
        return np.linalg.norm(points - (a + s[:, None] * ba), axis=1) < self.radius

    def support(self, rotation, translation, direction):
        """Return the extreme point (3,) in world along `direction` (unit, world frame).

        `rotation` and `translation` place the tool frame in the world.
        """
        ends = np.array([self.a, self.b]) @ rotation.T + translation
        end = ends[np.argmax(ends @ direction)]
        return end + self.radius * direction

    def mesh(self):
        a, b = np.asarray(self.a), np.asarray(self.b)
        axis = b - a
        length = np.linalg.norm(axis)
        mesh = trimesh.creation.capsule(height=length, radius=self.radius, count=[24, 24])
        align = trimesh.geometry.align_vectors([0, 0, 1], axis / length)
        align[:3, 3] = (a + b) / 2
        mesh.apply_transform(align)
        return mesh


@dataclass(frozen=True)
class Box:
    """A box: centre, half extents along its own axes, and the rotation of those axes."""

    centre: tuple
    half_extents: tuple
    rotation: tuple = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

    def _local(self, points):
        return (points - np.asarray(self.centre)) @ np.asarray(self.rotation)

    def ray_hit(self, origins, directions):
        """Return t (N,) of the first hit of rays o + t d (N, 3 each); inf for a miss."""
        o = self._local(origins)
        d = directions @ np.asarray(self.rotation)
        h = np.asarray(self.half_extents)
        with np.errstate(divide='ignore', invalid='ignore'):
            inv = 1.0 / np.where(np.abs(d) < _EPS, _EPS, d)
            t1, t2 = (-h - o) * inv, (h - o) * inv
        t_near = np.minimum(t1, t2).max(axis=1)
        t_far = np.maximum(t1, t2).min(axis=1)
        hit = (t_far >= np.maximum(t_near, 0.0))
        return np.where(hit & (t_near > _EPS), t_near, np.inf)

    def contains(self, points):
        """Return a (N,) mask of the points (N, 3) inside."""
        return np.all(np.abs(self._local(points)) < np.asarray(self.half_extents), axis=1)

    def support(self, rotation, translation, direction):
        """Return the extreme point (3,) in world along `direction` (unit, world frame)."""
        h = np.asarray(self.half_extents)
        signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        corners = (signs * h) @ np.asarray(self.rotation).T + np.asarray(self.centre)
        world = corners @ rotation.T + translation
        return world[np.argmax(world @ direction)]

    def mesh(self):
        transform = np.eye(4)
        transform[:3, :3] = np.asarray(self.rotation)
        transform[:3, 3] = self.centre
        return trimesh.creation.box(extents=2 * np.asarray(self.half_extents),
                                    transform=transform)


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid with semi-axes `radii` along the tool frame's axes."""

    centre: tuple
    radii: tuple

    def ray_hit(self, origins, directions):
        """Return t (N,) of the first hit of rays o + t d (N, 3 each); inf for a miss."""
        r = np.asarray(self.radii)
        o = (origins - np.asarray(self.centre)) / r
        d = directions / r
        qa = np.einsum('ij,ij->i', d, d)
        qb = np.einsum('ij,ij->i', d, o)
        qc = np.einsum('ij,ij->i', o, o) - 1.0
        disc = qb * qb - qa * qc
        with np.errstate(invalid='ignore'):
            t = np.where(disc >= 0, (-qb - np.sqrt(disc)) / qa, np.inf)
        return _first_positive(t)

    def contains(self, points):
        """Return a (N,) mask of the points (N, 3) inside."""
        scaled = (points - np.asarray(self.centre)) / np.asarray(self.radii)
        return np.einsum('ij,ij->i', scaled, scaled) < 1.0

    def support(self, rotation, translation, direction):
        """Return the extreme point (3,) in world along `direction` (unit, world frame)."""
        n = rotation.T @ direction
        r2 = np.asarray(self.radii) ** 2
        local = np.asarray(self.centre) + r2 * n / np.sqrt(n @ (r2 * n))
        return rotation @ local + translation

    def mesh(self):
        mesh = trimesh.creation.icosphere(subdivisions=3)
        mesh.apply_transform(np.diag([*self.radii, 1.0]))
        mesh.apply_translation(self.centre)
        return mesh
