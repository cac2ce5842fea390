"""The erase step: every frame with the object erased, written as a scene stage two trains on.

Six ways to fill the object's pixels (:data:`~nerase.steps.variants.VARIANTS`: the full method
and the removal table's baselines), each written to ``erased/<name>``:

``nsa`` (NeRaser, the method)
    Every frame is rendered from the stage-one field with the object boxes skipped (rays start
    past them): the skip render (the ``skip`` variant's renders, reused). Masked pixels whose
    surface behind the object other photos saw take those photos' colours
    (:func:`~nerase.inpaint.reproject.reproject_fill`: at the depth the other photos' own depth
    maps put there, :func:`~nerase.inpaint.reproject.splat_depth`, else at the skip render's depth
    bounded by the plane). The never-seen area (NSA) of each object is painted ONCE in a reference
    frame (among the most frontal, largest views of it,
    :func:`~nerase.inpaint.carry.choose_reference`, the one whose painting best matches the other
    photos on the hole's rim) and carried into every other frame by the plane's homography,
    Poisson-blended there (:func:`~nerase.inpaint.carry.carry_nsa`). What neither a photo nor a
    carried NSA fills is painted in its own frame (``rest: inpaint``, the default) or painted once
    in a few reference frames and carried to the others by the skip render's depth
    (:func:`~nerase.inpaint.depth_carry.carry_by_depth`, ``rest: carry``), not left to the
    field's blurred colours.
``skip`` (baseline b)
    The skip render alone (:func:`skip_render_frames`), no inpainting: the NSA keeps whatever the
    field guesses there.
``per_frame`` (baseline a)
    Each photo's whole object mask inpainted in 2D, frame by frame, without the field
    (:func:`~nerase.inpaint.per_frame.per_frame_inpaint`, what video inpainting does): nothing
    ties the frames together.
``unrectified`` (baseline c), NeRaser's ablation without plane estimation
    The full method without the plane: the occupancy's principal-axes box (``box_pca.json``,
    :func:`~nerase.geometry.box.unrectified_boxes`) grown on every side, the reprojection not
    bounded by a plane, and, with no plane, no never-seen area carried; what no photo saw carried
    by depth as the method's (``rest``).
``pca_box`` (baseline d), the box alone changed
    The full method (plane-bounded reprojection, never-seen areas carried by the plane) with the
    principal-axes box of (c) instead of the box standing on the plane, and the never-seen areas
    of that box (``nsa_pca.json``): what the box's rectification buys.
``rest_per_frame`` (baseline e), the carry by depth alone changed
    The full method with what neither a photo nor a carried NSA fills painted in each frame on its
    own (:func:`~nerase.inpaint.per_frame.inpaint_rest`): what painting it once buys.

The skip box is the geometry step's box grown by a margin on its sides and top
(:func:`~nerase.geometry.box.skip_box_for`; default two voxels of the stage-one grid: the field's
surfaces are that blurred). In every variant the pixels outside the object's (dilated) mask keep
the photo. The output is a copy of the scene folder with the images replaced and the depth inside
the mask dropped (the sensor saw the object there) and the masks the erase used as its masks,
plus ``inpaint_report.json``. Only training frames are erased or read: held-out frames (split
``eval``: views the stage-two field is scored at, or, with ``removal_truth: held_out``, photos
without the object) are neither erased nor a source of what lies behind the object, and are
copied through unread.

The variants' table (what each needs, does and reads) is :data:`nerase.steps.variants.VARIANTS`, a
light module the workflow reads when it starts.
"""

from __future__ import annotations

import functools
import logging
import shutil
from collections.abc import Callable
from pathlib import Path

import numpy as np
from PIL import Image
from tqdm import tqdm

from nerase.field.grid import checkpoint_bounds, load_checkpoint
from nerase.field.render import learned_cameras, opaque_depth, render_view
from nerase.geometry.box import skip_box_for
from nerase.geometry.plane import PlaneFit
from nerase.geometry.records import load_boxes, load_nsas, load_plane
from nerase.inpaint.backends import OnnxInpainter
from nerase.inpaint.carry import carry_nsa, rest_summary
from nerase.inpaint.depth_carry import carry_by_depth
from nerase.inpaint.patch import DEPTH_WEIGHT
from nerase.inpaint.per_frame import fully_masked_report, inpaint_rest, per_frame_inpaint
from nerase.inpaint.reproject import reproject_fill
from nerase.io import atomic_dir, read_json, write_json
from nerase.morphology import erode
from nerase.rays import Box
from nerase.scene import Scene, load_masks, open_scene
from nerase.steps.render import to_u8
from nerase.steps.variants import VARIANTS, EraseVariant

