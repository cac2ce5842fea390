"""Small, shared file helpers: atomic outputs, logging set-up, JSON with numpy values, image-file
listing in natural name order, and the machine a timing report was measured on."""

from __future__ import annotations

import contextlib
import copy
import errno
import json
import logging
import os
import platform
import re
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import jsonschema
import numpy as np


class InputError(ValueError):
    """Bad input data: the message names the file and what is wrong with it."""


#: File extensions (compared lower-case) that count as images, in the order masks are looked for.
IMAGE_EXTENSIONS = (".png", ".jpg", ".jpeg", ".tif", ".tiff", ".bmp", ".webp")


def natural_key(s: str) -> list:
    """Sort key that orders embedded numbers numerically: r_2 < r_10."""
    return [int(t) if t.isdigit() else t.lower() for t in re.split(r"(\d+)", s)]


def image_order_key(name: str) -> tuple[list, str]:
    """The order of image files: natural (:func:`natural_key`), names equal under it (``a01`` and
    ``a1``, ``A`` and ``a``) by the name itself, so the order never depends on the file system."""
    return natural_key(name), name


def list_images(folder: str | os.PathLike) -> list[Path]:
    """Image files directly inside ``folder`` (by extension, case-insensitive), ordered by
    :func:`image_order_key` of their names; ``[]`` when ``folder`` is not a directory. The one
    listing of the importers and the COLMAP fallback."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    files = [p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_EXTENSIONS]
    return sorted(files, key=lambda p: image_order_key(p.name))


def describe_machine() -> dict:
    """CPU model, core count and Python version of this machine (for timing reports)."""
    cpu = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "python": platform.python_version()}


class DiskFullError(OSError):
    """An output could not be written: its file system is full (or over quota)."""


def _full_disk_cause(exc: BaseException | None) -> OSError | None:
    """The full-disk (or over-quota) OSError in ``exc``'s chain, followed through ``__cause__`` and
    ``__context__`` (even past ``raise ... from None``): a writer may wrap it (torch.save raises a
    RuntimeError while handling it). An interrupt (not an Exception) is never one."""
    if not isinstance(exc, Exception):
        return None
    seen = 0
    while exc is not None and seen < 16:
        if isinstance(exc, DiskFullError):
            return None
        if isinstance(exc, OSError) and exc.errno in (errno.ENOSPC, errno.EDQUOT):
            return exc
        exc, seen = exc.__cause__ or exc.__context__, seen + 1
    return None


def _raise_if_disk_full(exc: BaseException, target: Path) -> None:
    """Re-raise a full-disk error while writing ``target`` as a :class:`DiskFullError` naming it."""
    cause = _full_disk_cause(exc)
    if cause is not None:
        where = f" ({cause.filename}: {cause.strerror})" if cause.filename else f" ({cause.strerror})"
        raise DiskFullError(cause.errno, f"{target}: no space left on its device while writing it{where}; the "
                                         "partial output was removed, outputs written before are kept: free space "
                                         "and rerun") from exc


@contextlib.contextmanager
def atomic_dir(target: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary directory next to ``target``; rename it to ``target`` on success.

    On any exception the temporary directory is removed and ``target`` is left untouched, so an
    output directory appears whole or not at all.
    """
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.tmp-", dir=target.parent))
    try:
        yield tmp
    except BaseException as exc:
        shutil.rmtree(tmp, ignore_errors=True)
        _raise_if_disk_full(exc, target)
        raise
    if target.exists():
        shutil.rmtree(target)
    os.replace(tmp, target)


@contextlib.contextmanager
def atomic_file(target: str | os.PathLike, mode: str = "w") -> Iterator[Any]:
    """Open a temporary file next to ``target`` and rename it over ``target`` when done."""
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.tmp-", dir=target.parent)
    os.close(fd)
    try:
        with open(tmp, mode) as fh:
            yield fh
    except BaseException as exc:
        with contextlib.suppress(FileNotFoundError):
            os.unlink(tmp)
        _raise_if_disk_full(exc, target)
        raise
    os.replace(tmp, target)


def _json_default(obj: Any) -> Any:
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


def write_json(path: str | os.PathLike, data: Any) -> None:
    """Write ``data`` as indented JSON, atomically; numpy arrays and scalars are converted."""
    with atomic_file(path) as fh:
        json.dump(data, fh, indent=2, default=_json_default)
        fh.write("\n")


def read_json(path: str | os.PathLike) -> Any:
    path = Path(path)
    try:
        with open(path) as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise InputError(f"{path}: file not found") from None
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None


def read_benchmark(path: str | os.PathLike) -> dict[str, float] | None:
    """The last row of a Snakemake ``benchmark:`` file (tab-separated, a header line, one row per
    repeat) as numbers by column (``s``, ``max_rss``, ``cpu_time``...; a column that is not a
    number, such as ``h:m:s`` or ``NA``, is NaN); None while the file is missing, empty or has no row."""
    try:
        lines = [ln for ln in Path(path).read_text().splitlines() if ln.strip()]
    except OSError:
        return None
    if len(lines) < 2:
        return None
    out = {}
    for key, value in zip(lines[0].split("\t"), lines[-1].split("\t"), strict=False):
        try:
            out[key] = float(value)
        except ValueError:
            out[key] = float("nan")
    return out


