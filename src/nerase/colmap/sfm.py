"""The COLMAP fallback: structure from motion with pycolmap (4.x) on the CPU.

:func:`run_sfm` estimates camera poses and intrinsics for a folder of images that come without
poses in three phases (SIFT features and exhaustive or sequential matching; incremental mapping;
the largest reconstruction written as a COLMAP TEXT model with its report). Read the model with
:func:`nerase.colmap.model.reconstruction_to_cameras`.

Determinism: the global PRNG is seeded (``pycolmap.set_random_seed``), RANSAC and the mapper get
the same seed, images are entered into the database in natural name order (``img2`` before
``img10``, :func:`nerase.io.image_order_key`, the order the importers list photos in) before the
(multi-threaded) feature extraction, so their ids do not depend on thread timing, and the mapper
runs on ``mapping_threads=1`` by default.  With these settings two runs on the same machine and
library build give identical models (checked on fox); with ``mapping_threads > 1`` COLMAP's mapper
is not repeatable (poses differ slightly between runs).
"""

from __future__ import annotations

import dataclasses
import logging
import shutil
import time
from pathlib import Path
from typing import Any

import pycolmap

from nerase.colmap.model import SUPPORTED_CAMERA_MODELS
from nerase.io import InputError, atomic_dir, image_order_key, list_images

__all__ = ["MIN_IMAGES", "SfmResult", "run_sfm", "sfm_image_names"]

MIN_IMAGES = 3


@dataclasses.dataclass
class SfmResult:
    """Outcome of :func:`run_sfm`.

    Attributes:
        model_dir: COLMAP TEXT model (cameras.txt, images.txt, points3D.txt) of the largest
            reconstruction.
        timings: seconds per step: ``features_s``, ``matching_s``, ``mapping_s``, ``total_s``.
        num_images: images given to COLMAP.
        num_registered: images with an estimated pose in the written model.
        registered: their file names (relative to ``image_dir``), sorted.
        unregistered: the other input names, sorted.
        mean_reprojection_error: mean reprojection error of the model's 3D points, in pixels.
        num_points3d: number of triangulated points in the model.
        num_models: how many separate reconstructions the mapper produced (only the largest is
            written).
    """

    model_dir: Path
    timings: dict[str, float]
    num_images: int
    num_registered: int
    registered: list[str]
    unregistered: list[str]
    mean_reprojection_error: float
    num_points3d: int
    num_models: int

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["model_dir"] = str(self.model_dir)
        return d


def sfm_image_names(image_dir: Path, image_names: list[str] | None = None) -> list[str]:
    """The images :func:`run_sfm` poses, in :func:`~nerase.io.image_order_key` order (the database
    order): ``image_names`` (checked to exist) or every image :func:`~nerase.io.list_images` finds.
    InputError for a missing folder or image, or fewer than :data:`MIN_IMAGES` images."""
    if not image_dir.is_dir():
        raise InputError(f"{image_dir}: image folder not found")
    if image_names is None:
        names = [p.name for p in list_images(image_dir)]
    else:
        names = sorted(dict.fromkeys(str(n) for n in image_names), key=image_order_key)
        missing = [n for n in names if not (image_dir / n).is_file()]
        if missing:
            shown = ", ".join(missing[:5]) + (" ..." if len(missing) > 5 else "")
            raise InputError(f"{image_dir}: {len(missing)} listed image(s) not found: {shown}")
    if len(names) < MIN_IMAGES:
        raise InputError(f"{image_dir}: structure from motion needs at least {MIN_IMAGES} images, found {len(names)}")
    return names


def _fresh_work_dir(work_dir: Path) -> tuple[Path, Path, Path]:
    """(database, sparse/, model/) in ``work_dir``, with any previous run's files removed."""
    work_dir.mkdir(parents=True, exist_ok=True)
    database_path = work_dir / "database.db"
    sparse_dir = work_dir / "sparse"
    for stale in (database_path, work_dir / "database.db-wal", work_dir / "database.db-shm"):
        stale.unlink(missing_ok=True)
    model_dir = work_dir / "model"
    shutil.rmtree(sparse_dir, ignore_errors=True)
    shutil.rmtree(model_dir, ignore_errors=True)  # never leave a previous run's model behind
    sparse_dir.mkdir()
    return database_path, sparse_dir, model_dir