log = logging.getLogger("nerase.erase")


def erase_frames(
    variant: str,
    scene_dir: str | Path,
    masks_dir: str | Path,
    out_dir: str | Path,
    inpaint_options: dict,
    geometry_dir: str | Path | None = None,
    checkpoint: str | Path | None = None,
    renders_dir: str | Path | None = None,
    threads: int | None = None,
    depth: str = "sensor",
    depth_dir: str | Path | None = None,
    shadows_dir: str | Path | None = None,
) -> tuple[int, dict]:
    """Erase the object from every frame of ``scene_dir`` (masks ``masks_dir``) the way ``variant``
    (a name in :data:`~nerase.steps.variants.VARIANTS`) does, into the scene folder ``out_dir``.

    ``inpaint_options`` is the config's ``removal.inpaint`` (``method``, ``radius``, ``box_margin``,
    optional ``model`` and ``rest``), or the part of it the variant reads
    (:meth:`~nerase.steps.variants.EraseVariant.options`: only that part is read either way).
    Only the training frames are erased and read (:meth:`~nerase.scene.Scene.training`); the
    held-out frames are copied through unread (their cameras are where stage two is rendered for
    the scoring). Variants that render the field need ``geometry_dir`` and the stage-one ``checkpoint``
    (loaded with ``threads``); one that reuses another variant's renders (``nsa``: the ``skip``
    variant's) that variant's folder ``renders_dir``. ``shadows_dir``: the shadows step's folder,
    whose ``images/`` (the photos with the removed objects' cast shadows lifted,
    :mod:`nerase.steps.shadows`) are read in place of the training photos they replace, by every
    variant alike. Returns the number of frames written and the
    report (``inpaint_report.json``). ``depth`` / ``depth_dir``: the depth the reprojection uses
    and the erased scene carries (:func:`~nerase.scene.open_scene`).
    """
    v = _variant(variant, geometry_dir, checkpoint, renders_dir)
    full = open_scene(scene_dir, depth, depth_dir)
    photos = full.training()
    scene = photos.with_images(f"{shadows_dir}/images" if shadows_dir else None)
    masks = load_masks(scene, masks_dir, strict=True)
    opts = v.options(inpaint_options)
    method, model = _painter(opts) if v.paints else (None, None)
    report = {"kind": variant}
    renders = None
    if v.field:
        images, renders = _erase_with_field(v, scene, masks, opts, method, model, report, geometry_dir, checkpoint,
                                            renders_dir, threads)
    else:
        images = per_frame_inpaint(scene, masks, method, model, opts["radius"])
    report.update(held_out_frames_copied=len(full) - len(scene),
                  relit_frames=sum(f.image != g.image for f, g in zip(scene.frames, photos.frames, strict=True)))
    write_erased_scene(full, dict(zip(scene.names, zip(images, masks, strict=True), strict=True)), out_dir, report,
                       extra=renders if v.keeps_renders else None)
    return len(images), report


def _variant(name: str, geometry_dir, checkpoint, renders_dir) -> EraseVariant:
    """The variant ``name``, checked against the inputs it needs."""
    if name not in VARIANTS:
        raise ValueError(f"erase variant must be one of {', '.join(VARIANTS)}, got {name!r}")
    v = VARIANTS[name]
    if v.field and (geometry_dir is None or checkpoint is None):
        raise ValueError(f"erase variant {name} renders the stage-one field: it needs geometry_dir and checkpoint")
    if v.renders_from and renders_dir is None:
        raise ValueError(f"erase variant {name} reuses the {v.renders_from} variant's renders: it needs renders_dir")
    return v


def _painter(opts: dict) -> tuple[str, OnnxInpainter | None]:
    """The 2D inpainting method and model of ``opts`` (``removal.inpaint``): the ONNX model when
    one is given (method ``onnx``), else ``method``."""
    model = OnnxInpainter(opts["model"]) if opts.get("model") else None
    return ("onnx" if model else opts["method"]), model


