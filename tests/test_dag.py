"""Which jobs an option change reruns: a rule's params hold only the options it uses.

A tiny simulated scene is really imported and its stage-one field really trained (a few steps),
then dry runs with one option changed each must plan no new import and no new stage one unless
the option belongs to them (Snakemake reruns a job whose params changed). A copy of that workdir
whose four erase variants have run too shows that a ``removal.inpaint`` option reruns exactly the
variants that read it (``EraseVariant.options``).
"""

from __future__ import annotations

import copy
import re
import shutil
from pathlib import Path

import pytest
import yaml
from tiny_scene import GREY, RED, box, floor, orbit, tiny_spec
from workflow_runner import snakemake

from nerase.steps.variants import VARIANTS

pytestmark = pytest.mark.integration

TINY_FIELD = {"preset": "fast", "max_time_s": 20, "max_steps": 5, "resolution_schedule": [[0, 8]], "batch_rays": 256,
              "eval_max_views": 1}
SPEC = tiny_spec("tinydag", frames=6, size=(48, 36), path=orbit(height_jitter=None, jitter=None, arc_deg=90),
                 support=floor(color=list(GREY)), objects=[box(yaw_deg=None, texture=None, color=list(RED))],
                 validate=False)  # raw, as a spec file holds it: the workflow validates it


def planned(proc) -> dict[str, int]:
    """Job counts per rule from a dry run's job stats table (empty: nothing to be done)."""
    lines = (proc.stdout + proc.stderr).splitlines()
    counts: dict[str, int] = {}
    if "Job stats:" not in lines:
        assert any("Nothing to be done" in ln for ln in lines), proc.stdout + proc.stderr
        return counts
    for ln in lines[lines.index("Job stats:") + 3 :]:
        words = ln.split()
        if len(words) != 2 or words[0] == "total":
            break
        counts[words[0]] = int(words[1])
    return counts


def planned_jobs(proc) -> set[tuple[str, str]]:
    """``(rule, wildcards)`` of every job a (not quiet) dry run plans."""
    jobs, rule = set(), None
    for ln in (proc.stdout + proc.stderr).splitlines():
        if m := re.fullmatch(r"(?:local)?rule (\w+):", ln.strip()):
            rule = m.group(1)
            jobs.add((rule, ""))
        elif rule and ln.strip().startswith("wildcards: "):
            jobs.discard((rule, ""))
            jobs.add((rule, ln.strip().removeprefix("wildcards: ")))
        elif not ln.strip():
            rule = None
    return jobs


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> tuple[Path, dict]:
    """A workdir whose tiny scene is simulated, imported and trained (stage one), and its config."""
    work = tmp_path_factory.mktemp("dag")
    (work / "tiny.yaml").write_text(yaml.safe_dump(SPEC))
    cfg = {
        "scenes": {"demo": {"enabled": False}, "tiny": {"simulate": str(work / "tiny.yaml"), "masks": {"dilation_px": 1}}},
        "field": TINY_FIELD,
        "removal": {"inpaint": {"radius": 3}, "stage2": {"max_steps": 5}},
    }
    snakemake(work, cfg, "results/tiny/stage1/field.pt")
    return work, cfg


@pytest.fixture(scope="module")
def erased(trained, tmp_path_factory) -> tuple[Path, dict]:
    """A copy of the ``trained`` workdir (mtimes and Snakemake's records kept) whose masks,
    geometry and every erase variant have run too, and its config."""
    src, cfg = trained
    work = tmp_path_factory.mktemp("dag_erased")
    shutil.copytree(src, work, symlinks=True, dirs_exist_ok=True)
    snakemake(work, cfg, *[f"results/tiny/erased/{v}" for v in VARIANTS])
    return work, cfg


def changed(cfg: dict, where: tuple[str, ...], value) -> dict:
    out = copy.deepcopy(cfg)
    node = out
    for key in where[:-1]:
        node = node.setdefault(key, {})
    node[where[-1]] = value
    return out