def _defaults_filling(base):
    """The validator class ``base`` extended to write each ``properties`` default into the instance
    before checking it. Nested objects with ``default: {}`` get their own defaults too, because the
    filled-in value is then validated (and so filled) like any other."""
    validate_properties = base.VALIDATORS["properties"]

    def set_defaults(validator, properties, instance, schema):
        if isinstance(instance, dict):
            for name, sub in properties.items():
                if isinstance(sub, dict) and "default" in sub and name not in instance:
                    instance[name] = copy.deepcopy(sub["default"])
        yield from validate_properties(validator, properties, instance, schema)

    return jsonschema.validators.extend(base, {"properties": set_defaults})


def validate_with_defaults(instance: Any, schema: dict, what: str, folder: str | os.PathLike | None = None) -> Any:
    """A deep copy of ``instance`` checked against the JSON schema ``schema`` (its ``$schema``'s
    draft, else draft-07) with every default filled in, as ``snakemake.utils.validate(...,
    set_default=True)`` fills a config. ``folder``: where the schema's relative ``$ref`` files lie.

    Raises:
        InputError: ``what`` (the file and what it is), then the first ten problems, each with where.
    """
    import referencing
    import referencing.jsonschema
    import yaml

    base = jsonschema.validators.validator_for(schema, default=jsonschema.Draft7Validator)
    spec = referencing.jsonschema.specification_with(schema.get("$schema", "http://json-schema.org/draft-07/schema#"))

    def retrieve(uri: str):
        path = Path(folder or ".") / uri
        try:
            return referencing.Resource.from_contents(yaml.safe_load(path.read_text()), default_specification=spec)
        except OSError as exc:
            raise InputError(f"{what}: the schema's $ref {uri} cannot be read ({exc})") from None

    validator = _defaults_filling(base)(schema, registry=referencing.Registry(retrieve=retrieve))
    instance = copy.deepcopy(instance)
    errors = sorted(validator.iter_errors(instance), key=lambda e: list(map(str, e.absolute_path)))
    if errors:
        lines = "\n  ".join(f"{'/'.join(str(p) for p in e.absolute_path) or '(top level)'}: {e.message}"
                            for e in errors[:10])
        raise InputError(f"{what}:\n  {lines}")
    return instance


def setup_logging(log_file: str | os.PathLike | None = None, level: int = logging.INFO) -> logging.Logger:
    """Log to ``log_file`` (the rule's ``log:``) and to stderr; return the ``nerase`` logger."""
    logger = logging.getLogger("nerase")
    logger.setLevel(level)
    logger.handlers.clear()
    fmt = logging.Formatter("%(asctime)s %(levelname)s %(name)s: %(message)s")
    handlers: list[logging.Handler] = [logging.StreamHandler(sys.stderr)]
    if log_file is not None:
        Path(log_file).parent.mkdir(parents=True, exist_ok=True)
        handlers.append(logging.FileHandler(log_file, mode="w"))
    for h in handlers:
        h.setFormatter(fmt)
        logger.addHandler(h)
    return logger


class _Tee:
    """A text stream writing to several streams (progress bars to the terminal and the log)."""

    def __init__(self, *streams):
        self.streams = streams

    def write(self, text: str) -> int:
        for s in self.streams:
            s.write(text)
            s.flush()
        return len(text)

    def flush(self) -> None:
        for s in self.streams:
            s.flush()

    def isatty(self) -> bool:
        return False


@contextlib.contextmanager
def logged_step(log_file: str | os.PathLike | None) -> Iterator[logging.Logger]:
    """Logging for one pipeline step: messages, progress bars (anything written to stderr) and any
    failure (with its cause) go to ``log_file``.

    Bad input (``InputError``) is logged as its message alone, which names the file and the
    problem; other exceptions with their traceback. The exception is re-raised either way so the
    job fails and Snakemake removes its outputs.
    """
    logger = setup_logging(None)
    stderr = sys.stderr
    log_stream = None
    if log_file is not None:
        Path(log_file).parent.mkdir(parents=True, exist_ok=True)
        log_stream = open(log_file, "w")  # noqa: SIM115 - closed below
        handler = logging.StreamHandler(log_stream)
        handler.setFormatter(logger.handlers[0].formatter)
        logger.addHandler(handler)
        sys.stderr = _Tee(stderr, log_stream)
    try:
        yield logger
    except InputError as exc:
        logger.error("bad input: %s", exc)
        raise
    except DiskFullError as exc:
        logger.error("disk full: %s", exc.strerror)
        raise
    except BaseException:
        logger.exception("step failed")
        raise
    finally:
        sys.stderr = stderr
        if log_stream is not None:
            for h in [h for h in logger.handlers if getattr(h, "stream", None) is log_stream]:
                logger.removeHandler(h)
            log_stream.close()
