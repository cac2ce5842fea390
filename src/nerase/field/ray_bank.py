"""The training rays of a scene, flattened (:class:`RayBank`): origins, directions, colours,
depth and its confidence, each ray's image and colour-loss weight; synthetic views added."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from nerase.camera import camera_rays
from nerase.io import InputError
from nerase.scene import Scene


@dataclass
class RayBank:
    """All training rays of a scene, flattened: origins, directions, colours, optional depth."""

    origins: np.ndarray
    dirs: np.ndarray
    rgb: np.ndarray
    depth: np.ndarray | None  # ray distance in normalized units, 0 = none
    image: np.ndarray
    #: per ray, the depth's confidence in [0, 1] (estimated depth's; None: every depth counts fully)
    confidence: np.ndarray | None = None
    #: per ray, its colour loss's weight (a synthetic view's may be below a photo's 1; None: all 1)
    weight: np.ndarray | None = None

    @classmethod
    def from_scene(cls, scene: Scene, indices: list[int], exclude_mask: bool = False) -> RayBank:
        o, d, c, dep, img, conf = [], [], [], [], [], []
        with_depth = all(scene.frames[i].depth is not None for i in indices)
        weighted = with_depth and any(scene.frames[i].confidence is not None for i in indices)
        for i in indices:
            f = scene.frames[i]
            oi, di, zs = camera_rays(f.K, f.c2w, f.width, f.height)
            rgb = scene.image(i).reshape(-1, 3).astype(np.float32) / 255.0
            keep = np.ones(len(oi), bool)
            if exclude_mask:
                m = scene.mask(i)
                if m is None:
                    raise InputError(f"{scene.root}: exclude_mask needs masks, frame {f.name} has none")
                keep = ~m.reshape(-1)
            o.append(oi[keep])
            d.append(di[keep])
            c.append(rgb[keep])
            img.append(np.full(int(keep.sum()), i, np.int32))
            if with_depth:
                z = scene.depth(i, normalized=True).reshape(-1)
                dep.append(np.where(z > 0, z / np.maximum(zs, 1e-6), 0.0).astype(np.float32)[keep])
                if weighted:
                    conf.append(scene.confidence(i).reshape(-1)[keep])
        if not o or sum(len(x) for x in o) == 0:
            raise InputError(f"{scene.root}: no training rays (empty scene or every pixel masked)")
        return cls(
            origins=np.concatenate(o),
            dirs=np.concatenate(d),
            rgb=np.concatenate(c),
            depth=np.concatenate(dep) if with_depth else None,
            image=np.concatenate(img),
            confidence=np.concatenate(conf).astype(np.float32) if weighted else None,
        )

    def __len__(self) -> int:
        return len(self.origins)

    def with_views(self, views: list[tuple]) -> RayBank:
        """This bank plus the rays of synthetic views (``(origins, dirs, rgb)`` each, or
        ``(origins, dirs, rgb, weight)`` with the colour loss weight of its rays, 1 without; no
        depth: their depth and confidence are 0, their image index -1)."""
        if not views:
            return self
        weights = [1.0 if len(v) < 4 else v[3] for v in views]
        for w in weights:
            if not (isinstance(w, (int, float, np.floating, np.integer)) and math.isfinite(w) and w >= 0):
                raise ValueError(f"synthetic views: a colour weight must be a number >= 0, got {w!r}")
        o = np.concatenate([self.origins] + [np.asarray(v[0], np.float32) for v in views])
        d = np.concatenate([self.dirs] + [np.asarray(v[1], np.float32) for v in views])
        c = np.concatenate([self.rgb] + [np.asarray(v[2], np.float32).reshape(-1, 3) for v in views])
        if not (len(o) == len(d) == len(c)):
            raise ValueError(f"synthetic views: {len(o)} origins, {len(d)} directions and {len(c)} colours")
        extra = len(o) - len(self)
        pad = np.zeros(extra, np.float32)
        weight = None
        if self.weight is not None or any(w != 1.0 for w in weights):
            own = np.ones(len(self), np.float32) if self.weight is None else self.weight
            weight = np.concatenate([own] + [np.full(len(v[0]), w, np.float32) for v, w in zip(views, weights, strict=True)])
        return RayBank(
            origins=o, dirs=d, rgb=c,
            depth=None if self.depth is None else np.concatenate([self.depth, pad]),
            image=np.concatenate([self.image, np.full(extra, -1, np.int32)]),
            confidence=None if self.confidence is None else np.concatenate([self.confidence, pad]),
            weight=weight,
        )