def test_unchanged_config_plans_no_import_and_no_stage_one(trained) -> None:
    work, cfg = trained
    jobs = planned(snakemake(work, cfg, "-n", "--quiet", "rules"))
    assert "object_masks" in jobs and "removal_metrics" in jobs  # the removal chain is still to run
    assert "import_scene" not in jobs and "train_stage1" not in jobs and "simulate" not in jobs, jobs


@pytest.mark.parametrize(
    "where, value",
    [
        (("scenes", "tiny", "geometry"), {"plane": "none"}),
        (("scenes", "tiny", "geometry"), {"tau": 0.8}),
        (("scenes", "tiny", "masks", "dilation_px"), 2),
        (("scenes", "tiny", "removal_truth"), "none"),
        (("removal", "inpaint", "radius"), 4),
        (("removal", "stage2", "max_steps"), 6),
    ],
    ids=["geometry.plane", "geometry.tau", "masks.dilation_px", "removal_truth", "inpaint.radius", "stage2.max_steps"],
)
def test_removal_options_rerun_no_import_and_no_stage_one(trained, where, value) -> None:
    work, cfg = trained
    jobs = planned(snakemake(work, changed(cfg, where, value), "-n", "--quiet", "rules"))
    assert "import_scene" not in jobs and "train_stage1" not in jobs, jobs


def test_field_option_reruns_stage_one_but_not_the_import(trained) -> None:
    work, cfg = trained
    jobs = planned(snakemake(work, changed(cfg, ("field", "max_steps"), 6), "-n", "--quiet", "rules"))
    assert jobs.get("train_stage1") == 1 and "import_scene" not in jobs, jobs


def test_downscale_reruns_the_import_and_everything_after_it(trained) -> None:
    work, cfg = trained
    jobs = planned(snakemake(work, changed(cfg, ("scenes", "tiny", "downscale"), 2), "-n", "--quiet", "rules"))
    assert jobs.get("import_scene") == 1 and jobs.get("train_stage1") == 1 and jobs.get("render_stage1") == 1, jobs
    assert "simulate" not in jobs, jobs


def erase_jobs(jobs: set[tuple[str, str]]) -> set[str]:
    return {wc.removeprefix("scene=tiny, variant=") for rule, wc in jobs if rule == "erase_frames"}


@pytest.mark.parametrize(
    "where, value, rerun",
    [
        (("removal", "inpaint", "radius"), 4, {"method", "per_frame", "unrectified", "pca_box"}),
        (("removal", "inpaint", "method"), "ns", {"method", "per_frame", "unrectified", "pca_box"}),
        (("removal", "inpaint", "box_margin"), 0.1, {"method", "skip", "unrectified", "pca_box"}),
        (("removal", "inpaint", "rest"), "field", {"method", "unrectified", "pca_box"}),
        (("removal", "inpaint", "depth_weight"), 3.0, {"method", "unrectified", "pca_box"}),
    ],
    ids=["inpaint.radius", "inpaint.method", "inpaint.box_margin", "inpaint.rest", "inpaint.depth_weight"],
)
def test_an_inpaint_option_reruns_only_the_erase_variants_that_read_it(erased, where, value, rerun) -> None:
    """The skip render paints nothing (a painting option leaves it, and so the method's input,
    alone); baseline (a) renders no field (the box margin leaves it alone); ``rest`` (what no photo
    saw: painted per frame, carried by depth, the field's) is read by the variants that reproject
    (baseline (e), which paints it per frame whatever the option says, is not in the default
    baselines). Nothing else is
    planned that was not planned before: stage two, the removal table and the novel paths have not
    run in this workdir, so they are planned either way."""
    work, cfg = erased
    before = planned_jobs(snakemake(work, cfg, "-n"))
    assert before and not erase_jobs(before), before  # the erase variants are done, the rest is to run
    after = planned_jobs(snakemake(work, changed(cfg, where, value), "-n"))
    assert erase_jobs(after) == rerun, after
    assert after - before == {("erase_frames", f"scene=tiny, variant={v}") for v in rerun} and before <= after
