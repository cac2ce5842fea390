"""Edits of an object as rigid placements: 4x4 maps from where the object is to where it goes.

An :class:`Edit` (one entry of a scene's ``edits``) names what happens to an object standing on a
support plane: ``remove`` (no placement), ``move`` (slide by ``offset``), ``rotate`` (turn by
``angle_deg`` about the support's normal through the object's centre), ``flip`` (its mirror image
about the vertical plane through its centre whose normal is ``normal``) or ``duplicate`` (the
object kept and a copy slid by ``offset`` and turned by ``angle_deg``). :meth:`Edit.matrices`
turns it into one 4x4 affine map per copy of the object that the edited scene holds, for an
object centre and an upward support normal: ``target = M @ source`` in homogeneous coordinates.

Offsets and normals are world vectors; their components along the support normal are dropped
(objects slide on the support, mirror planes stand on it), and :meth:`Edit.matrices` reports
what it kept. The maps are the same for the pipeline (the isolated object's centre, the fitted
plane) and for the simulator's truth (the object's true centre and plane), so an edit scores
the pipeline's estimate of both.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from nerase.camera import rodrigues
from nerase.io import InputError

KINDS = ("remove", "move", "rotate", "flip", "duplicate")

#: the keys each kind reads (besides ``name`` and ``kind``)
USES = {"remove": (), "move": ("offset",), "rotate": ("angle_deg",), "flip": ("normal",),
        "duplicate": ("offset", "angle_deg")}

#: a flip's mirror normal must keep at least this share of its length once the support normal's
#: component is dropped (a normal along the support's would mirror the object into the support)
MIN_HORIZONTAL = 0.1


@dataclass
class Edit:
    """One edit of a scene's ``edits`` (config scene option, :mod:`module docstring <nerase.placement>`)."""

    name: str
    kind: str
    offset: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0])
    angle_deg: float = 0.0
    normal: list[float] | None = None

    @classmethod
    def from_dict(cls, d: dict, where: str = "edits") -> Edit:
        """An edit from its config entry; an :class:`InputError` naming ``where`` and the key when
        a key is unknown or a value is not what the kind needs."""
        if not isinstance(d, dict):
            raise InputError(f"{where}: an edit is a mapping, got {type(d).__name__}")
        unknown = sorted(set(d) - {"name", "kind", "offset", "angle_deg", "normal"})
        if unknown:
            raise InputError(f"{where}: unknown key(s) {', '.join(unknown)}")
        name = d.get("name")
        if not isinstance(name, str) or not name.replace("_", "").replace("-", "").isalnum():
            raise InputError(f"{where}: name must be letters, digits, '_' or '-', got {name!r}")
        where = f"{where} {name}"
        kind = d.get("kind")
        if kind not in KINDS:
            raise InputError(f"{where}: kind must be one of {', '.join(KINDS)}, got {kind!r}")
        unused = sorted(set(d) - {"name", "kind"} - set(USES[kind]))
        if unused:
            raise InputError(f"{where}: a {kind} takes no {', '.join(unused)} (it reads {', '.join(USES[kind]) or 'nothing'})")
        e = cls(name=name, kind=kind, offset=d.get("offset") or [0.0, 0.0, 0.0], angle_deg=d.get("angle_deg", 0.0),
                normal=d.get("normal"))
        try:
            offset = np.asarray(e.offset, np.float64)
            angle = float(e.angle_deg)
        except (TypeError, ValueError):
            raise InputError(f"{where}: offset must be 3 numbers and angle_deg a number, got {e.offset!r}, "
                             f"{e.angle_deg!r}") from None
        if offset.shape != (3,) or not np.all(np.isfinite(offset)) or not np.isfinite(angle):
            raise InputError(f"{where}: offset must be 3 finite numbers and angle_deg finite, got "
                             f"{e.offset!r}, {e.angle_deg!r}")
        if kind == "move" and not np.any(offset):
            raise InputError(f"{where}: a move needs a non-zero offset (world units)")
        if kind == "rotate" and angle % 360.0 == 0.0:
            raise InputError(f"{where}: a rotate needs angle_deg that is not a whole turn")
        if kind == "duplicate" and not np.any(offset):
            raise InputError(f"{where}: a duplicate needs a non-zero offset (the copy would sit on the object)")
        if e.normal is not None:
            n = np.asarray(e.normal, np.float64)
            if n.shape != (3,) or not np.all(np.isfinite(n)) or np.linalg.norm(n) == 0.0:
                raise InputError(f"{where}: normal must be 3 finite numbers, not all zero, got {e.normal!r}")
        if kind == "flip" and e.normal is None:
            raise InputError(f"{where}: a flip needs the mirror plane's normal (normal: a world vector "
                             "along the support)")
        e.offset, e.angle_deg = offset.tolist(), angle
        return e

    def matrices(self, center, up, where: str = "") -> tuple[list[np.ndarray], dict]:
        """The placements of the edited scene's copies of the object (4x4, ``target = M @ source``)
        for an object centred at ``center`` on a support whose upward unit normal is ``up``, and
        what was kept of the edit's vectors (``offset`` and ``normal`` along the support)."""
        c = np.asarray(center, np.float64)
        n = np.asarray(up, np.float64) / np.linalg.norm(up)
        offset = np.asarray(self.offset, np.float64)
        offset = offset - n * (offset @ n)
        info = {"offset": offset.tolist(), "dropped_offset": float(np.asarray(self.offset) @ n)}
        if self.kind == "remove":
            return [], info
        if self.kind == "move":
            return [translation(offset)], info
        if self.kind == "rotate":
            return [turn(c, n, self.angle_deg)], info
        if self.kind == "flip":
            m = np.asarray(self.normal, np.float64)
            mh = m - n * (m @ n)
            if np.linalg.norm(mh) < MIN_HORIZONTAL * np.linalg.norm(m):
                raise InputError(f"{where}edit {self.name}: the mirror normal {self.normal} is along the support's "
                                 f"normal {n.round(3).tolist()}: a mirror plane stands on the support")
            info["normal"] = (mh / np.linalg.norm(mh)).tolist()
            return [mirror(c, mh)], info
        return [np.eye(4), translation(offset) @ turn(c, n, self.angle_deg)], info


def translation(offset) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = offset
    return m


def turn(center, axis, angle_deg: float) -> np.ndarray:
    """The rotation by ``angle_deg`` about the line through ``center`` along ``axis``."""
    c = np.asarray(center, np.float64)
    m = np.eye(4)
    m[:3, :3] = rodrigues(axis, np.deg2rad(angle_deg))
    m[:3, 3] = c - m[:3, :3] @ c
    return m


def mirror(center, normal) -> np.ndarray:
    """The reflection about the plane through ``center`` with ``normal`` (det -1)."""
    c = np.asarray(center, np.float64)
    k = np.asarray(normal, np.float64) / np.linalg.norm(normal)
    m = np.eye(4)
    m[:3, :3] = np.eye(3) - 2.0 * np.outer(k, k)
    m[:3, 3] = c - m[:3, :3] @ c
    return m


def similarity(scale: float, center) -> np.ndarray:
    """The map ``x -> scale * (x - center)`` (4x4), e.g. a scene's world-to-normalized map."""
    m = np.eye(4) * scale
    m[3, 3] = 1.0
    m[:3, 3] = -scale * np.asarray(center, np.float64)
    return m


def conjugate(m: np.ndarray, to_frame: np.ndarray) -> np.ndarray:
    """``m`` (a map in one frame) expressed in another: ``to_frame @ m @ inv(to_frame)``."""
    return to_frame @ m @ np.linalg.inv(to_frame)