def _erase_with_field(v: EraseVariant, scene: Scene, masks: list[np.ndarray], opts: dict, method: str | None, model,
                      report: dict, geometry_dir, checkpoint, renders_dir,
                      threads) -> tuple[list[np.ndarray], dict | None]:
    """The variants that render the stage-one field: the skip render (reprojected from the other
    photos for ``nsa`` and ``unrectified``), then the never-seen areas carried or what no photo saw
    painted per frame. Adds to ``report``; returns the images and the field renders made here
    (None where another variant's were reused)."""
    plane = load_plane(f"{geometry_dir}/plane.json")  # None with geometry.plane: none
    fld, extra = load_checkpoint(checkpoint, threads=threads)
    boxes, margin = _skip_boxes(v, geometry_dir, plane, fld.spec.voxel, opts["box_margin"])
    nsas = load_nsas(f"{geometry_dir}/{'nsa_pca' if v.box == 'principal' else 'nsa'}.json")
    if not v.plane:  # no plane to bound the reprojection or carry a never-seen area
        plane = None
    report.update(skip_boxes=[{**b.as_dict(), "margin": margin} for b in boxes])
    render, renders = _field_renderer(v, scene, masks, fld, extra, renders_dir)
    skipped, rep, filled, behind = skip_render_frames(scene, masks, render, boxes, reproject=v.reproject, plane=plane)
    report.update(rep)
    rest = v.rest_mode(opts)
    pl = (plane.normal, plane.offset) if plane is not None else None
    depth_weight = opts.get("depth_weight", DEPTH_WEIGHT)

    near, far = checkpoint_bounds(extra)
    photo_depth = depth_or_field(scene, lambda i: opaque_depth(fld, scene, i, near, far, **learned_cameras(extra)))

    def by_depth(images, ms, known):
        """What no photo saw, painted once and carried to the other frames by depth."""
        return carry_by_depth(scene, images, ms, known, behind, pl, method, model, opts["radius"], names=scene.names,
                              photo_depth=photo_depth, depth_weight=depth_weight)

    if not v.reproject:
        images = skipped
    elif not v.carry or plane is None:  # no plane, no never-seen area to carry
        if rest == "carry":
            images, rep = by_depth(skipped, masks, filled)
            report.update(rest=rep, **rest_summary(rep))
        elif rest == "inpaint":  # what no photo saw painted in each frame
            images, n, whole = inpaint_rest(skipped, masks, filled, method, model, opts["radius"], names=scene.names)
            report.update(inpainted_rest_px=n, **fully_masked_report(whole, scene.names))
        else:  # the field's colours (an ablation)
            images = skipped
    else:
        images, rep = carry_nsa(
            scene, skipped, masks, plane, nsas, [b.center for b in boxes], method, model,
            opts["radius"], grow=margin, filled=filled if rest != "field" else None,
            paint_rest=by_depth if rest == "carry" else None,
            photo_depth=photo_depth, depth_weight=depth_weight, on_plane=opts.get("nsa_paint", "frame") == "plane",
        )
        report.update(rep)
    report["rest_mode"] = rest
    return images, renders


def depth_or_field(scene: Scene, field_depth: Callable[[int], np.ndarray]) -> Callable[[int], np.ndarray]:
    """``depth(i)``: frame ``i``'s own normalized depth, and where it has none (an estimate leaves
    out what it is unsure of: 60-80 % of a phone-like capture's pixels in some frames; a capture
    without depth) ``field_depth(i)`` (the stage-one field's, rendered only for the frames asked
    for and where needed), so that the painters' guides know where the support is: with too few
    pixels known on it, the patch painter of a never-seen area copied the hedge beside it. Cached."""

    @functools.cache
    def depth(i: int) -> np.ndarray:
        own = scene.depth(i, normalized=True)
        if own is not None and (own > 0).all():
            return own
        field = field_depth(i)
        return field if own is None else np.where(own > 0, own, field).astype(np.float32)

    return depth


def _skip_boxes(v: EraseVariant, geometry_dir, plane: PlaneFit | None, voxel: float,
                box_margin) -> tuple[list[Box], float]:
    """The boxes the field's rays skip and their margin: the geometry step's boxes standing on the
    plane grown on their sides and top (:func:`~nerase.geometry.box.skip_box_for`), or for a variant
    with ``box="principal"`` (baselines c, d) the occupancy's principal-axes boxes
    (``box_pca.json``) grown by the same margin on every side."""
    tight = load_boxes(f"{geometry_dir}/box.json")
    grown = [skip_box_for(b, plane, voxel, box_margin) for b in tight]
    boxes, margin = [g[0] for g in grown], grown[0][1]
    if v.box == "principal":
        boxes = [Box(b.center, b.axes, np.asarray(b.half_extents) + margin)
                 for b in load_boxes(f"{geometry_dir}/box_pca.json")]
    return boxes, margin


