"""Analytic ray casting of capsules and ellipsoids (whole, or cut by a plane): the exact
silhouettes of the synthetic body.

Hand-written because no dependency-light library ray-casts a few analytic primitives per pixel;
the formulas are the standard closed-form ray/capsule and ray/ellipsoid intersections.
Everything is vectorized over rays: origins ``(N, 3)`` or ``(3,)``, unit directions ``(N, 3)``,
hit distances ``(N,)`` (``inf`` for a miss).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Capsule:
    """Points within ``radius`` of the segment ``a``-``b`` (metres)."""

    a: np.ndarray
    b: np.ndarray
    radius: float

    @property
    def bounds(self) -> tuple[np.ndarray, float]:
        """Bounding sphere (centre (3,), radius)."""
        return (self.a + self.b) / 2, float(np.linalg.norm(self.b - self.a) / 2 + self.radius)

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        # The capsule lies inside the infinite cylinder about its axis, so where the ray enters
        # that cylinder between the end planes, the entry is the hit; otherwise the hit is the
        # nearer of the two end spheres.
        ba = self.b - self.a
        oa = origin - self.a
        baba = ba @ ba
        bard = dirs @ ba
        baoa = oa @ ba
        rdoa = np.sum(dirs * oa, axis=-1)
        oaoa = np.sum(oa * oa, axis=-1)
        r2 = self.radius ** 2
        t = np.full(dirs.shape[0], np.inf)
        if baba > 0:
            qa = baba - bard * bard
            qb = baba * rdoa - baoa * bard
            qc = baba * oaoa - baoa * baoa - r2 * baba
            h = qb * qb - qa * qc
            ok = (h >= 0) & (qa > 1e-12 * baba)
            safe_qa = np.where(ok, qa, 1.0)
            tc = np.where(ok, (-qb - np.sqrt(np.where(ok, h, 0.0))) / safe_qa, np.inf)
            y = baoa + np.where(ok, tc, 0.0) * bard
            side = ok & (y > 0) & (y < baba) & (tc > 0)
            t[side] = tc[side]
            rest = ~side & (h >= 0)
        else:
            rest = np.ones(dirs.shape[0], bool)
        if np.any(rest):
            o = origin if origin.ndim == 1 else origin[rest]
            t[rest] = np.minimum(sphere_hit(o, dirs[rest], self.a, r2),
                                 sphere_hit(o, dirs[rest], self.b, r2))
        return t

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (N, 3) lies in the capsule (N,) bool."""
        ba = self.b - self.a
        h = np.clip((points - self.a) @ ba / max(ba @ ba, 1e-18), 0.0, 1.0)
        return np.linalg.norm(points - self.a - h[:, None] * ba, axis=1) <= self.radius

    def normals(self, points: np.ndarray) -> np.ndarray:
        ba = self.b - self.a
        pa = points - self.a
        h = np.clip(pa @ ba / max(ba @ ba, 1e-18), 0.0, 1.0)
        n = pa - h[:, None] * ba
        return n / np.linalg.norm(n, axis=1, keepdims=True).clip(1e-12)


@dataclass(frozen=True)
class Ellipsoid:
    """An ellipsoid: ``centre`` (3,), ``axes`` (3, 3) with unit axis directions as columns,
    ``semi`` (3,) semi-axis lengths along them (metres)."""

    centre: np.ndarray
    axes: np.ndarray
    semi: np.ndarray

    @property
    def bounds(self) -> tuple[np.ndarray, float]:
        return self.centre, float(np.max(self.semi))

    def _to_unit(self, v: np.ndarray) -> np.ndarray:
        return (v @ self.axes) / self.semi

    def span(self, origin: np.ndarray, dirs: np.ndarray):
        """(entry, exit, hit): the ray distances (N,) where each ray enters and leaves the
        ellipsoid, and whether it meets it at all (N,) bool."""
        o = self._to_unit(origin - self.centre)
        d = self._to_unit(dirs)
        qa = np.sum(d * d, axis=-1)
        qb = np.sum(o * d, axis=-1)
        qc = np.sum(o * o, axis=-1) - 1.0
        h = qb * qb - qa * qc
        ok = h >= 0
        root = np.sqrt(np.where(ok, h, 0.0))
        with np.errstate(invalid="ignore"):
            return (-qb - root) / qa, (-qb + root) / qa, ok

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        t, _, ok = self.span(origin, dirs)
        return np.where(ok & (t > 0), t, np.inf)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (N, 3) lies in the ellipsoid (N,) bool."""
        return np.sum(self._to_unit(points - self.centre) ** 2, axis=1) <= 1.0

    def normals(self, points: np.ndarray) -> np.ndarray:
        local = self._to_unit(points - self.centre) / self.semi
        n = local @ self.axes.T
        return n / np.linalg.norm(n, axis=1, keepdims=True).clip(1e-12)


@dataclass(frozen=True)
class CutEllipsoid:
    """The part of ``ellipsoid`` on the side of the plane through ``point`` (3,) that the unit
    ``normal`` (3,) points away from: points x with (x - point) . normal <= 0 (metres).

    Two of them joined on one plane make a bent torso: the lower half of an ellipsoid along
    the lower spine and the upper half of one along the upper spine, both centred on the
    chest, cut where they meet (a mitre joint); with a straight spine they make the whole
    ellipsoid again."""

    ellipsoid: Ellipsoid
    point: np.ndarray
    normal: np.ndarray

    @property
    def bounds(self) -> tuple[np.ndarray, float]:
        return self.ellipsoid.bounds

    def intersect(self, origin: np.ndarray, dirs: np.ndarray) -> np.ndarray:
        t0, t1, ok = self.ellipsoid.span(origin, dirs)
        # the ray's side of the plane: s(t) = s0 + t * sd <= 0
        s0 = np.broadcast_to((origin - self.point) @ self.normal, t0.shape)
        sd = dirs @ self.normal
        cross = -s0 / np.where(sd != 0, sd, 1.0)
        enter = np.where(sd < 0, np.maximum(t0, cross), t0)
        leave = np.where(sd > 0, np.minimum(t1, cross), t1)
        ok &= (enter <= leave) & ~((sd == 0) & (s0 > 0))
        return np.where(ok & (enter > 0), enter, np.inf)

    def inside(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (N, 3) lies in the cut ellipsoid (N,) bool."""
        return self.ellipsoid.inside(points) & ((points - self.point) @ self.normal <= 0)

    def normals(self, points: np.ndarray) -> np.ndarray:
        """Outward normals (N, 3): the plane's where a point lies on the cut, else the
        ellipsoid's."""
        n = self.ellipsoid.normals(points)
        on_cut = np.abs((points - self.point) @ self.normal) < 1e-9
        n[on_cut] = self.normal
        return n


def sphere_hit(origin: np.ndarray, dirs: np.ndarray, centre: np.ndarray, r2: float) -> np.ndarray:
    """Nearest positive hit distance of unit rays with the sphere (``inf`` for a miss)."""
    oc = origin - centre
    b = np.sum(dirs * oc, axis=-1)
    c = np.sum(oc * oc, axis=-1) - r2
    h = b * b - c
    ok = h >= 0
    t = -b - np.sqrt(np.where(ok, h, 0.0))
    return np.where(ok & (t > 0), t, np.inf)
