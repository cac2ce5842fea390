"""Which views to match a reference view against: the source views of multi-view stereo.

A source view is useful when it sees what the reference sees (its viewing direction is close to
the reference's) from far enough away that depth changes move pixels (its baseline, measured as the
triangulation angle at the scene, is not near zero), but not so far that the surfaces look different.
A pure rotation about the reference's centre has no baseline and is never chosen.

The triangulation angle is measured at the REFERENCE POINT ``P = C_i + s * f_i``: the point on the
reference's optical axis (centre ``C_i``, unit forward ``f_i``) at the distance ``s`` of the scene
centre from the camera (the origin of the normalized scene, where the content is). It is the angle
at ``P`` between the rays to ``C_i`` and ``C_j``.

Score of a qualifying view (the larger the better; Goesele et al. 2007's angle weight, times a
falloff with the viewing angle)::

    score = min(tri / TRI_ANGLE_OPT_DEG, 1) ** 2 * (1 - view_angle / max_angle_deg)

so a triangulation angle up to :data:`TRI_ANGLE_OPT_DEG` counts up, beyond it only the viewing
angle counts. Ties are broken by the frame index, so the choice is deterministic.

Cameras are :class:`Camera` tuples (``K``, ``c2w``, ``width``, ``height``; the conventions of
:mod:`nerase.camera`), or anything with ``frames`` of such fields (a :class:`nerase.scene.Scene`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import NamedTuple

import numpy as np

from nerase.camera import in_image, project_points

#: Default number of source views per reference view.
K_NEIGHBOURS = 4
#: Smallest triangulation angle (degrees) at the reference point: a view below it has (nearly) no
#: baseline -- depth hardly moves its pixels -- and is excluded (a pure rotation has 0).
MIN_TRI_ANGLE_DEG = 2.0
#: Largest triangulation angle (degrees): beyond it the surfaces look too different to match.
MAX_TRI_ANGLE_DEG = 45.0
#: Triangulation angle (degrees) from which a wider baseline no longer raises the score.
TRI_ANGLE_OPT_DEG = 10.0
#: Largest angle (degrees) between the viewing directions (optical axes) of the two views.
MAX_VIEW_ANGLE_DEG = 35.0
#: The reference point is at least this far (normalized units) from the reference camera.
MIN_REF_DISTANCE = 0.05


class Camera(NamedTuple):
    """A pinhole camera: 3x3 ``K`` (OpenCV pixels), 4x4 ``c2w`` (OpenCV axes), image size."""

    K: np.ndarray
    c2w: np.ndarray
    width: int
    height: int


def cameras_of(scene_or_cameras) -> list[Camera]:
    """:class:`Camera` tuples of a scene (its ``frames``) or of a sequence of cameras / 4-tuples."""
    frames = getattr(scene_or_cameras, "frames", None)
    if frames is not None:
        return [Camera(np.asarray(f.K, np.float64), np.asarray(f.c2w, np.float64), int(f.width), int(f.height)) for f in frames]
    return [Camera(np.asarray(c[0], np.float64), np.asarray(c[1], np.float64), int(c[2]), int(c[3])) for c in scene_or_cameras]


def _forward(c2w: np.ndarray) -> np.ndarray:
    f = np.asarray(c2w, np.float64)[:3, 2]
    return f / np.linalg.norm(f)


def reference_point(cam: Camera, scene_center: Sequence[float] = (0.0, 0.0, 0.0)) -> np.ndarray:
    """The point on ``cam``'s optical axis at the distance of ``scene_center`` (at least
    :data:`MIN_REF_DISTANCE`): where the triangulation angle is measured."""
    c = cam.c2w[:3, 3]
    s = max(float(np.linalg.norm(np.asarray(scene_center, np.float64) - c)), MIN_REF_DISTANCE)
    return c + s * _forward(cam.c2w)


def view_geometry(ref: Camera, src: Camera, point: np.ndarray) -> tuple[float, float, bool]:
    """``(triangulation angle, viewing angle, point seen)`` of ``src`` for ``ref``: the angle (degrees)
    at ``point`` between the rays to both centres, the angle between the optical axes, and whether
    ``point`` is in front of ``src`` and inside its image."""
    a = ref.c2w[:3, 3] - point
    b = src.c2w[:3, 3] - point
    na, nb = np.linalg.norm(a), np.linalg.norm(b)
    tri = 0.0 if na < 1e-12 or nb < 1e-12 else float(np.degrees(np.arccos(np.clip(a @ b / (na * nb), -1.0, 1.0))))
    view = float(np.degrees(np.arccos(np.clip(_forward(ref.c2w) @ _forward(src.c2w), -1.0, 1.0))))
    uv, z = project_points(point[None], src.K, src.c2w)
    seen = bool(z[0] > 0 and in_image(uv, src.width, src.height)[0])
    return tri, view, seen


def choose_neighbours(
    scene_or_cameras,
    i: int,
    k: int = K_NEIGHBOURS,
    min_baseline_deg: float = MIN_TRI_ANGLE_DEG,
    max_angle_deg: float = MAX_VIEW_ANGLE_DEG,
    max_baseline_deg: float = MAX_TRI_ANGLE_DEG,
    candidates: Sequence[int] | None = None,
    scene_center: Sequence[float] = (0.0, 0.0, 0.0),
) -> list[int]:
    """The (at most) ``k`` best source views for view ``i``, best first; ``[]`` when none qualifies.

    A view qualifies when its triangulation angle at :func:`reference_point` is within
    ``[min_baseline_deg, max_baseline_deg]``, its optical axis is within ``max_angle_deg`` of view
    ``i``'s and the reference point lies in its image. ``candidates`` (indices into the cameras;
    default all) restricts the choice, e.g. to the training frames; ``i`` itself never qualifies.
    Scored as in the module docstring.
    """
    cams = cameras_of(scene_or_cameras)
    ref = cams[i]
    point = reference_point(ref, scene_center)
    scored = []
    for j in range(len(cams)) if candidates is None else candidates:
        if j == i:
            continue
        tri, view, seen = view_geometry(ref, cams[j], point)
        if not seen or tri < min_baseline_deg or tri > max_baseline_deg or view > max_angle_deg:
            continue
        score = min(tri / TRI_ANGLE_OPT_DEG, 1.0) ** 2 * (1.0 - view / max_angle_deg)
        scored.append((-score, int(j)))
    return [j for _, j in sorted(scored)[: max(int(k), 0)]]
