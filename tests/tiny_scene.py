"""The tests' one tiny simulated scene: a box on a floor under a dome, seen from an orbit above.

:func:`tiny_spec` builds a simulator spec from the shared pieces (:func:`box`, :func:`floor`,
:func:`dome`, :func:`orbit`); each test module passes exactly what its scene differs in (the numeric
tolerances of the tests are tuned to those scenes, so a change to a default here changes them all).
:func:`red_box_spec` is the mask tests' variant (a red box on a grey floor, colours a segmenter can
tell apart). :func:`simulate_and_import` renders a spec and imports the capture as a scene.
"""

from __future__ import annotations

from pathlib import Path

from nerase.importers import import_scene
from nerase.scene import Scene
from nerase.sim.render import simulate
from nerase.sim.spec import validate_spec

#: The box's size in metres (x, y, z).
BOX_SIZE = (0.2, 0.14, 0.12)
#: The mask tests' box and floor colours.
RED = (0.9, 0.15, 0.1)
GREY = (0.5, 0.5, 0.5)


def _given(**keys) -> dict:
    """``keys`` without the ones set to None (None: leave the key out, the schema's default applies)."""
    return {k: v for k, v in keys.items() if v is not None}


def box(*, name: str = "box", size=BOX_SIZE, yaw_deg=20, texture="checker", **more) -> dict:
    """The box object: 0.2 x 0.14 x 0.12 m, turned 20 degrees, checker textured."""
    return _given(name=name, shape="box", size=[float(s) for s in size], yaw_deg=yaw_deg, texture=texture, **more)


def floor(size: float = 6.0, *, texture="checker", **more) -> dict:
    """A square floor ``size`` metres across."""
    return _given(kind="floor", size=[float(size), float(size)], texture=texture, **more)


def dome(size: float = 12.0) -> dict:
    return {"kind": "dome", "size": float(size)}


def orbit(*, radius=0.6, height=0.4, height_jitter=0.02, jitter=0.005, **more) -> dict:
    """The camera path: a circle of ``radius`` at ``height`` above the floor (full turn unless ``arc_deg``)."""
    return _given(radius=radius, height=height, height_jitter=height_jitter, jitter=jitter, **more)


def tiny_spec(
    name: str = "tiny",
    *,
    frames: int = 10,
    size: tuple[int, int] = (64, 48),
    fov_deg: float = 60,
    seed: int = 1,
    path: dict | None = None,
    support: dict | None = None,
    background: dict | None = None,
    objects: list[dict] | None = None,
    validate: bool = True,
    **over,
) -> dict:
    """The tiny scene's spec: ``frames`` views of ``size`` (width, height) pixels on :func:`orbit`, of
    [:func:`box`] on :func:`floor` under :func:`dome` unless given; ``over`` sets any other top-level
    key (``effects``...). Validated (defaults filled in) unless ``validate`` is False: the raw mapping,
    as a YAML spec file would hold it."""
    width, height = size
    spec = {
        "name": name,
        "seed": seed,
        "frames": frames,
        "image": {"width": width, "height": height, "fov_deg": fov_deg},
        "path": orbit() if path is None else path,
        "support": floor() if support is None else support,
        "background": dome() if background is None else background,
        "objects": [box()] if objects is None else objects,
        **over,
    }
    return validate_spec(spec) if validate else spec


def red_box_spec(
    name: str = "tinymask",
    *,
    frames: int = 8,
    size: tuple[int, int] = (96, 72),
    path: dict | None = None,
    support: dict | None = None,
    objects: list[dict] | None = None,
    **over,
) -> dict:
    """The mask tests' scene: a red box on a grey checker floor, 8 frames on a 70 degree arc at 96 x 72."""
    return tiny_spec(
        name,
        frames=frames,
        size=size,
        path=orbit(height_jitter=0.01, jitter=0.003, arc_deg=70) if path is None else path,
        support=floor(color=list(GREY)) if support is None else support,
        objects=[box(color=list(RED))] if objects is None else objects,
        **over,
    )


def simulate_and_import(root: Path, spec: dict, name: str, options: dict | None = None) -> Scene:
    """Simulate ``spec`` into ``root/capture`` (and its truth into ``root/gt``), import the capture as
    scene ``name`` into ``root/scene`` with the import ``options``, and return that scene."""
    root = Path(root)
    simulate(spec, root / "capture", root / "gt", progress=False)
    import_scene(root / "capture", root / "scene", name, options or {})
    return Scene(root / "scene")
