"""The claims the tests make about the removal's scores, each stated once."""

from __future__ import annotations


def steadier_and_as_accurate(a: dict, b: dict, *, factor: float = 1.0, margin_db: float = 0.0) -> bool:
    """Fill ``a`` is steadier than fill ``b`` (removal summaries, :func:`removal_table`'s): its flicker
    below ``factor`` times ``b``'s AND its masked PSNR no lower than ``b``'s less ``margin_db``. Flicker
    alone rewards any fill that is steady through the plane, right or wrong."""
    return a["flicker"] < factor * b["flicker"] and a["masked_psnr"] >= b["masked_psnr"] - margin_db
