"""From a RawScene to the normalized scene folder: select, validate, undistort, downscale, write.

Every image and depth map is opened and checked before the first output is written; the
output folder is built under a temporary name and renamed when complete (see ``atomic_dir``).
"""

from __future__ import annotations

import fnmatch
import logging
import re
import time
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
from PIL import Image
from tqdm import tqdm

from nerase.camera import lift_depth
from nerase.io import InputError, atomic_dir, write_json
from nerase.scene import CONVENTION, SCENE_FORMAT_VERSION, RawFrame, RawScene

log = logging.getLogger("nerase.import")

#: Relative tolerance on aspect ratios when an image or depth map is a scaled version of another.
ASPECT_TOL = 0.01
#: How much taller or shorter than its image (or a scaled version of it) a ``test_mask_folder``
#: mask may be (resized to it, nearest), relative, and at least one pixel: benchmark releases save
#: their masks a few rows taller than the photos (SPIn-NeRF's 1008x576 for 1008x567).
TEST_MASK_SIZE_TOL = 0.02


def _matches(name: str, image: Path, names: list[str] | None, pattern: str | None) -> bool:
    keys = {name, image.name, image.stem}
    if names and keys & set(names):
        return True
    return bool(pattern) and any(fnmatch.fnmatch(k, pattern) for k in keys)


def select_frames(raw: RawScene, options: dict) -> tuple[list[RawFrame], list[str]]:
    """Apply the frame subset and the hold-out options; return (frames, split per frame)."""
    frames = list(raw.frames)
    sub = options.get("frames") or {}
    if sub.get("names") or sub.get("pattern"):
        frames = [f for f in frames if _matches(f.name, f.image, sub.get("names"), sub.get("pattern"))]
        if sub.get("names"):
            known = {k for f in raw.frames for k in (f.name, f.image.name, f.image.stem)}
            unknown = [n for n in sub["names"] if n not in known]
            if unknown:
                raise InputError(f"{raw.source}: frames.names lists unknown frames: {', '.join(unknown)}")
    frames = frames[sub.get("start", 0) : sub.get("stop") : sub.get("step", 1)]
    if not frames:
        raise InputError(f"{raw.source}: no frames left after the frame selection {sub}")
    hold = options.get("holdout") or {}
    splits = []
    for i, f in enumerate(frames):
        held = f.name in raw.eval_names
        every = hold.get("every")
        if every and (i - hold.get("offset", 0)) % every == 0:
            held = True
        if i < hold.get("first", 0):  # e.g. SPIn-NeRF: the first 40 images are the object-free views
            held = True
        if _matches(f.name, f.image, hold.get("names"), hold.get("pattern")):
            held = True
        splits.append("eval" if held else "train")
    if all(s == "eval" for s in splits):
        raise InputError(f"{raw.source}: the hold-out options leave no training frame")
    return frames, splits


#: File types a ``test_mask_folder`` mask may have (compared case-insensitively).
TEST_MASK_EXTENSIONS = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")


def _test_mask_index(folder: Path) -> dict[str, list[Path]]:
    """The mask files of ``folder`` by the stems they answer to: their own stem and, for a stem
    ending in ``_mask``, the stem without it."""
    index: dict[str, list[Path]] = {}
    for p in sorted(folder.iterdir()):
        if not p.is_file() or p.suffix.lower() not in TEST_MASK_EXTENSIONS:
            continue
        index.setdefault(p.stem, []).append(p)
        if p.stem.endswith("_mask") and len(p.stem) > len("_mask"):
            index.setdefault(p.stem[: -len("_mask")], []).append(p)
    return index


