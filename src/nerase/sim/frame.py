"""Render one frame of a scene together with its removal ground truth.

For each shutter sample the renderer casts one primary ray per pixel against every surface (keeping
each surface's hit distance), shades the full scene, then derives, for each object k, the scene
without k by re-shading only what k changes: the pixels whose first hit was k (they now see what is
behind it) and, with shadows, the pixels that k shadowed (re-lit with k taken out of the occluders).
Every other pixel keeps the full render's value, which is exactly what a fresh render of the scene
without k would compute there: shading is a per-pixel function of the first hit and of which
occluders block its shadow rays. The scene without any object is derived the same way.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from nerase.sim.camera import Intrinsics
from nerase.sim.geometry import intersect_culled, mul3
from nerase.sim.scene import FIRST_OBJECT, SUPPORT, SimScene
from nerase.sim.shading import Shader


@dataclass
class FrameRender:
    """Linear-RGB images and ground truth of one frame (arrays are H x W [x 3])."""

    color: np.ndarray  # full scene, averaged over the shutter samples
    removed: list[np.ndarray]  # per object: the scene without it
    removed_all: np.ndarray  # the scene without any object
    depth: np.ndarray  # z-depth (m) at the frame's own time; 0 = no hit
    hit: np.ndarray  # surface index of the first hit at the frame's own time
    coverage: np.ndarray  # (K, H, W) fraction of shutter samples whose first hit is object k
    masks: np.ndarray  # (K, H, W) bool: k is the first hit in some shutter sample or at the frame time
    segm: np.ndarray  # (H, W) uint8: 0 background, else 1 + the object covering most of the pixel
    shadow: np.ndarray | None  # (K, H, W) bool: outside k's mask, shading changed by k's shadow


@dataclass
class _Shaded:
    color: np.ndarray
    ambient: np.ndarray
    direct: np.ndarray
    occ: np.ndarray | None  # (len(occluders), n, S) blocked shadow rays


class FrameRenderer:
    """Renders frames of ``scene`` seen through ``intr``; counts rays in ``counters``."""

    def __init__(self, scene: SimScene, intr: Intrinsics, shader: Shader):
        self.scene = scene
        self.intr = intr
        self.shader = shader
        self.rays_cam = intr.pixel_rays()
        self.n_surf = len(scene.surfaces)
        self.n_obj = len(scene.objects)
        self.counters = {"primary_rays": 0, "shadow_rays": 0, "shutter_samples": 0}

    # -- primary rays -------------------------------------------------------------------------------

    def _cast(self, c2w: np.ndarray, surfaces: list[int] | None = None):
        """Hit distance and aux of every pixel's ray against every surface: (G, N) each.

        With ``surfaces``, only those are cast against (the others' rows stay at inf) and the rays are
        not counted as primary rays.
        """
        center = c2w[:3, 3]
        dirs = mul3(self.rays_cam, c2w[:3, :3].T)
        n = dirs.shape[0]
        t = np.full((self.n_surf, n), np.inf)
        aux = np.zeros((self.n_surf, n), np.int64)
        for g, surf in enumerate(self.scene.surfaces):
            if surfaces is not None and g not in surfaces:
                continue
            if g >= FIRST_OBJECT:
                t[g], aux[g] = intersect_culled(surf.prim, center[None, :], dirs)
            else:
                t[g], aux[g] = surf.prim.intersect(center[None, :], dirs)
        if surfaces is None:
            self.counters["primary_rays"] += n
        return center, dirs, t, aux

    def max_depth(self, c2w: np.ndarray, surfaces: list[int]) -> float:
        """The largest z-depth of the image seen from ``c2w`` when only ``surfaces`` exist."""
        _, _, t, _ = self._cast(c2w, surfaces)
        z = t.min(axis=0)
        z = z[np.isfinite(z)]
        return float(z.max()) if z.size else 0.0

    def depth(self, c2w: np.ndarray, surfaces: list[int] | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Z-depth (0 = no hit) and first-hit surface index of every pixel, as (H, W) arrays (only
        ``surfaces`` there, when given)."""
        _, _, t, _ = self._cast(c2w, surfaces)
        hit = np.argmin(t, axis=0)
        z = t[hit, np.arange(t.shape[1])]
        shape = (self.intr.height, self.intr.width)
        return np.where(np.isfinite(z), z, 0.0).reshape(shape), hit.reshape(shape)

    # -- shading ------------------------------------------------------------------------------------

    def _shade(self, center, dirs, t, aux, pix, surf_of_pix, occluders, sdirs) -> _Shaded:
        """Shade pixels ``pix`` whose first hit is surface ``surf_of_pix``, with these occluders."""
        n = pix.size
        d = dirs[pix]
        tt = t[surf_of_pix, pix]
        points = center + tt[:, None] * d
        albedo = np.zeros((n, 3))
        normals = np.zeros((n, 3))
        spec = np.zeros(n)
        for g in np.unique(surf_of_pix):
            sel = surf_of_pix == g
            surf = self.scene.surfaces[g]
            a = aux[g, pix[sel]]
            normals[sel] = surf.prim.normals(points[sel], d[sel], a)
            albedo[sel] = surf.albedo_fn(points[sel], a)
            spec[sel] = surf.specular
        terms = self.shader.terms(albedo, normals, d, spec)
        occ = None
        if self.shader.shadows:
            prims = [self.scene.surfaces[g].prim for g in occluders]
            # a convex shape cannot shadow itself: what a jittered (soft-shadow) ray meets below its
            # own tangent plane is the light's horizon, which the Lambert term already has
            skip = [
                (surf_of_pix == g) if getattr(self.scene.surfaces[g].prim, "convex", False) else np.zeros(n, bool)
                for g in occluders
            ]
            occ = self.shader.occlusion(points, normals, terms.lit, prims, sdirs[pix], self.counters, skip)
            vis = self._visibility(occ)
            color = terms.color(vis)
        else:
            color = terms.color()
        return _Shaded(color, terms.ambient, terms.direct, occ)

    @staticmethod
    def _visibility(occ: np.ndarray) -> np.ndarray:
        """Fraction of shadow rays not blocked by any of the occluders in ``occ`` (J, n, S)."""
        s = occ.shape[2]
        if occ.shape[0] == 0:
            return np.ones(occ.shape[1])
        return np.count_nonzero(~occ.any(axis=0), axis=1) / s

    def _without(self, center, dirs, t, aux, hit, full: _Shaded, casters, gone, sdirs):
        """Colours (N, 3) of the scene without the surfaces ``gone``, derived from the full render.

        Also returns the pixels outside ``gone``'s hits whose shading its shadow changed (None
        without the shadows effect).
        """
        col = full.color.copy()
        mine = np.isin(hit, gone)
        pix = np.flatnonzero(mine)
        if pix.size:
            keep = [s for s in range(self.n_surf) if s not in gone]
            behind = np.asarray(keep)[np.argmin(t[keep][:, pix], axis=0)]
            rest = [c for c in casters if c not in gone]
            col[pix] = self._shade(center, dirs, t, aux, pix, behind, rest, sdirs).color
        changed = None
        if full.occ is not None:
            removed = np.isin(casters, gone)
            kept = full.occ[~removed]
            changed = (full.occ[removed].any(axis=0) & ~kept.any(axis=0)).any(axis=1) & ~mine
            ch = np.flatnonzero(changed)
            if ch.size:
                col[ch] = full.ambient[ch] + full.direct[ch] * self._visibility(kept[:, ch])[:, None]
        return col, changed

    def _sample(self, c2w: np.ndarray, gen: np.random.Generator | None):
        """One shutter sample: full, per-object-removed and all-removed colours (flattened)."""
        center, dirs, t, aux = self._cast(c2w)
        n = dirs.shape[0]
        rows = np.arange(n)
        hit = np.argmin(t, axis=0)
        objs = list(range(FIRST_OBJECT, self.n_surf))
        casters = [SUPPORT, *objs]  # the support shadows e.g. the room floor under a table
        sdirs = self.shader.shadow_dirs(n, gen) if self.shader.shadows else None
        full = self._shade(center, dirs, t, aux, rows, hit, casters, sdirs)
        removed, shadow = [], []
        for g in objs:
            col, changed = self._without(center, dirs, t, aux, hit, full, casters, [g], sdirs)
            removed.append(col)
            shadow.append(changed)
        removed_all, _ = self._without(center, dirs, t, aux, hit, full, casters, objs, sdirs)
        z = t[hit, rows]
        return full.color, removed, removed_all, hit, np.where(np.isfinite(z), z, 0.0), shadow

    # -- a frame ------------------------------------------------------------------------------------

    def render(self, sample_poses: list[np.ndarray], frame_pose: np.ndarray, gens: list | None = None) -> FrameRender:
        """Render a frame whose colour integrates ``sample_poses``; depth and ``hit`` use ``frame_pose``.

        ``gens`` gives one generator per sample for the soft-shadow ray jitter (unused otherwise).
        """
        h, w, k = self.intr.height, self.intr.width, self.n_obj
        s = len(sample_poses)
        color = removed_all = None
        removed = [None] * k
        cover = np.zeros((k, h * w))
        shadow = np.zeros((k, h * w), bool) if self.shader.shadows else None
        depth = hit_frame = None
        for i, pose in enumerate(sample_poses):
            gen = gens[i] if gens is not None else None
            c, rem, rem_all, hit, z, sh = self._sample(pose, gen)
            color = c if color is None else color + c
            removed_all = rem_all if removed_all is None else removed_all + rem_all
            for j in range(k):
                removed[j] = rem[j] if removed[j] is None else removed[j] + rem[j]
                cover[j] += hit == FIRST_OBJECT + j
                if shadow is not None:
                    shadow[j] |= sh[j]
            if np.array_equal(pose, frame_pose):
                depth, hit_frame = z, hit
            self.counters["shutter_samples"] += 1
        if s > 1:
            color, removed_all = color / s, removed_all / s
            removed = [r / s for r in removed]
            cover /= s
        if depth is None:
            depth, hit_frame = (a.ravel() for a in self.depth(frame_pose))
        masks = (cover > 0) | (hit_frame[None, :] == FIRST_OBJECT + np.arange(k)[:, None])
        at_frame = np.where(hit_frame >= FIRST_OBJECT, hit_frame - FIRST_OBJECT + 1, 0)
        segm = np.where(cover.max(axis=0) > 0, np.argmax(cover, axis=0) + 1, at_frame) if k else at_frame
        if shadow is not None:
            shadow &= ~masks
            shadow = shadow.reshape(k, h, w)
        return FrameRender(
            color=color.reshape(h, w, 3),
            removed=[r.reshape(h, w, 3) for r in removed],
            removed_all=removed_all.reshape(h, w, 3),
            depth=depth.reshape(h, w),
            hit=hit_frame.reshape(h, w),
            coverage=cover.reshape(k, h, w),
            masks=masks.reshape(k, h, w),
            segm=segm.astype(np.uint8).reshape(h, w),
            shadow=shadow,
        )
