"""Camera walking (NeRF This!, section 2.1 and Algorithm 1): new views near the capture that look
at the scene's surfaces from elsewhere, found from a field's rendered depth alone.

From a camera and its rendered z-depth:

1. the surface point X at the image centre and its normal, from the depth's central differences:
   the centre pixel's four neighbours are lifted to 3D (:func:`~nerase.camera.lift_depth`) and the
   normal is the cross product of the two central-difference tangents, turned towards the camera
   (the paper's "depth gradient augmented into a 3D vector", made exact for any intrinsics);
2. the camera centre moved by ``step`` along that normal plus a seeded random component
   (``jitter`` times a random unit vector, then rescaled to ``step``);
3. the camera turned to look at X again by the smallest rotation from its old viewing direction to
   the new one (:func:`~nerase.camera.rotation_between`: Rodrigues' formula on the axis the paper
   writes as a skew-symmetric cross-product matrix); a small walk changes its roll little.

A walked camera must stay inside the scene bounds, on the side of the surface it saw, and at
least ``min_distance`` from X; a move that does not is redrawn (other random components) up to
``tries`` times. What cannot give a valid camera is a skip with its reason, never a NaN: no finite
positive depth near the centre (the nearest valid pixel within ``window`` is used), too little
opacity there, a depth edge (a neighbour's depth off the centre's by more than ``max_jump`` of
it: the normal would join two surfaces), a degenerate normal, or no move that stays in bounds.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from nerase.camera import lift_depth, rotation_between

log = logging.getLogger("nerase.boost")


@dataclass(frozen=True)
class WalkConfig:
    """Camera walking's constants (normalized scene units)."""

    step: float = 0.15  # how far a walked camera moves per walk step
    jitter: float = 0.5  # the random component's size against the normal's (0: along the normal)
    steps: int = 1  # walk steps per walked view (each from the last one's own rendered depth)
    window: int = 4  # pixels around the centre searched for a valid depth
    min_acc: float = 0.5  # the opacity a centre pixel needs for its depth to count as a surface
    max_jump: float = 0.1  # a neighbour's depth off the centre's by more than this share: a depth edge
    min_distance: float = 0.1  # a walked camera stays at least this far from the surface point
    #: a walked camera's centre stays inside [-bounds, bounds]^3; the normalization puts the content in
    #: [-1, 1]^3 and inward-facing captures' cameras reach its faces (fox: 1.0), so the default leaves room
    bounds: float = 1.25
    tries: int = 8  # random components drawn before a move is given up

    def __post_init__(self) -> None:
        for name in ("step", "min_distance", "bounds", "max_jump"):
            if not (np.isfinite(getattr(self, name)) and getattr(self, name) > 0):
                raise ValueError(f"walk {name} must be a positive number, got {getattr(self, name)!r}")
        if not (np.isfinite(self.jitter) and self.jitter >= 0):
            raise ValueError(f"walk jitter must be >= 0, got {self.jitter!r}")
        if self.steps < 1 or self.tries < 1 or self.window < 1:
            raise ValueError(f"walk steps, tries and window must be >= 1, got {self.steps}, {self.tries}, {self.window}")


@dataclass(frozen=True)
class Surface:
    """The surface a camera looks at: the point (world), its unit normal (towards the camera) and
    the pixel it was read at."""

    point: np.ndarray
    normal: np.ndarray
    pixel: tuple[int, int]