def _natural(name: str) -> list:
    """A sort key that orders ``out_2`` before ``out_10``."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", name)]


def apply_test_masks(raw: RawScene, frames: list[RawFrame], splits: list[str], options: dict) -> list[RawFrame]:
    """Give every held-out (eval) frame its mask from the ``test_mask_folder`` option, if set.

    The folder (relative to the capture folder ``raw.source``) holds the object masks of the
    held-out frames of a removal benchmark laid out like SPIn-NeRF's (its ``test_label/``): the
    held-out photos were taken without the object and the masks say where it stood. A frame's
    mask is the file (.png .jpg .jpeg .bmp .tif .tiff, any case) whose stem is the frame's name
    or its image's stem, or is one of those followed by ``_mask``. When no file's name answers to
    any held-out frame and the folder holds one file per held-out frame (``out_00001.png``, ...),
    the masks are matched by position: the files and the frames each in natural sorted order
    (stated in the log). A mask of another size than its image is resized to it (nearest): a
    scaled version of it, or one up to ``TEST_MASK_SIZE_TOL`` (or a pixel) taller or shorter than
    that.
    Training frames keep their own masks. Errors: no eval frame, the folder missing, an eval
    frame without a mask (all listed), two files answering to one frame, a folder matched by
    neither names nor count; a file matching no eval frame is only a warning.
    """
    rel = options.get("test_mask_folder")
    if not rel:
        return frames
    folder = Path(raw.source) / rel
    evals = [i for i, s in enumerate(splits) if s == "eval"]
    if not evals:
        raise InputError(
            f"{raw.source}: test_mask_folder {rel!r} is set but no frame is held out "
            "(the option needs a holdout, e.g. holdout: {first: N})"
        )
    if not folder.is_dir():
        raise InputError(f"{folder}: test_mask_folder does not exist (or is not a folder)")
    index = _test_mask_index(folder)
    out, missing, ambiguous, used = list(frames), [], [], set()
    for i in evals:
        f = frames[i]
        keys = dict.fromkeys((f.name, f.image.stem))  # ordered, no duplicates
        exact = sorted({p for k in keys for p in index.get(k, []) if p.stem == k})
        found = exact or sorted({p for k in keys for p in index.get(k, [])})
        if not found:
            missing.append(f.name)
        elif len(found) > 1:
            ambiguous.append(f"{f.name}: {', '.join(p.name for p in found)}")
        else:
            used.add(found[0])
            out[i] = replace(f, mask=found[0], mask_from_alpha=False)
    files = sorted({p for ps in index.values() for p in ps}, key=lambda p: _natural(p.name))
    if len(missing) == len(evals):
        if len(files) != len(evals):
            raise InputError(
                f"{folder}: no test mask is named after a held-out frame (expected NAME.png or NAME_mask.png, "
                f"NAME the frame or its image's stem), and the folder holds {len(files)} mask file(s) for "
                f"{len(evals)} held-out frame(s), so they cannot be matched by position either"
            )
        order = sorted(evals, key=lambda i: _natural(frames[i].name))
        for i, p in zip(order, files, strict=True):
            out[i] = replace(frames[i], mask=p, mask_from_alpha=False)
        log.warning("%s: no mask file is named after a held-out frame; matched by position (natural sort): %s",
                 folder, ", ".join(f"{p.name} -> {frames[i].name}" for i, p in zip(order, files, strict=True)))
        return out
    if missing:
        raise InputError(
            f"{folder}: no test mask for {len(missing)} held-out frame(s) (expected NAME.png or NAME_mask.png, "
            f"NAME the frame or its image's stem): {', '.join(missing)}"
        )
    if ambiguous:
        raise InputError(f"{folder}: several test masks for one held-out frame:\n  " + "\n  ".join(ambiguous))
    unused = sorted({p.name for ps in index.values() for p in ps if p not in used})
    if unused:
        log.warning("%s: %d mask file(s) match no held-out frame (ignored): %s", folder, len(unused), ", ".join(unused))
    return out


def test_mask_paths(frames: list[RawFrame], splits: list[str], options: dict) -> set[Path]:
    """The mask files ``apply_test_masks`` gave the held-out frames (none without the option)."""
    if not options.get("test_mask_folder"):
        return set()
    return {f.mask for f, s in zip(frames, splits, strict=True) if s == "eval" and f.mask is not None}


def _test_mask_stats(frames: list[RawFrame], splits: list[str], options: dict) -> dict:
    """How many eval frames got a ``test_mask_folder`` mask, how they were matched (``name`` or
    ``position``), and how many of those differ in size from their image (resized on import,
    each logged with its sizes)."""
    if not options.get("test_mask_folder"):
        return {"test_masks": 0, "test_mask_resized": 0, "test_mask_match": None}
    evals = [f for f, s in zip(frames, splits, strict=True) if s == "eval"]
    resized, by_name = 0, 0
    for f in evals:
        stem = f.mask.stem[: -len("_mask")] if f.mask.stem.endswith("_mask") else f.mask.stem
        by_name += f.mask.stem in (f.name, f.image.stem) or stem in (f.name, f.image.stem)
        with Image.open(f.mask) as m, Image.open(f.image) as im:  # header reads only: validated already
            if m.size != im.size:
                resized += 1
                log.info("%s: test mask %dx%d resized to its image %s (%dx%d, nearest)", f.mask, *m.size,
                         f.image.name, *im.size)
    return {"test_masks": len(evals), "test_mask_resized": resized,
            "test_mask_match": "name" if by_name == len(evals) else "position"}


def _load_rgb(frame: RawFrame, background: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray | None, bool]:
    try:
        with Image.open(frame.image) as im:
            im.load()
            has_alpha = im.mode in ("RGBA", "LA") or (im.mode == "P" and "transparency" in im.info)
            arr = np.asarray(im.convert("RGBA" if has_alpha else "RGB"))
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"{frame.image}: unreadable or corrupt image ({exc})") from None
    if arr.shape[-1] == 4:
        a = arr[..., 3:4].astype(np.float32) / 255.0
        rgb = arr[..., :3].astype(np.float32) * a + np.array(background, np.float32) * (1.0 - a)
        alpha_mask = arr[..., 3] > 127 if frame.mask_from_alpha else None
        return np.clip(np.round(rgb), 0, 255).astype(np.uint8), alpha_mask, True
    return arr, None, False


def _read_plain(path: Path, what: str) -> np.ndarray:
    arr = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if arr is None:
        raise InputError(f"{path}: unreadable or corrupt {what}")
    return arr


def _same_aspect(w1: int, h1: int, w2: int, h2: int) -> bool:
    return abs((w1 / h1) / (w2 / h2) - 1.0) <= ASPECT_TOL


def _image_size(path: Path) -> tuple[int, int]:
    try:
        with Image.open(path) as im:
            im.load()
            return im.size
    except (OSError, SyntaxError, ValueError) as exc:
        raise InputError(f"{path}: unreadable or corrupt image ({exc})") from None


def _near_size(w1: int, h1: int, w2: int, h2: int, tol: float) -> bool:
    """Image 1 scaled to image 2's width is within ``tol`` (relative, or a pixel) of its height:
    1008x576 against 1008x567, or 504x288 against it."""
    s = w1 / w2
    return abs(h1 - s * h2) <= max(s, tol * s * h2 + 1e-9)


def validate_files(frames: list[RawFrame], test_masks: set[Path] | frozenset = frozenset()) -> None:
    """Open every image, depth map and mask; raise one error listing every problem found. A mask
    must be its image's size or a scaled version of it; one of ``test_masks`` (a benchmark's) may
    also be up to ``TEST_MASK_SIZE_TOL`` (or a pixel) taller or shorter than its image or a
    scaled version of it."""
    problems = []
    for f in tqdm(frames, desc="check files", mininterval=2.0):
        try:
            w, h = _image_size(f.image)
        except InputError as exc:
            problems.append(str(exc))
            continue
        if (w, h) != (f.width, f.height) and not _same_aspect(w, h, f.width, f.height):
            problems.append(f"{f.image}: image is {w}x{h} but its camera says {f.width}x{f.height}")
        for path, what in ((f.depth, "depth map"), (f.mask, "mask"), (f.segm, "label image"), (f.confidence, "confidence map")):
            if path is None:
                continue
            try:
                dw, dh = _image_size(path)
            except InputError:
                problems.append(f"{path}: unreadable or corrupt {what}")
                continue
            if what == "depth map":
                ok = (dw, dh) == (w, h) or (w % dw == 0 and h % dh == 0 and w // dw == h // dh)
            else:
                ok = (dw, dh) == (w, h) or _same_aspect(dw, dh, w, h) or (
                    path in test_masks and _near_size(dw, dh, w, h, TEST_MASK_SIZE_TOL))
            if not ok:
                problems.append(f"{path}: {what} size {dw}x{dh} does not match its image {f.image.name} ({w}x{h})")
    if problems:
        raise InputError(f"{len(problems)} bad input file(s):\n  " + "\n  ".join(problems))


@dataclass
class Processed:
    rgb: np.ndarray
    K: np.ndarray
    depth: np.ndarray | None
    mask: np.ndarray | None
    segm: np.ndarray | None
    composited: bool = False  # RGBA image composited on the background colour


def _scale_K(K: np.ndarray, sx: float, sy: float) -> np.ndarray:
    out = K.copy()
    out[0, 0] *= sx
    out[1, 1] *= sy
    out[0, 2] = (K[0, 2] + 0.5) * sx - 0.5
    out[1, 2] = (K[1, 2] + 0.5) * sy - 0.5
    return out


def _resize_nearest(arr: np.ndarray, w: int, h: int) -> np.ndarray:
    return cv2.resize(arr, (w, h), interpolation=cv2.INTER_NEAREST)


def process_frame(f: RawFrame, options: dict, downscale_done: float = 1.0) -> Processed:
    """Load one frame; undistort it and downscale it by ``downscale / downscale_done``."""
    bg = (255, 255, 255) if options.get("background", "white") == "white" else (0, 0, 0)
    rgb, mask, composited = _load_rgb(f, bg)
    h, w = rgb.shape[:2]
    K = _scale_K(f.K, w / f.width, h / f.height) if (w, h) != (f.width, f.height) else f.K.copy()
    if f.mask is not None:
        mask = _resize_nearest(_read_plain(f.mask, "mask"), w, h)
        mask = (mask.max(axis=2) if mask.ndim == 3 else mask) > 0
    segm = None
    if f.segm is not None:
        segm = _resize_nearest(_read_plain(f.segm, "label image"), w, h)
        segm = segm[..., 0] if segm.ndim == 3 else segm
    depth = None
    if f.depth is not None:
        raw = _read_plain(f.depth, "depth map")
        if raw.dtype != np.uint16:
            raise InputError(f"{f.depth}: depth must be a 16-bit PNG, got {raw.dtype}")
        depth = ((raw.astype(np.int64) >> f.depth_shift) * f.depth_scale).astype(np.float32)
        if f.confidence is not None:
            conf = _read_plain(f.confidence, "confidence map")
            conf = conf.astype(np.float32) * (2.0 / 255.0) if conf.max() > 2 else conf.astype(np.float32)
            depth[conf < float((options.get("depth") or {}).get("min_confidence", 1))] = 0.0
        depth = _resize_nearest(depth, w, h)
    if f.dist is not None:
        if f.dist_model == "fisheye":
            m1, m2 = cv2.fisheye.initUndistortRectifyMap(K, f.dist, np.eye(3), K, (w, h), cv2.CV_32FC1)
        else:
            m1, m2 = cv2.initUndistortRectifyMap(K, f.dist, None, K, (w, h), cv2.CV_32FC1)
        rgb = cv2.remap(rgb, m1, m2, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
        if mask is not None:
            mask = cv2.remap(mask.astype(np.uint8), m1, m2, cv2.INTER_NEAREST) > 0
        if segm is not None:
            segm = cv2.remap(segm, m1, m2, cv2.INTER_NEAREST)
        if depth is not None:
            depth = cv2.remap(depth, m1, m2, cv2.INTER_NEAREST, borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    factor = float(options.get("downscale", 1)) / downscale_done
    tw, th = max(1, round(w / factor)), max(1, round(h / factor))
    if (tw, th) != (w, h):
        rgb = np.asarray(Image.fromarray(rgb).resize((tw, th), Image.BICUBIC))
        K = _scale_K(K, tw / w, th / h)
        if mask is not None:
            mask = cv2.resize(mask.astype(np.float32), (tw, th), interpolation=cv2.INTER_AREA) >= 0.5
        if segm is not None:
            segm = _resize_nearest(segm, tw, th)
        if depth is not None:
            depth = _resize_nearest(depth, tw, th)
    return Processed(rgb=rgb, K=K, depth=depth, mask=mask, segm=segm, composited=composited)


def normalization(centers: np.ndarray, content: list[np.ndarray]) -> dict:
    """Similarity (no rotation) fitting camera centres and the robust content extent into [-1, 1]^3."""
    lo, hi = centers.min(axis=0), centers.max(axis=0)
    pts = [c for c in content if c is not None and len(c)]
    if pts:
        allp = np.concatenate(pts)
        allp = allp[np.all(np.isfinite(allp), axis=1)]
        if len(allp):
            lo = np.minimum(lo, np.percentile(allp, 1, axis=0))
            hi = np.maximum(hi, np.percentile(allp, 99, axis=0))
    center = (lo + hi) / 2.0
    half = float(np.max(hi - lo) / 2.0)
    scale = 1.0 / half if half > 0 else 1.0
    n_from_w = np.diag([scale, scale, scale, 1.0])
    n_from_w[:3, 3] = -scale * center
    w_from_n = np.diag([1.0 / scale] * 3 + [1.0])
    w_from_n[:3, 3] = center
    return {
        "scale": scale,
        "center": center,
        "bbox_world": [lo, hi],
        "normalized_from_world": n_from_w,
        "world_from_normalized": w_from_n,
    }


def focus_point(c2ws: list[np.ndarray]) -> np.ndarray | None:
    """Least-squares point nearest to every optical axis, when it lies in front of most cameras.

    For captures without depth or sparse points this is where the cameras look: the object of
    an object-centred capture, the middle of a forward-facing one. None when ill-conditioned
    (parallel axes) or behind more than a fifth of the cameras.
    """
    a, b = np.zeros((3, 3)), np.zeros(3)
    for m in c2ws:
        d = m[:3, 2] / np.linalg.norm(m[:3, 2])
        p = np.eye(3) - np.outer(d, d)
        a += p
        b += p @ m[:3, 3]
    if len(c2ws) < 2 or np.linalg.cond(a) > 1e6:
        return None
    x = np.linalg.solve(a, b)
    in_front = np.mean([(x - m[:3, 3]) @ m[:3, 2] > 0 for m in c2ws])
    return x if in_front >= 0.8 else None


def _depth_points(depth: np.ndarray, K: np.ndarray, c2w: np.ndarray, stride: int = 4) -> np.ndarray:
    """World points of the depth in the central quarter of the image: where the camera looks.

    Only the centre is used so that distant walls or sky seen at the image borders do not
    inflate the normalization box; the field's contracted space holds them.
    """
    h, w = depth.shape
    v, u = np.mgrid[h * 3 // 8 : h * 5 // 8 + 1 : stride, w * 3 // 8 : w * 5 // 8 + 1 : stride]
    z = depth[v, u].astype(np.float64)
    ok = z > 0
    return lift_depth(z[ok], K, c2w, u[ok], v[ok])


def _checked_frames(raw: RawScene, options: dict) -> tuple[list[RawFrame], list[str], dict]:
    """The frames to import, their splits and the test-mask counts for the report, after the
    missing-image, selection, test-mask, duplicate-name and file checks (every file decoded once)."""
    if raw.missing:
        if not options.get("skip_missing_images", False):
            raise InputError(
                f"{raw.source}: {len(raw.missing)} referenced image(s) missing "
                "(set the scene option skip_missing_images: true to skip those frames):\n  " + "\n  ".join(raw.missing)
            )
        log.warning("skipping %d frames whose images are missing: %s", len(raw.missing), ", ".join(raw.missing))
    if not raw.frames:
        raise InputError(f"{raw.source}: the capture has no usable frame")
    frames, splits = select_frames(raw, options)
    frames = apply_test_masks(raw, frames, splits, options)
    names = [f.name for f in frames]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise InputError(f"{raw.source}: duplicate frame names: {', '.join(dup)}")
    validate_files(frames, test_mask_paths(frames, splits, options))
    return frames, splits, _test_mask_stats(frames, splits, options)


def _write_frames(tmp: Path, raw: RawScene, frames: list[RawFrame], splits: list[str], scene_name: str,
                  options: dict) -> tuple[list[dict], list[np.ndarray], bool]:
    """Process and write every frame's image, depth, mask and labels under ``tmp``; return the frame
    records (cameras in world units), the training frames' depth maps' central points and whether
    any RGBA image was composited on the background."""
    records, depth_pts, composited = [], [], False
    for sub in ("images", "depth", "masks", "segm"):
        (tmp / sub).mkdir()
    for f, split in tqdm(list(zip(frames, splits, strict=False)), desc=f"import {scene_name}", mininterval=2.0):
        p = process_frame(f, options, raw.downscale_done)
        composited |= p.composited
        Image.fromarray(p.rgb).save(tmp / "images" / f"{f.name}.png", compress_level=1)
        rec = {"name": f.name, "source_image": str(f.image), "split": split, "image": f"images/{f.name}.png"}
        if p.depth is not None:
            np.save(tmp / "depth" / f"{f.name}.npy", p.depth)
            rec["depth"] = f"depth/{f.name}.npy"
            if split == "train":  # a held-out frame's content never shapes the scene (it may show what
                depth_pts.append(_depth_points(p.depth, p.K, f.c2w))  # the removal is scored against)
        if p.mask is not None:
            Image.fromarray(p.mask.astype(np.uint8) * 255).save(tmp / "masks" / f"{f.name}.png")
            rec["mask"] = f"masks/{f.name}.png"
        if p.segm is not None:
            Image.fromarray(p.segm.astype(np.uint8)).save(tmp / "segm" / f"{f.name}.png")
            rec["segm"] = f"segm/{f.name}.png"
        h, w = p.rgb.shape[:2]
        rec.update(width=w, height=h, fx=p.K[0, 0], fy=p.K[1, 1], cx=p.K[0, 2], cy=p.K[1, 2], c2w_world=f.c2w)
        records.append(rec)
    for sub in ("depth", "masks", "segm"):
        if not any((tmp / sub).iterdir()):
            (tmp / sub).rmdir()
    return records, depth_pts, composited


def _normalize(raw: RawScene, frames: list[RawFrame], splits: list[str], records: list[dict],
               depth_pts: list[np.ndarray]) -> dict:
    """The scene's normalization (cameras and content into [-1, 1]^3); adds each record's
    normalized ``c2w`` (rotation unchanged). Every camera centre is kept inside (held-out views
    are rendered at their cameras); the content comes from the training frames alone (their depth,
    or the focus point of their cameras), never from a held-out frame's pixels or depth."""
    centers = np.array([f.c2w[:3, 3] for f in frames])
    content = [raw.content_points, *depth_pts]
    if all(c is None or not len(c) for c in content):
        focus = focus_point([f.c2w for f, s in zip(frames, splits, strict=True) if s == "train"])
        if focus is not None:
            content = [focus[None]]
            raw.notes.append("no depth or sparse points: the cameras' focus point outlines the content")
    norm = normalization(centers, content)
    n_from_w = norm["normalized_from_world"]
    for rec in records:
        c2w_n = n_from_w @ rec["c2w_world"]
        c2w_n[:3, :3] = rec["c2w_world"][:3, :3]
        rec["c2w"] = c2w_n
    return norm