def _field_renderer(v: EraseVariant, scene: Scene, masks: list[np.ndarray], fld, extra: dict, renders_dir):
    """``render(i, boxes) -> {"rgb", "depth", "acc"}`` for :func:`skip_render_frames`, and the dict
    its renders are collected in (None when they are another variant's, read from ``renders_dir``)."""
    if v.renders_from:  # that variant's renders of the same field and boxes

        def read(i, b):
            with np.load(f"{renders_dir}/field/{scene.names[i]}.npz") as z:
                return {k: z[k] for k in ("rgb", "depth", "acc")}

        return read, None
    near, far = checkpoint_bounds(extra)
    renders = {}

    def render(i, b):
        renders[scene.names[i]] = render_view(fld, scene, i, near, far, b, pixels=masks[i], **learned_cameras(extra))
        return renders[scene.names[i]]

    return render, renders


def skip_render_frames(scene: Scene, masks: list[np.ndarray], render, boxes: list[Box], reproject: bool = False,
                       plane: PlaneFit | None = None,
                       progress: bool = True) -> tuple[list[np.ndarray], dict, list[np.ndarray]]:
    """Inside each mask the scene behind the object, the photo elsewhere.

    ``render(i, boxes) -> {"rgb", "depth", "acc"}`` renders frame ``i`` from the stage-one field with
    ``boxes`` (every object's) skipped. With ``reproject`` (the full method), each masked pixel whose
    surface behind the object another photo saw takes that photo's colour
    (:func:`~nerase.inpaint.reproject.reproject_fill`): the field's geometry is good where its
    colours are blurred; ``plane`` (``plane.json``) bounds that geometry. Without it (baseline b),
    the field's colours. Returns the images, a report (share of masked pixels filled from photos),
    per frame the pixels filled from photos, and per masked frame (index) the skip render's depth
    and opacity (``{"depth", "acc"}``: what lies behind the object, for the carry by depth).
    """
    out, filled, total, filled_masks, behind = [], 0, 0, [], {}
    still, seen = 0, 0
    cache: dict[int, np.ndarray] = {}
    pl = (plane.normal, plane.offset) if plane else None
    for i in tqdm(range(len(scene)), desc="skip render", disable=not progress, mininterval=5.0):
        photo = scene.image(i).astype(np.float32) / 255.0
        ok = np.zeros(masks[i].shape, bool)
        if masks[i].any():
            r = render(i, list(boxes))
            rgb = r["rgb"]
            behind[i] = {"depth": r["depth"], "acc": r["acc"]}
            n_still, n_seen = still_on_object(scene, i, masks[i], r)
            still, seen = still + n_still, seen + n_seen
            if reproject:
                rgb, ok = reproject_fill(scene, i, r, masks, cache, plane=pl, boxes=boxes)
                filled += int(ok.sum())
            total += int(masks[i].sum())
            photo = np.where(masks[i][..., None], rgb, photo).astype(np.float32)
        out.append(photo)
        filled_masks.append(ok)
    report = {"reprojected_share": filled / max(total, 1) if reproject else 0.0,
              "skip_still_on_object_share": still / seen if seen else None, "skip_checked_px": seen}
    if seen and still / seen > STILL_ON_OBJECT_WARN:
        log.warning("the skip render still lands on the object in %.0f %% of the masked pixels with depth: the box "
                    "(geometry/box.json) does not contain the object; see geometry/geometry.png", 100 * still / seen)
    return out, report, filled_masks, behind


#: The skip render "still lands on the object" where its depth is within STILL_REL of the scene's
#: depth inside the mask (eroded by STILL_ERODE_PX, off its margin); a warning above STILL_ON_OBJECT_WARN.
STILL_REL, STILL_ERODE_PX, STILL_ON_OBJECT_WARN = 0.02, 2, 0.05