def _extract_features(
    database_path: Path,
    image_dir: Path,
    names: list[str],
    camera_model: str,
    single_camera: bool,
    max_image_size: int,
    max_num_features: int,
    num_threads: int,
    log: logging.Logger,
) -> None:
    """SIFT features of ``names`` into a new database, the images registered in name order."""
    reader = pycolmap.ImageReaderOptions()
    reader.camera_model = camera_model
    extraction = pycolmap.FeatureExtractionOptions()
    extraction.use_gpu = False
    extraction.num_threads = num_threads
    extraction.max_image_size = max_image_size
    extraction.sift.max_num_features = max_num_features
    camera_mode = pycolmap.CameraMode.SINGLE if single_camera else pycolmap.CameraMode.PER_IMAGE
    log.info(
        "COLMAP: extracting SIFT features from %d images in %s (max size %d px, %d threads)",
        len(names),
        image_dir,
        max_image_size,
        num_threads,
    )
    # Register the images first, one by one in name order: multi-threaded extraction would
    # otherwise number them in completion order, and the mapper's choices depend on the ids.
    pycolmap.Database.open(database_path).close()
    pycolmap.import_images(database_path, image_dir, camera_mode=camera_mode, image_names=names, options=reader)
    pycolmap.extract_features(
        database_path,
        image_dir,
        image_names=names,
        camera_mode=camera_mode,
        reader_options=reader,
        extraction_options=extraction,
        device=pycolmap.Device.cpu,
    )


def _match_features(
    database_path: Path, matcher: str, sequential_overlap: int, num_threads: int, seed: int, log: logging.Logger
) -> None:
    """Exhaustive or sequential matching with geometric verification (RANSAC seeded)."""
    matching = pycolmap.FeatureMatchingOptions()
    matching.use_gpu = False
    matching.num_threads = num_threads
    verification = pycolmap.TwoViewGeometryOptions()
    verification.ransac.random_seed = seed
    log.info("COLMAP: %s matching", matcher)
    if matcher == "exhaustive":
        pycolmap.match_exhaustive(
            database_path,
            matching_options=matching,
            verification_options=verification,
            device=pycolmap.Device.cpu,
        )
    else:
        pairing = pycolmap.SequentialPairingOptions()
        pairing.overlap = sequential_overlap
        pairing.num_threads = num_threads
        pycolmap.match_sequential(
            database_path,
            matching_options=matching,
            pairing_options=pairing,
            verification_options=verification,
            device=pycolmap.Device.cpu,
        )


def _count_matches(database_path: Path, num_images: int, log: logging.Logger) -> int:
    """Log the database's keypoints and verified pairs; return the number of verified pairs."""
    db = pycolmap.Database.open(database_path)
    try:
        num_pairs = db.num_verified_image_pairs()
        num_keypoints = db.num_keypoints()
    finally:
        db.close()
    log.info(
        "COLMAP: %d keypoints (%.0f per image), %d verified image pairs",
        num_keypoints,
        num_keypoints / num_images,
        num_pairs,
    )
    return num_pairs


def _map(
    database_path: Path,
    image_dir: Path,
    sparse_dir: Path,
    names: list[str],
    refine_principal_point: bool,
    mapping_threads: int,
    seed: int,
    log: logging.Logger,
) -> dict:
    """Incremental mapping (seeded) into ``sparse_dir``: the reconstructions by index."""
    mapping = pycolmap.IncrementalPipelineOptions()
    mapping.num_threads = mapping_threads
    mapping.random_seed = seed
    mapping.mapper.num_threads = mapping_threads
    mapping.mapper.random_seed = seed
    mapping.triangulation.random_seed = seed
    mapping.image_names = names
    mapping.ba_refine_principal_point = refine_principal_point
    log.info("COLMAP: incremental mapping (%d thread%s)", mapping_threads, "" if mapping_threads == 1 else "s")
    return pycolmap.incremental_mapping(database_path, image_dir, sparse_dir, options=mapping)


def _largest_model(models: dict, image_dir: Path, names: list[str], num_pairs: int):
    """The reconstruction with the most registered images (then points) and its image names, or
    InputError when there is none or it registers fewer than :data:`MIN_IMAGES`."""
    if not models:
        raise InputError(
            f"{image_dir}: COLMAP could not reconstruct any camera from {len(names)} images "
            f"({num_pairs} verified image pairs); the images may not overlap enough or lack texture"
        )
    best = max(models.values(), key=lambda r: (r.num_reg_images(), r.num_points3D()))
    registered = sorted(best.image(i).name for i in best.reg_image_ids())
    if len(registered) < MIN_IMAGES:
        raise InputError(
            f"{image_dir}: COLMAP registered only {len(registered)} of {len(names)} images "
            f"(at least {MIN_IMAGES} needed); the images may not overlap enough or lack texture"
        )
    return best, registered


def _log_result(result: SfmResult, log: logging.Logger) -> None:
    timings = result.timings
    log.info(
        "COLMAP: registered %d/%d images, %d points, reprojection error %.3f px, %.1f s "
        "(features %.1f, matching %.1f, mapping %.1f)",
        result.num_registered,
        result.num_images,
        result.num_points3d,
        result.mean_reprojection_error,
        timings["total_s"],
        timings["features_s"],
        timings["matching_s"],
        timings["mapping_s"],
    )
    if result.unregistered:
        log.warning("COLMAP: %d images not registered: %s", len(result.unregistered), ", ".join(result.unregistered))


