"""Loading a user-supplied ONNX model with onnxruntime (CPU), with errors that name the file."""

from __future__ import annotations

import os
from pathlib import Path

import onnxruntime as ort

from nerase.io import InputError


def open_session(path: str | os.PathLike, what: str, threads: int = 0):
    """An ``onnxruntime.InferenceSession`` for ``path``; ``what`` names the model in errors."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: {what} not found")
    opts = ort.SessionOptions()
    if threads:
        opts.intra_op_num_threads = int(threads)
    try:
        return ort.InferenceSession(str(path), opts, providers=["CPUExecutionProvider"])
    except Exception as exc:  # onnxruntime raises its own exception types
        raise InputError(f"{path}: not a loadable ONNX model ({exc})") from None
