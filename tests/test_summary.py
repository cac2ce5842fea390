"""The summary step: a results folder's benchmarks, curves and metrics as tidy tables."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from nerase.steps.summary import (
    benchmark_table,
    curve_table,
    metrics_table,
    provenance,
    removal_budget_table,
    split_job_name,
    summarize,
)

HEADER = "s\th:m:s\tmax_rss\tmax_vms\tmax_uss\tmax_pss\tio_in\tio_out\tmean_load\tcpu_time\n"


def _bench(root: Path, rule: str, name: str, *seconds: float) -> None:
    p = root / "benchmarks" / rule / f"{name}.tsv"
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(HEADER + "".join(f"{s}\t0:00:01\t{100 + s}\t1\t1\t1\t0\t0\t50\t{s / 2}\n" for s in seconds))


def _json(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data))


def _curve(folder: Path, preset: str, points: list[tuple[int, float, float]], seconds: float) -> None:
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "curve.csv").write_text("step,train_time_s,psnr,ssim,loss\n"
                                      + "".join(f"{s},{t},{p},0.5,0.1\n" for s, t, p in points))
    _json(folder / "train_report.json", {"preset": preset, "train_time_s": seconds})


@pytest.fixture()
def results(tmp_path: Path) -> Path:
    r = tmp_path / "results"
    _bench(r, "train_stage1", "a.b", 10.0, 12.0)  # a scene name with a dot; two rows (a repeated benchmark)
    _bench(r, "erase_frames", "a.b.method", 3.0)
    _bench(r, "train_stage2", "a.b.method", 5.0)
    _bench(r, "import_scene", "a", 1.0)
    _curve(r / "a.b" / "stage1", "fast", [(10, 1.0, 20.0), (20, 2.0, 22.5)], 2.0)
    _curve(r / "a.b" / "stage2" / "method", "fast", [(5, 0.5, 21.0)], 0.5)
    _curve(r / "a.b" / "presets" / "quality", "quality", [(30, 60.0, 25.0)], 60.0)
    _json(r / "a.b" / "stage1" / "render_metrics.json", {"summary": {"eval": {"psnr": 22.5, "ssim": 0.7}}})
    _json(r / "a.b" / "removal" / "metrics.json", {"methods": {
        "nerase (stage two)": {"psnr": 28.0, "masked_psnr": 26.0, "output": "stage2",
                               "images": str(r / "a.b" / "stage2" / "method" / "renders" / "rgb"),
                               "splits": {"eval": {"masked_psnr": 25.5}}},
        "nerase (erased frames)": {"psnr": 40.0, "masked_psnr": float("nan"), "output": "erased",
                                   "images": str(r / "a.b" / "erased" / "method" / "images"), "ok": True},
        "per-frame 2D inpainting (a)": {"psnr": 35.0, "masked_psnr": 24.0, "output": "erased",
                                        "images": str(r / "a.b" / "erased" / "per_frame" / "images")},
        "per-frame 2D inpainting (a), stage two": {"psnr": 27.0, "masked_psnr": 23.0, "output": "stage2",
                                                   "images": str(r / "a.b" / "stage2" / "per_frame" / "renders" / "rgb")}}})
    _json(r / "a.b" / "stage2" / "per_frame" / "train_report.json", {"preset": "fast", "train_time_s": 0.7})
    return r


def test_a_job_name_splits_at_the_longest_scene_name() -> None:
    assert split_job_name("a.b.method", ["a", "a.b"]) == ("a.b", "method")
    assert split_job_name("a.b", ["a", "a.b"]) == ("a.b", "")
    assert split_job_name("a.method", ["a", "a.b"]) == ("a", "method")
    assert split_job_name("other.x", ["a"]) == ("", "other.x")  # a scene no longer configured
    assert split_job_name("summary", ["a"]) == ("", "summary")  # the summary's own job


def test_benchmarks_one_row_per_job_its_last_run(results: Path) -> None:
    t = benchmark_table(results, ["a", "a.b"]).set_index(["rule", "variant"])
    assert len(t) == 4
    assert t.loc[("train_stage1", ""), "seconds"] == 12.0 and t.loc[("train_stage1", ""), "scene"] == "a.b"
    assert t.loc[("train_stage1", ""), "preset"] == "fast" and t.loc[("train_stage2", "method"), "preset"] == "fast"
    assert t.loc[("erase_frames", "method"), "max_rss_mb"] == 103.0 and t.loc[("import_scene", ""), "scene"] == "a"


def test_unsampled_memory_and_broken_benchmark_files(results: Path, tmp_path: Path) -> None:
    (results / "benchmarks" / "mesh").mkdir()
    (results / "benchmarks" / "mesh" / "a.tsv").write_text(HEADER + "2.0\t0:00:02\tNA\tNA\tNA\tNA\tNA\tNA\tNA\tNA\n")
    (results / "benchmarks" / "mesh" / "a.b.tsv").write_bytes(b"")  # a zero-byte file (a full disk)
    t = benchmark_table(results, ["a", "a.b"])
    assert len(t) == 5 and np.isnan(t.loc[t["rule"] == "mesh", "max_rss_mb"].item())
    from nerase.steps.summary import plot_time_memory

    plot_time_memory(t, tmp_path / "t.png")
    assert (tmp_path / "t.png").stat().st_size > 1000


def test_curves_and_metrics_are_tidy(results: Path) -> None:
    c = curve_table(results, ["a", "a.b"])
    assert sorted(set(c["run"])) == ["preset.quality", "stage1", "stage2.method"] and len(c) == 4
    assert c.loc[c["run"] == "preset.quality", "preset"].item() == "quality"
    m = metrics_table(results, ["a", "a.b"])
    row = m[(m["source"] == "removal") & (m["metric"] == "splits.eval.masked_psnr")]
    assert row["item"].item() == "nerase (stage two)" and row["value"].item() == 25.5
    # NaN and booleans are not measurements
    assert not m["value"].isna().any() and not ((m["source"] == "removal") & (m["metric"] == "ok")).any()
    assert m[(m["source"] == "render.stage1") & (m["item"] == "eval") & (m["metric"] == "psnr")]["value"].item() == 22.5


def test_a_removal_method_is_charged_its_own_stage_two(results: Path) -> None:
    t = removal_budget_table(results, ["a", "a.b"]).set_index("method")
    assert t.loc["nerase (stage two)", "budget_s"] == 2.5 and t.loc["nerase (stage two)", "stage2_s"] == 0.5
    assert t.loc["nerase (erased frames)", "budget_s"] == 2.0 and np.isnan(t.loc["nerase (erased frames)", "masked_psnr"])
    # per-frame 2D inpainting never reads the stage-one field: its frames cost no training, its stage two its own
    assert t.loc["per-frame 2D inpainting (a)", "budget_s"] == 0.0
    assert t.loc["per-frame 2D inpainting (a), stage two", "budget_s"] == 0.7


def test_summarize_writes_every_table_plot_and_the_provenance(results: Path, tmp_path: Path) -> None:
    out = {k: tmp_path / "summary" / name for k, name in (
        ("benchmarks", "benchmarks.csv"), ("curves", "curves.csv"), ("metrics", "metrics.csv"),
        ("removal", "removal.csv"), ("accuracy_plot", "a.png"), ("removal_plot", "r.png"), ("time_plot", "t.png"),
        ("provenance", "provenance.json"))}
    counts = summarize(results, ["a", "a.b"], out, {"seed": 3, "device": "auto"}, Path(__file__).parents[1])
    assert counts["jobs"] == 4 and counts["curve_points"] == 4
    assert len(pd.read_csv(out["benchmarks"])) == 4
    for k in ("accuracy_plot", "removal_plot", "time_plot"):
        assert out[k].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n", k
    prov = json.loads(out["provenance"].read_text())
    assert prov["seed"] == 3 and prov["packages"]["numpy"] == np.__version__ and prov["machine"]["cores"] >= 1
    assert prov["results"]["jobs"] == 4 and prov["results"]["job_seconds"] == 21.0


def test_an_empty_results_folder_still_summarizes(tmp_path: Path) -> None:
    out = {k: tmp_path / "s" / f"{k}.out" for k in ("benchmarks", "curves", "metrics", "removal", "accuracy_plot",
                                                   "removal_plot", "time_plot", "provenance")}
    counts = summarize(tmp_path / "nothing", [], out, {}, tmp_path)
    assert counts == {"jobs": 0, "curve_points": 0, "metrics": 0, "removal_rows": 0}
    assert all(p.is_file() for p in out.values())


def test_provenance_outside_a_git_tree_has_no_commit(tmp_path: Path) -> None:
    assert provenance({}, tmp_path)["git"]["commit"] is None


def test_a_benchmark_file_reads_as_its_last_row_of_numbers(tmp_path: Path) -> None:
    from nerase.io import read_benchmark

    _bench(tmp_path, "r", "x", 4.0, 7.5)
    row = read_benchmark(tmp_path / "benchmarks" / "r" / "x.tsv")
    assert row["s"] == 7.5 and row["max_rss"] == 107.5 and row["cpu_time"] == 3.75
    assert np.isnan(row["h:m:s"])  # not a number
    assert read_benchmark(tmp_path / "missing.tsv") is None
    (tmp_path / "head_only.tsv").write_text(HEADER)
    (tmp_path / "empty.tsv").write_text("")
    assert read_benchmark(tmp_path / "head_only.tsv") is None and read_benchmark(tmp_path / "empty.tsv") is None
