"""Videos that play in every browser: H.264 (yuv420p) MP4 files from uint8 RGB frames.

The encoder is the ffmpeg binary that the ``imageio-ffmpeg`` wheel ships (with libx264), so nothing
outside the Python environment is needed. Frames of odd width or height are padded by one edge
pixel (yuv420p halves the chroma planes, so H.264 there needs even sizes); the index (``moov``)
goes first so that a browser starts playing before the whole file is read; one encoder thread and
no time stamps in the container make the same frames give the same bytes. Files are written to a
temporary name next to the target and renamed when whole (:func:`nerase.io.atomic_file`), and only
when the encoder exits cleanly.
"""

from __future__ import annotations

import base64
import errno
import html
import subprocess
from pathlib import Path

import numpy as np

from nerase.io import atomic_file

#: x264's constant rate factor: 18 is visually lossless for rendered frames.
CRF = 18


def even_frame(frame: np.ndarray) -> np.ndarray:
    """``frame`` (H, W, 3) uint8, padded by repeating its last row / column to even sizes."""
    h, w = frame.shape[:2]
    pad = ((0, h % 2), (0, w % 2), (0, 0))
    return np.pad(frame, pad, mode="edge") if h % 2 or w % 2 else frame


def write_mp4(path: str | Path, frames: list[np.ndarray], fps: int = 24) -> None:
    """An H.264 (yuv420p) MP4 of ``frames`` (uint8 RGB, all of one size) at ``fps``, written whole
    or not at all. An empty list, frames of several sizes or not uint8 RGB are an error naming
    ``path``; so is an encoder that fails (its exit status and the end of what it printed), a full
    disk a :class:`nerase.io.DiskFullError` naming ``path``."""
    import imageio_ffmpeg

    path = Path(path)
    if not frames:
        raise ValueError(f"{path}: no frames to write")
    shape = frames[0].shape
    for f in frames:
        f = np.asarray(f)
        if f.dtype != np.uint8 or f.ndim != 3 or f.shape[2] != 3:
            raise ValueError(f"{path}: frames must be H x W x 3 uint8 RGB, got {f.dtype} of shape {f.shape}")
        if f.shape != shape:
            raise ValueError(f"{path}: every frame must have the first frame's shape {shape}, got {f.shape}")
    if fps <= 0:
        raise ValueError(f"{path}: fps must be positive, got {fps}")
    h, w = shape[0] + shape[0] % 2, shape[1] + shape[1] % 2
    with atomic_file(path, "wb") as fh:
        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-hide_banner", "-loglevel", "error", "-f", "rawvideo",
               "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", str(fps), "-i", "-", "-an", "-c:v", "libx264",
               "-pix_fmt", "yuv420p", "-crf", str(CRF), "-preset", "medium", "-threads", "1",
               "-movflags", "+faststart", "-map_metadata", "-1", "-fflags", "+bitexact", "-flags:v", "+bitexact",
               "-f", "mp4", fh.name]
        data = b"".join(np.ascontiguousarray(even_frame(np.asarray(f))).tobytes() for f in frames)
        proc = subprocess.run(cmd, input=data, capture_output=True, check=False)
        if proc.returncode != 0:
            said = proc.stderr.decode(errors="replace").strip()[-600:]
            if "No space left on device" in said:
                raise OSError(errno.ENOSPC, f"{path}: the encoder ran out of space ({said})")
            raise RuntimeError(f"{path}: ffmpeg failed with exit status {proc.returncode}: {said}")


def write_player(path: str | Path, video: str | Path, title: str) -> None:
    """A one-file HTML page that plays ``video`` (an MP4), embedded as a data URI, so that the page
    plays wherever it is opened, also inside Snakemake's self-contained report (which shows an HTML
    result in a frame, and offers an MP4 only as a download)."""
    data = base64.b64encode(Path(video).read_bytes()).decode("ascii")
    t = html.escape(title)
    page = ('<!doctype html><html lang="en"><head><meta charset="utf-8">'
            f"<title>{t}</title><style>body{{margin:0;background:#111;color:#ddd;font:13px system-ui,sans-serif}}"
            "video{display:block;max-width:100%;margin:8px auto}p{text-align:center}</style></head>"
            '<body><video id="video" controls autoplay muted loop playsinline preload="auto" '
            f'src="data:video/mp4;base64,{data}"></video><p>{t}</p></body></html>\n')
    with atomic_file(path, "wb") as fh:  # plain ASCII: any other character as a character reference
        fh.write(page.encode("ascii", "xmlcharrefreplace"))


def probe(path: str | Path) -> dict:
    """What a video file holds, as its decoder reads it: ``codec``, ``pix_fmt``, ``width``,
    ``height``, ``fps`` and the number of ``frames`` decoded."""
    import imageio_ffmpeg

    reader = imageio_ffmpeg.read_frames(str(path))
    meta = next(reader)
    n = sum(1 for _ in reader)
    return {"codec": meta.get("codec"), "pix_fmt": str(meta.get("pix_fmt", "")).split("(")[0],
            "width": int(meta["size"][0]), "height": int(meta["size"][1]), "fps": float(meta.get("fps", 0)),
            "frames": n}