def write_scene(raw: RawScene, out_dir: Path, scene_name: str, options: dict) -> dict:
    """Validate, process and write ``raw`` into ``out_dir`` atomically; return the import report."""
    t0 = time.perf_counter()
    withheld = bool((options.get("depth") or {}).get("withhold"))
    if withheld:  # scene option depth_source estimated / none: the capture's depth is never read
        raw = replace(raw, frames=[replace(f, depth=None, confidence=None) for f in raw.frames],
                      notes=[*raw.notes, "the capture's depth withheld (scene option depth_source): not read"])
    frames, splits, test_masks = _checked_frames(raw, options)
    t_check = time.perf_counter() - t0

    with atomic_dir(out_dir) as tmp:
        records, depth_pts, composited = _write_frames(tmp, raw, frames, splits, scene_name, options)
        norm = _normalize(raw, frames, splits, records, depth_pts)
        has_depth = any("depth" in r for r in records)
        has_masks = any("mask" in r for r in records)
        if has_depth and not all("depth" in r for r in records):
            log.warning("only %d of %d frames have depth", sum("depth" in r for r in records), len(records))
        meta = {
            "version": SCENE_FORMAT_VERSION,
            "scene": scene_name,
            "format": raw.format,
            "source": str(raw.source),
            "convention": CONVENTION,
            "normalization": norm,
            "has_depth": has_depth,
            "has_masks": has_masks,
            # the colour transparent pixels were composited on (None: opaque photos)
            "background": options.get("background", "white") if composited else None,
            "frames": records,
        }
        write_json(tmp / "cameras.json", meta)
        report = {
            "scene": scene_name,
            "format": raw.format,
            "source": str(raw.source),
            "frames": len(records),
            "train": splits.count("train"),
            "eval": splits.count("eval"),
            "eval_frames": [r["name"] for r in records if r["split"] == "eval"],
            "skipped_missing": raw.missing,
            "has_depth": has_depth,
            "has_masks": has_masks,
            # eval frames given a test_mask_folder mask, how they were matched (name / position), and how
            # many of those were resized to their image
            **test_masks,
            "image_size": [records[0]["width"], records[0]["height"]],
            "notes": raw.notes,
            "seconds_check": t_check,
            "seconds_total": time.perf_counter() - t0,
        }
        write_json(tmp / "import_report.json", report)
    log.info("imported %s: %d frames (%d eval) in %.1f s", scene_name, len(records), report["eval"], report["seconds_total"])
    return report
