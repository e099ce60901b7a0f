"""Points on spheres in normalised disturbance space, reproducible from a seed.

``sphere_points(n, d, radius, rng)`` draws iid uniform points on ``|u| = radius`` (normalised
Gaussians), the sampling the seed's bisection and the Clopper-Pearson bound assume.
``method="halton"`` gives a randomised low-discrepancy set instead: a Halton sequence with a
random shift (Cranley-Patterson), mapped to Gaussians by the inverse normal CDF, normalised
and randomly rotated (in 2-D: shifted van der Corput angles); each point is still uniform on the sphere, the set covers it more
evenly (fewer clumps and holes) but its points are not independent.
All randomness comes from the ``numpy.random.Generator`` passed in: same seed, same points.
"""

from __future__ import annotations

from statistics import NormalDist

import numpy as np

SAMPLING_METHODS = ("random", "halton")
_PRIMES = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29, 31, 37, 41, 43, 47, 53, 59, 61, 67, 71, 73, 79, 83, 89, 97,
           101, 103, 107, 109, 113)


def _check(n: int, d: int) -> None:
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 0:
        raise ValueError(f"number of points must be an integer >= 0, got {n!r}")
    if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or d < 1:
        raise ValueError(f"dimension must be an integer >= 1, got {d!r}")


def random_directions(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` iid uniform unit vectors in ``d`` dimensions, shape ``(n, d)``."""
    _check(n, d)
    g = rng.standard_normal((n, d))
    norms = np.linalg.norm(g, axis=1, keepdims=True)
    while np.any(norms == 0):  # probability zero, but never divide by it
        bad = norms[:, 0] == 0
        g[bad] = rng.standard_normal((int(bad.sum()), d))
        norms = np.linalg.norm(g, axis=1, keepdims=True)
    return g / norms


def random_rotation(d: int, rng: np.random.Generator) -> np.ndarray:
    """A uniformly random orthogonal ``d x d`` matrix (QR of a Gaussian, signs fixed)."""
    q, r = np.linalg.qr(rng.standard_normal((d, d)))
    return q * np.sign(np.diag(r))


def halton(n: int, d: int, start: int = 1) -> np.ndarray:
    """The first ``n`` points (from index ``start``) of the ``d``-dimensional Halton sequence."""
    _check(n, d)
    if d > len(_PRIMES):
        raise ValueError(f"halton sampling supports up to {len(_PRIMES)} dimensions, got {d}")
    out = np.empty((n, d))
    for j, base in enumerate(_PRIMES[:d]):
        for i in range(n):
            k, f, x = start + i, 1.0, 0.0
            while k > 0:
                f /= base
                x += f * (k % base)
                k //= base
            out[i, j] = x
    return out


def halton_directions(n: int, d: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` randomised low-discrepancy unit vectors (see the module docstring)."""
    _check(n, d)
    if d == 1:
        return random_directions(n, d, rng)
    if d == 2:  # on the circle the van der Corput angles themselves are low-discrepancy
        angle = 2 * np.pi * ((halton(n, 1)[:, 0] + rng.random()) % 1.0)
        return np.column_stack([np.cos(angle), np.sin(angle)])
    u = (halton(n, d) + rng.random(d)) % 1.0
    u = np.clip(u, 1e-12, 1 - 1e-12)
    inv = NormalDist().inv_cdf
    g = np.array([[inv(x) for x in row] for row in u]).reshape(n, d)
    g /= np.linalg.norm(g, axis=1, keepdims=True)
    return g @ random_rotation(d, rng).T


def sphere_points(n: int, d: int, radius: float = 1.0, rng: np.random.Generator | None = None,
                  method: str = "random") -> np.ndarray:
    """``n`` points on the sphere ``|u| = radius`` in ``d`` normalised dimensions."""
    if rng is None:
        raise ValueError("sphere_points needs a numpy.random.Generator (rng=np.random.default_rng(seed))")
    if not radius >= 0:
        raise ValueError(f"radius must be >= 0, got {radius!r}")
    if method == "random":
        return radius * random_directions(n, d, rng)
    if method == "halton":
        return radius * halton_directions(n, d, rng)
    raise ValueError(f"unknown sampling method {method!r}; known: {list(SAMPLING_METHODS)}")


def directions_near(direction: np.ndarray, angle: float, n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` unit vectors scattered around ``direction``: a random tangent step whose
    length is about ``angle`` radians (half-normal per component, so small and large
    steps both occur)."""
    v = np.asarray(direction, dtype=float)
    v = v / np.linalg.norm(v)
    d = len(v)
    if d == 1:
        return np.repeat(v[None, :], n, axis=0)
    z = rng.standard_normal((n, d))
    z -= np.outer(z @ v, v)  # tangent to the sphere at v
    z *= angle / np.sqrt(d - 1)
    out = v + z
    return out / np.linalg.norm(out, axis=1, keepdims=True)


def tangent_basis(v: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """A random orthonormal basis ``(d - 1, d)`` of the sphere's tangent space at unit ``v``."""
    d = len(v)
    q, _ = np.linalg.qr(np.column_stack([v, rng.standard_normal((d, d - 1))]))
    return q[:, 1:].T


def slerp(a: np.ndarray, b: np.ndarray, t: float) -> np.ndarray:
    """The unit vector a fraction ``t`` of the way from ``a`` to ``b`` along their great circle."""
    omega = float(np.arccos(np.clip(a @ b, -1.0, 1.0)))
    if omega < 1e-12:
        return a.copy()
    out = np.sin((1 - t) * omega) * a + np.sin(t * omega) * b
    return out / np.linalg.norm(out)