def still_on_object(scene: Scene, i: int, mask: np.ndarray, render: dict) -> tuple[int, int]:
    """Of frame ``i``'s masked pixels (eroded) with a depth of the scene's own, how many the skip
    render ``render`` (the field with the boxes skipped) still ends on the object at (its depth
    within STILL_REL of the scene's), and how many were checked; (0, 0) without depth."""
    z = scene.depth(i, normalized=True)
    if z is None:
        return 0, 0
    m = erode(mask, STILL_ERODE_PX) & (z > 0) & np.isfinite(z)
    zs = np.asarray(render["depth"], np.float64)
    near = np.abs(zs[m] - z[m]) <= STILL_REL * z[m]
    return int(near.sum()), int(m.sum())


def write_erased_scene(scene: Scene, erased: dict[str, tuple[np.ndarray, np.ndarray]], out_dir: str | Path,
                       report: dict, extra: dict | None = None) -> None:
    """A copy of the scene folder whose frames in ``erased`` (frame name -> (image, mask)) have that
    image, their depth inside the mask dropped and that mask as their ``Scene.mask`` (what was
    erased: stage two with ``field.exclude_mask`` leaves it out); the scene's own masks and labels
    (for a simulated capture the simulator's truth) are not carried. The other frames (held out)
    are copied through byte for byte, without mask or labels. The depth is the one ``scene`` was
    opened with (:meth:`~nerase.scene.Scene.with_depth`: the capture's own, or the depth step's
    estimate with its confidence, which held-out frames never have; none: no depth).
    ``extra`` (frame name -> {"rgb", "depth", "acc"} field renders) goes to ``field/NAME.npz``."""
    index = {f.name: i for i, f in enumerate(scene.frames)}
    with atomic_dir(out_dir) as tmp:
        if extra:
            (tmp / "field").mkdir()
            for name, r in extra.items():
                np.savez_compressed(tmp / "field" / f"{name}.npz", **{k: r[k] for k in ("rgb", "depth", "acc")})
        if (scene.root / "import_report.json").is_file():
            shutil.copy2(scene.root / "import_report.json", tmp / "import_report.json")
        cams = read_json(scene.root / "cameras.json")
        for fr in cams["frames"]:
            fr.pop("segm", None)
            fr.pop("mask", None)
            fr.pop("confidence", None)
            p = tmp / fr["image"]
            p.parent.mkdir(parents=True, exist_ok=True)
            i = index.get(fr["name"])
            own = scene.depth_origin == "sensor" and fr.get("depth")
            if i is None or scene.frames[i].depth is None:
                fr.pop("depth", None)
            if fr["name"] not in erased:
                shutil.copy2(scene.root / fr["image"], p)
                if own:
                    (tmp / fr["depth"]).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copy2(scene.root / fr["depth"], tmp / fr["depth"])
                elif i is not None and scene.frames[i].depth is not None:
                    _write_depth(tmp, fr, scene, i, None)
                continue
            img, m = erased[fr["name"]]
            Image.fromarray(to_u8(img)).save(p)
            fr["mask"] = f"masks/{fr['name']}.png"
            (tmp / "masks").mkdir(exist_ok=True)
            Image.fromarray(m.astype(np.uint8) * 255).save(tmp / fr["mask"])
            if i is not None and scene.frames[i].depth is not None:
                _write_depth(tmp, fr, scene, i, m)
        if scene.depth_origin != "sensor":
            cams["depth_origin"] = scene.depth_origin  # stage two's report says what its depth was
        write_json(tmp / "cameras.json", cams)
        write_json(tmp / "inpaint_report.json", report)


def _write_depth(tmp: Path, fr: dict, scene: Scene, i: int, mask: np.ndarray | None) -> None:
    """Frame ``i``'s depth as ``scene`` has it (0 inside ``mask``: the object's) into ``tmp/depth``,
    and its confidence into ``tmp/confidence`` when the depth came with one; ``fr`` records both."""
    d = scene.depth(i).copy()
    if mask is not None:
        d[mask] = 0.0
    fr["depth"] = f"depth/{fr['name']}.npy"
    (tmp / "depth").mkdir(exist_ok=True)
    np.save(tmp / fr["depth"], d)
    if scene.frames[i].confidence is not None:
        fr["confidence"] = f"confidence/{fr['name']}.npy"
        (tmp / "confidence").mkdir(exist_ok=True)
        np.save(tmp / fr["confidence"], np.where(d > 0, scene.confidence(i), 0.0).astype(np.float32))