def centre_surface(depth: np.ndarray, K: np.ndarray, c2w: np.ndarray, acc: np.ndarray | None = None,
                   window: int = 4, min_acc: float = 0.5, max_jump: float = 0.1) -> tuple[Surface | None, str]:
    """The surface at the image centre of a z-depth map ``depth`` [H, W] seen by (``K``, ``c2w``).

    The centre is the pixel nearest the principal point (on the optical axis), or the nearest one
    to it within ``window`` whose depth and its four neighbours' are finite and positive, within
    ``max_jump`` (relative) of each other (no depth edge), and whose opacity ``acc`` is at least
    ``min_acc``. Returns ``(surface, "")`` or ``(None, reason)``."""
    z = np.asarray(depth, np.float64)
    h, w = z.shape
    if h < 3 or w < 3:
        return None, f"depth map {w}x{h} too small for central differences"
    ok = np.isfinite(z) & (z > 0)
    if acc is not None:
        ok &= np.asarray(acc, np.float64) >= min_acc
    cu = int(np.clip(np.rint(K[0][2]), 1, w - 2))
    cv = int(np.clip(np.rint(K[1][2]), 1, h - 2))
    offsets = sorted(((du, dv) for du in range(-window, window + 1) for dv in range(-window, window + 1)),
                     key=lambda o: (o[0] ** 2 + o[1] ** 2, o))
    for du, dv in offsets:
        u, v = cu + du, cv + dv
        if not (1 <= u < w - 1 and 1 <= v < h - 1):
            continue
        if not (ok[v, u] and ok[v, u - 1] and ok[v, u + 1] and ok[v - 1, u] and ok[v + 1, u]):
            continue
        us = np.array([u, u - 1, u + 1, u, u], np.float64)
        vs = np.array([v, v, v, v - 1, v + 1], np.float64)
        zs = z[vs.astype(int), us.astype(int)]
        if np.abs(zs[1:] - zs[0]).max() > max_jump * zs[0]:
            continue
        p = lift_depth(zs, K, c2w, us, vs)
        n = np.cross(p[2] - p[1], p[4] - p[3])
        nn = np.linalg.norm(n)
        if not np.isfinite(nn) or nn < 1e-12:
            continue
        n /= nn
        if n @ (np.asarray(c2w, np.float64)[:3, 3] - p[0]) < 0:
            n = -n
        return Surface(p[0], n, (u, v)), ""
    what = "finite positive depth" + (f" with opacity >= {min_acc}" if acc is not None else "")
    return None, f"no pixel within {window} of the centre has {what}, no depth edge and a usable normal"


def walk_camera(c2w: np.ndarray, surface: Surface, cfg: WalkConfig,
                rng: np.random.Generator) -> tuple[np.ndarray | None, str]:
    """One walk step: ``c2w`` (4x4) moved by ``cfg.step`` along the surface normal plus a random
    component, turned to look at the surface point; the new centre stays in bounds, in front of
    the surface (on its normal's side) and ``min_distance`` from the point. Returns
    ``(new c2w, "")`` or ``(None, reason)``."""
    c2w = np.asarray(c2w, np.float64)
    centre, forward = c2w[:3, 3], c2w[:3, 2]
    for _ in range(cfg.tries):
        r = rng.normal(size=3)
        r /= max(np.linalg.norm(r), 1e-12)
        move = surface.normal + cfg.jitter * r
        nm = np.linalg.norm(move)
        if nm < 1e-9:
            continue
        new = centre + cfg.step * move / nm
        to_point = surface.point - new
        dist = np.linalg.norm(to_point)
        if dist < cfg.min_distance or np.abs(new).max() > cfg.bounds or surface.normal @ (new - surface.point) <= 0:
            continue
        out = np.eye(4)
        out[:3, :3] = rotation_between(forward, to_point) @ c2w[:3, :3]
        out[:3, 3] = new
        return out, ""
    return None, (f"no move of {cfg.step} in {cfg.tries} tries stays inside [-{cfg.bounds}, {cfg.bounds}]^3, "
                  f"in front of the surface and {cfg.min_distance} from it")


def walk(c2w: np.ndarray, K: np.ndarray, render: Callable[[np.ndarray], dict], cfg: WalkConfig,
         rng: np.random.Generator, first: dict | None = None) -> dict:
    """Walk ``cfg.steps`` steps from the camera ``c2w`` (intrinsics ``K``).

    ``render(c2w) -> {"depth": z-depth [H, W], "acc": [H, W]}`` renders the field from a pose (the
    walk's only contact with the field); ``first``: that render for ``c2w`` when the caller has it.
    Returns ``{"c2w": the walked pose or None, "steps": steps made, "surface": the last surface
    point, "reason": why it stopped early ("" when it did not)}``; a stop after at least one step
    keeps the last good pose."""
    cur = np.asarray(c2w, np.float64)
    out = {"c2w": None, "steps": 0, "surface": None, "reason": ""}
    r = first
    for k in range(cfg.steps):
        r = r if r is not None else render(cur)
        surf, why = centre_surface(r["depth"], K, cur, r.get("acc"), cfg.window, cfg.min_acc, cfg.max_jump)
        new = None
        if surf is not None:
            new, why = walk_camera(cur, surf, cfg, rng)
        if new is None:
            out["reason"] = f"step {k + 1}: {why}"
            log.info("camera walk stopped at step %d of %d: %s", k + 1, cfg.steps, why)
            break
        cur, r = new, None
        out.update(c2w=cur, steps=k + 1, surface=surf.point)
    return out