def run_sfm(
    image_dir: str | Path,
    work_dir: str | Path,
    *,
    image_names: list[str] | None = None,
    camera_model: str = "OPENCV",
    single_camera: bool = True,
    matcher: str = "exhaustive",
    sequential_overlap: int = 10,
    max_image_size: int = 1600,
    max_num_features: int = 8192,
    refine_principal_point: bool = False,
    num_threads: int = 2,
    mapping_threads: int = 1,
    seed: int = 0,
    logger: logging.Logger | None = None,
) -> SfmResult:
    """Estimate camera poses and intrinsics of the images in ``image_dir`` with COLMAP.

    Args:
        image_dir: folder of images.
        work_dir: scratch and output folder; ``database.db``, ``sparse/`` (the mapper's binary
            models) and ``model/`` (the TEXT model returned) are (re)created in it.
        image_names: images to use, relative to ``image_dir``; default: every image file in it
            (:func:`nerase.io.list_images`).
        camera_model: COLMAP camera model to estimate, one of :data:`SUPPORTED_CAMERA_MODELS`.
        single_camera: all images share one camera (intrinsics); otherwise one camera per image.
        matcher: ``"exhaustive"`` (all pairs; best for up to a few hundred images) or
            ``"sequential"`` (each image with its ``sequential_overlap`` successors in name
            order, which is also the database order; for video-like captures).
        max_image_size: longer image side used for feature extraction (larger images are
            downscaled for SIFT only; the cameras keep the full resolution).
        max_num_features: most SIFT features per image.
        refine_principal_point: let bundle adjustment refine the principal point (COLMAP's
            default keeps it at the image centre, which is safer for small or weakly
            constrained sets; a capture whose true principal point is off-centre then gets
            camera rotations biased by about atan(offset / focal)).
        num_threads: CPU threads for feature extraction and matching (results do not depend
            on it).
        mapping_threads: CPU threads for incremental mapping.  The default 1 keeps the
            reconstruction bit-for-bit repeatable; COLMAP's mapper is not repeatable with more
            threads, and on captures of tens of images it gains nothing from them (fox, 50
            images at 270x480: 5.3 s with 1 thread, 5.8 s with 2).
        seed: PRNG seed for RANSAC and the mapper.
        logger: progress messages go here (default: the ``nerase`` logger).

    Returns:
        :class:`SfmResult`.

    Raises:
        InputError: fewer than 3 images, listed images missing, or COLMAP registers fewer than 3
            images (the message names ``image_dir``).
        ValueError: unknown ``camera_model`` or ``matcher``, or a thread count below 1.
    """
    log = logger or logging.getLogger("nerase")
    image_dir = Path(image_dir)
    work_dir = Path(work_dir)
    if camera_model not in SUPPORTED_CAMERA_MODELS:
        raise ValueError(f"camera_model must be one of {SUPPORTED_CAMERA_MODELS}, got {camera_model!r}")
    if matcher not in ("exhaustive", "sequential"):
        raise ValueError(f"matcher must be 'exhaustive' or 'sequential', got {matcher!r}")
    if num_threads < 1 or mapping_threads < 1:
        raise ValueError(f"num_threads and mapping_threads must be >= 1, got {num_threads}, {mapping_threads}")
    names = sfm_image_names(image_dir, image_names)
    database_path, sparse_dir, model_dir = _fresh_work_dir(work_dir)

    pycolmap.set_random_seed(seed)
    t_start = time.perf_counter()
    _extract_features(
        database_path, image_dir, names, camera_model, single_camera, max_image_size, max_num_features, num_threads, log
    )
    t_features = time.perf_counter()
    _match_features(database_path, matcher, sequential_overlap, num_threads, seed, log)
    t_matching = time.perf_counter()
    num_pairs = _count_matches(database_path, len(names), log)
    models = _map(database_path, image_dir, sparse_dir, names, refine_principal_point, mapping_threads, seed, log)
    t_mapping = time.perf_counter()

    best, registered = _largest_model(models, image_dir, names, num_pairs)
    with atomic_dir(model_dir) as tmp:
        best.write_text(tmp)
    timings = {
        "features_s": t_features - t_start,
        "matching_s": t_matching - t_features,
        "mapping_s": t_mapping - t_matching,
        "total_s": time.perf_counter() - t_start,
    }
    result = SfmResult(
        model_dir=model_dir,
        timings=timings,
        num_images=len(names),
        num_registered=len(registered),
        registered=registered,
        unregistered=sorted(set(names) - set(registered)),
        mean_reprojection_error=float(best.compute_mean_reprojection_error()),
        num_points3d=int(best.num_points3D()),
        num_models=len(models),
    )
    _log_result(result, log)
    return result
