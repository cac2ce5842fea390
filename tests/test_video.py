"""The MP4 writer: H.264 in yuv420p at even sizes (what browsers decode), the frames decoded back as
written, the same bytes for the same frames, written whole or not at all."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from nerase.video import even_frame, probe, write_mp4, write_player


def moving_square(n: int, h: int, w: int) -> list[np.ndarray]:
    frames = []
    for k in range(n):
        f = np.full((h, w, 3), (40, 90, 160), np.uint8)
        f[10:30, 5 + 2 * k:25 + 2 * k] = (250, 240, 20)
        frames.append(f)
    return frames


@pytest.mark.parametrize("h, w", [(48, 64), (47, 63)])
def test_h264_yuv420p_at_even_sizes_decodes_to_the_frames(tmp_path: Path, h: int, w: int) -> None:
    import imageio_ffmpeg

    frames = moving_square(12, h, w)
    write_mp4(tmp_path / "v.mp4", frames, fps=12)
    info = probe(tmp_path / "v.mp4")
    assert info["codec"] == "h264" and info["pix_fmt"] == "yuv420p", info  # not mp4v, which browsers refuse
    assert (info["width"], info["height"]) == (w + w % 2, h + h % 2) and info["frames"] == 12 and info["fps"] == 12
    reader = imageio_ffmpeg.read_frames(str(tmp_path / "v.mp4"))
    next(reader)
    back = [np.frombuffer(b, np.uint8).reshape(info["height"], info["width"], 3) for b in reader]
    for k in (0, 6, 11):  # the square moves: each frame decodes close to its own, not another's
        err = np.abs(back[k][:h, :w].astype(int) - frames[k].astype(int)).mean()
        other = np.abs(back[k][:h, :w].astype(int) - frames[(k + 5) % 12].astype(int)).mean()
        assert err < 6.0 and other > 15.0, (k, err, other)  # yuv420p halves the chroma at the edges
    # the index is at the start of the file (a browser plays before it has read the whole file)
    data = (tmp_path / "v.mp4").read_bytes()
    assert 0 < data.find(b"moov") < data.find(b"mdat")
    assert not [p for p in tmp_path.iterdir() if p.name != "v.mp4"]  # no temporary file left


def test_same_frames_same_bytes(tmp_path: Path) -> None:
    frames = moving_square(8, 32, 48)
    write_mp4(tmp_path / "a.mp4", frames)
    write_mp4(tmp_path / "b.mp4", frames)
    assert (tmp_path / "a.mp4").read_bytes() == (tmp_path / "b.mp4").read_bytes()


def test_even_frame_repeats_the_edge() -> None:
    f = np.arange(3 * 5 * 3, dtype=np.uint8).reshape(3, 5, 3)
    e = even_frame(f)
    assert e.shape == (4, 6, 3) and (e[:3, :5] == f).all() and (e[3, :5] == f[2]).all() and (e[:3, 5] == f[:, 4]).all()
    assert even_frame(e) is e


def test_bad_frames_are_named_and_leave_nothing(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="v.mp4: no frames"):
        write_mp4(tmp_path / "v.mp4", [])
    with pytest.raises(ValueError, match="first frame's shape"):
        write_mp4(tmp_path / "v.mp4", [np.zeros((8, 8, 3), np.uint8), np.zeros((8, 10, 3), np.uint8)])
    with pytest.raises(ValueError, match="RGB"):
        write_mp4(tmp_path / "v.mp4", [np.zeros((8, 8), np.uint8)])
    assert not list(tmp_path.iterdir())


def test_the_player_page_embeds_the_video(tmp_path: Path) -> None:
    import base64
    import re

    write_mp4(tmp_path / "v.mp4", moving_square(4, 16, 16))
    write_player(tmp_path / "v.html", tmp_path / "v.mp4", "path <with> object")
    page = (tmp_path / "v.html").read_text()
    data = re.search(r'src="data:video/mp4;base64,([^"]+)"', page).group(1)
    assert base64.b64decode(data) == (tmp_path / "v.mp4").read_bytes()
    assert "<title>path &lt;with&gt; object</title>" in page and "<video" in page


def test_float_frames_are_refused_not_turned_black(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="uint8 RGB, got float64"):
        write_mp4(tmp_path / "v.mp4", [np.full((8, 8, 3), 0.5)])
    with pytest.raises(ValueError, match="fps must be positive"):
        write_mp4(tmp_path / "v.mp4", moving_square(2, 8, 8), fps=0)
    assert not list(tmp_path.iterdir())


def test_a_failing_encoder_leaves_no_video_and_says_why(tmp_path: Path, monkeypatch) -> None:
    import imageio_ffmpeg

    from nerase.io import DiskFullError

    fake = tmp_path / "bin" / "ffmpeg"
    fake.parent.mkdir()
    fake.write_text("#!/bin/sh\ncat > /dev/null\necho 'Conversion failed: bad thing' >&2\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setattr(imageio_ffmpeg, "get_ffmpeg_exe", lambda: str(fake))
    out = tmp_path / "out"
    out.mkdir()
    with pytest.raises(RuntimeError, match=r"v.mp4: ffmpeg failed with exit status 3: Conversion failed: bad thing"):
        write_mp4(out / "v.mp4", moving_square(2, 8, 8))
    fake.write_text("#!/bin/sh\ncat > /dev/null\necho 'av_interleaved_write_frame(): No space left on device' >&2\n"
                    "exit 1\n")
    with pytest.raises(DiskFullError, match=r"v.mp4: no space left"):
        write_mp4(out / "v.mp4", moving_square(2, 8, 8))
    assert not list(out.iterdir())  # neither the video nor a temporary file
