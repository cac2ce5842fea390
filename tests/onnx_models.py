"""Toy ONNX models the segmenter and inpainter tests load (onnx is imported only when one is built)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def save_model(model, path: Path) -> Path:
    import onnx

    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def red_model(path: Path, channels: int = 3) -> Path:
    """logits = 30 * (R - G) - 3: a 1x1 convolution that finds red things (dynamic size)."""
    from onnx import TensorProto, helper, numpy_helper

    w = np.zeros((1, channels, 1, 1), np.float32)
    w[0, 0], w[0, 1] = 30.0, -30.0
    graph = helper.make_graph(
        [helper.make_node("Conv", ["image", "w", "b"], ["logits"])],
        "red",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, channels, "H", "W"])],
        [helper.make_tensor_value_info("logits", TensorProto.FLOAT, [1, 1, "H", "W"])],
        initializer=[numpy_helper.from_array(w, "w"), numpy_helper.from_array(np.array([-3.0], np.float32), "b")],
    )
    return save_model(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), path)


def prior_model(path: Path, fixed: tuple[int, int] | None = None) -> Path:
    """Returns its prior input unchanged (a second input), optionally at a fixed size (W, H)."""
    from onnx import TensorProto, helper

    h, w = (fixed[1], fixed[0]) if fixed else ("H", "W")
    graph = helper.make_graph(
        [helper.make_node("Identity", ["prior"], ["out"])],
        "prior",
        [
            helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, h, w]),
            helper.make_tensor_value_info("prior", TensorProto.FLOAT, [1, 1, h, w]),
        ],
        [helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 1, h, w])],
    )
    return save_model(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), path)


def fill_model(path: Path, value: float = 0.5, fixed: tuple[int, int] | None = None, scale: float = 1.0) -> Path:
    """out = scale * (image * (1 - mask) + value * mask): a 'model' with LaMa's contract."""
    from onnx import TensorProto, helper, numpy_helper

    h, w = fixed if fixed else ("H", "W")
    consts = [numpy_helper.from_array(np.array(v, np.float32), name) for name, v in
              (("one", 1.0), ("value", value), ("scale", scale))]
    nodes = [
        helper.make_node("Sub", ["one", "mask"], ["keep"]),
        helper.make_node("Mul", ["image", "keep"], ["kept"]),
        helper.make_node("Mul", ["mask", "value"], ["filled"]),
        helper.make_node("Add", ["kept", "filled"], ["sum"]),
        helper.make_node("Mul", ["sum", "scale"], ["out"]),
    ]
    graph = helper.make_graph(
        nodes, "fill",
        [helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, h, w]),
         helper.make_tensor_value_info("mask", TensorProto.FLOAT, [1, 1, h, w])],
        [helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 3, h, w])],
        initializer=consts,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)])
    return save_model(model, path)


def noise_model(path: Path) -> Path:
    """out = image * (1 - mask) + U(0, 1) * mask: a stochastic fill (a new draw on every run)."""
    from onnx import TensorProto, helper, numpy_helper

    nodes = [
        helper.make_node("Sub", ["one", "mask"], ["keep"]),
        helper.make_node("Mul", ["image", "keep"], ["kept"]),
        helper.make_node("RandomUniformLike", ["image"], ["noise"], low=0.0, high=1.0),
        helper.make_node("Mul", ["noise", "mask"], ["filled"]),
        helper.make_node("Add", ["kept", "filled"], ["out"]),
    ]
    graph = helper.make_graph(
        nodes,
        "noise",
        [
            helper.make_tensor_value_info("image", TensorProto.FLOAT, [1, 3, "H", "W"]),
            helper.make_tensor_value_info("mask", TensorProto.FLOAT, [1, 1, "H", "W"]),
        ],
        [helper.make_tensor_value_info("out", TensorProto.FLOAT, [1, 3, "H", "W"])],
        initializer=[numpy_helper.from_array(np.array(1.0, np.float32), "one")],
    )
    return save_model(helper.make_model(graph, opset_imports=[helper.make_opsetid("", 13)]), path)
