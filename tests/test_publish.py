"""Published results: the records the benchmark scripts write, the page built from them alone, and
the documentation's promises about them (every file a page quotes exists and parses, every link
resolves, results.md is what the records give, no page names a work item, the README stays short)."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from nerase.io import InputError
from nerase.publish import (
    best_cells,
    build_page,
    check_quoted,
    main,
    make_record,
    quoted_files,
    read_records,
    render_table,
    rounded,
    run_provenance,
    table,
    write_record,
)

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: parts of docs/results.md (build_page appends them): their links are checked there
PARTS = {DOCS / "results" / "tuning.md", DOCS / "results" / "older.md"}
PAGES = [ROOT / "README.md", *sorted(p for p in DOCS.rglob("*.md") if p not in PARTS)]


def demo_record(rid: str = "demo_removal", order: int = 10) -> dict:
    t = table("masked PSNR inside the truth's masks", ["scene", "method", "masked PSNR", "flicker"],
              [["demo", "nerase", 33.0, 0.003], ["", "(a)", 24.9, 0.016], ["", "(c)", 33.0, 0.004],
               ["multi", "nerase", 20.1, 0.01], ["", "(a)", 21.5, None]],
              best={"masked PSNR": "max", "flicker": "min"}, group="scene")
    return make_record(rid, "The demo's removal", "What was measured.", ["make demo"], [t], order=order,
                       inputs={"perfect": ["depth", "poses"], "estimated": ["masks"]}, base=ROOT,
                       code={"commit": "abc123", "tree_changed": False}, date="2026-12-24")


def test_best_is_marked_per_group_ties_included_and_never_a_missing_cell() -> None:
    t = demo_record()["tables"][0]
    # demo: 33.0 twice (a tie, both bold), flicker 0.003; multi: 21.5; its one flicker has nothing to beat
    assert best_cells(t) == {(0, 2), (2, 2), (0, 3), (4, 2)}
    lines = render_table(t)
    assert lines[2] == "| demo | nerase | **33.0** | **0.003** |" and lines[6] == "|  | (a) | **21.5** | - |"
    assert lines[3] == "|  | (a) | 24.9 | 0.016 |"


def test_a_record_is_written_read_back_and_rendered_with_its_provenance(tmp_path: Path) -> None:
    rec = demo_record()
    assert rec["machine"]["cores"] >= 1 and rec["commit"] == "abc123" and rec["date"] == "2026-12-24"
    write_record(tmp_path, rec)
    write_record(tmp_path, demo_record("first", order=1))
    assert [r["id"] for r in read_records(tmp_path)] == ["first", "demo_removal"]
    (tmp_path / "older.md").write_text("### An old table\n\nNo committed result file backs this table.\n")
    (tmp_path / "tuning.md").write_text("| default | tuned on |\n|---|---|\n| x | demo |\n")
    page = build_page(tmp_path)
    assert page.index('<a id="first">') < page.index('<a id="demo_removal">') < page.index('<a id="tuning">') \
        < page.index('<a id="older">')
    assert "| x | demo |" in page and "[where each default was tuned](#tuning)" in page
    assert "`make demo`" in page and "| perfect inputs | depth, poses |" in page and "`abc123`" in page
    assert "| estimated inputs | masks |" in page and "An old table" in page


def test_bad_records_are_refused_naming_the_file(tmp_path: Path) -> None:
    (tmp_path / "x.json").write_text(json.dumps({"id": "x", "title": "t"}))
    with pytest.raises(InputError, match=r"x.json: result record lacks summary"):
        read_records(tmp_path)
    rec = demo_record()
    (tmp_path / "x.json").write_text(json.dumps(rec))
    with pytest.raises(InputError, match="its id 'demo_removal' is not its file name"):
        read_records(tmp_path)
    rec["tables"][0]["rows"][0].append(1)
    with pytest.raises(InputError, match="every row needs 4 cells"):
        write_record(tmp_path, rec)
    with pytest.raises(ValueError, match="lower-case"):
        make_record("Bad Id", "t", "s", [], [])
    for key, value, message in (("id", "../x", "lower-case"), ("commands", "make demo", "list of strings"),
                                ("machine", "AMD", "machine must be an object"),
                                ("inputs", {"perfect": "depth"}, "lists of strings"),
                                ("figures", [{"caption": "c"}], "with a file")):
        bad = {**demo_record(), key: value}
        with pytest.raises(InputError, match=message):
            write_record(tmp_path, bad)


def test_a_missing_value_is_written_as_null_not_nan(tmp_path: Path) -> None:
    import numpy as np

    rec = demo_record()
    rec["tables"][0]["rows"][0][2] = float("nan")
    rec["tables"][0]["rows"][1][2] = np.float32(24.5)
    rec["notes"] = [str(tmp_path)]
    text = write_record(tmp_path, rec).read_text()
    assert "NaN" not in text
    back = json.loads(text)["tables"][0]["rows"]
    assert back[0][2] is None and back[1][2] == 24.5


def test_check_fails_until_the_page_is_rebuilt(tmp_path: Path) -> None:
    write_record(tmp_path, demo_record())
    out = tmp_path / "results.md"
    assert main(["--folder", str(tmp_path), "--out", str(out), "--check"]) == 1
    assert main(["--folder", str(tmp_path), "--out", str(out)]) == 0
    assert main(["--folder", str(tmp_path), "--out", str(out), "--check"]) == 0
    rec = demo_record()
    rec["tables"][0]["rows"][0][2] = 30.0
    write_record(tmp_path, rec)
    assert main(["--folder", str(tmp_path), "--out", str(out), "--check"]) == 1


def test_quoted_files_are_found_and_checked(tmp_path: Path) -> None:
    text = ("see docs/results/a.json and ![x](results/b.png), `results/c.csv`; not results/demo/removal/metrics.json "
            "nor stage1/results/d.json")
    assert quoted_files(text) == ["a.json", "b.png", "c.csv"]
    (tmp_path / "a.json").write_text("{")
    (tmp_path / "c.csv").write_text("a,b\n1\n")
    page = tmp_path / "page.md"
    page.write_text(text)
    problems = check_quoted([page], tmp_path)
    assert len(problems) == 3 and "a.json: does not parse" in problems[0] and "b.png: missing" in problems[1]
    assert "c.csv: not a CSV table" in problems[2]


# --- the committed documentation --------------------------------------------------------------------

def test_results_md_is_what_the_committed_records_give() -> None:
    assert (DOCS / "results.md").read_text() == build_page(DOCS / "results"), "run make results"


def test_every_result_file_the_docs_quote_exists_and_parses() -> None:
    assert check_quoted(PAGES, DOCS / "results") == []
    quoted = {name for page in PAGES for name in quoted_files(page.read_text())}
    assert len(read_records(DOCS / "results")) >= 4 and quoted  # the pages do quote them


LINK_RE = re.compile(r"\]\(([^)\s]+)\)")


def anchors(page: Path) -> set[str]:
    """The anchors of a markdown page: its explicit ``<a id>``s and its headings' GitHub slugs."""
    text = page.read_text()
    ids = set(re.findall(r'<a id="([^"]+)"></a>', text))
    for heading in re.findall(r"^#+ (.+)$", text, flags=re.M):
        slug = re.sub(r"[^\w\- ]", "", heading.strip().lower().replace("`", "")).replace(" ", "-")
        ids.add(slug)
    return ids


def test_every_link_and_picture_in_the_docs_resolves() -> None:
    bad = []
    for page in PAGES:
        for target in LINK_RE.findall(page.read_text()):
            if re.match(r"^[a-z]+:", target):
                continue
            path, _, fragment = target.partition("#")
            where = (page.parent / path) if path else page
            if not where.exists():
                bad.append(f"{page.relative_to(ROOT)}: {target}")
            elif fragment and where.suffix == ".md" and fragment not in anchors(where):
                bad.append(f"{page.relative_to(ROOT)}: {target}: no such anchor")
    assert bad == []


def test_no_page_names_a_work_item_or_an_uncommitted_output() -> None:
    for page in PAGES:
        text = page.read_text()
        assert not re.search(r"\b[Ii]ssues? ?\d+|docs/issue", text), page
        assert "benchmarks/out/" not in text, page  # ignored by git: nobody could read it


def test_the_readme_is_a_short_entry_point() -> None:
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 205
    text = "\n".join(lines)
    for must in ("make demo", "make test", "make app", "profiles/slurm", "docs/results.md"):
        assert must in text, must


def test_digits_format_a_columns_numbers_and_bad_ones_are_refused(tmp_path: Path) -> None:
    t = table("t", ["a", "b"], [[1.5, 2], [0.12345, None]], digits={"a": 2})
    assert render_table(t)[2:] == ["| 1.50 | 2 |", "| 0.12 | - |"]
    # the best is judged as shown: 30.004 and 30.001 both read 30.00, both bold
    t = table("t", ["a"], [[30.004], [30.001], [29.0]], best={"a": "max"}, digits={"a": 2})
    assert best_cells(t) == {(0, 0), (1, 0)}
    rec = demo_record()
    rec["tables"][0]["digits"] = {"masked PSNR": -1}
    with pytest.raises(InputError, match="count of decimals"):
        write_record(tmp_path, rec)


def test_a_run_s_provenance_is_its_summary_s_or_refused(tmp_path: Path) -> None:
    """run_provenance: the commit, date and machine a results folder's summary recorded; a folder
    without one is refused, unless it lies in the checkout that ran it (checkout=True)."""
    import os
    import subprocess

    results = tmp_path / "repo" / "results_x"
    (results / "summary").mkdir(parents=True)
    with pytest.raises(SystemExit, match="has no git or machine"):
        (results / "summary" / "provenance.json").write_text(json.dumps({"git": None}))
        run_provenance(results)
    (results / "summary" / "provenance.json").write_text(json.dumps(
        {"git": {"commit": "abc", "tree_changed": False}, "machine": {"cpu": "x", "cores": 2}, "python": "3.11"}))
    os.utime(results / "summary" / "provenance.json", (0, 86400 * 365 + 43200))  # noon: any time zone
    git_state, date, host = run_provenance(results)
    assert git_state["commit"] == "abc" and date == "1971-01-01" and host == {"cpu": "x", "cores": 2, "python": "3.11"}
    (results / "summary" / "provenance.json").unlink()
    with pytest.raises(SystemExit, match="missing"):
        run_provenance(results)
    with pytest.raises(SystemExit, match="not the checkout"):
        run_provenance(results, checkout=True)
    subprocess.run(["git", "init", "-q", str(tmp_path / "repo")], check=True)
    git_state, _, host = run_provenance(results, checkout=True)
    assert "commit" in git_state and host["cores"] >= 1
    assert rounded(1.23456, 2) == 1.23 and rounded(None, 2) is None
    assert rounded(float("nan"), 2) is None and rounded(float("inf"), 2) is None


def _record_rows(rid: str) -> tuple[list[str], list[list]]:
    rec = json.loads((ROOT / "docs" / "results" / f"{rid}.json").read_text())
    return rec["tables"][0]["columns"], rec["tables"][0]["rows"]


def test_the_mesh_level_record_backs_the_default() -> None:
    """docs/editing.md and tuning.md: on the scenes that did not choose it, the default level has the
    lowest mean Chamfer and the lowest worst ratio to each scene's best."""
    from nerase.edit.mesh import MeshConfig

    cols, rows = _record_rows("mesh_level")
    at = {c: i for i, c in enumerate(cols)}
    reported = [r for r in rows if r[at["role"]] == "reported"]
    scenes = sorted({r[at["scene"]] for r in reported})
    levels = sorted({r[at["level"]] for r in reported})
    chamfer = {(r[at["scene"]], r[at["level"]]): r[at["Chamfer mean (cm)"]] for r in reported}
    best = {s: min(v for (t, _), v in chamfer.items() if t == s and v is not None) for s in scenes}
    worst = {lv: max((chamfer[s, lv] or float("inf")) / best[s] for s in scenes) for lv in levels}
    mean = {lv: sum(chamfer[s, lv] or float("inf") for s in scenes) / len(scenes) for lv in levels}
    default = MeshConfig().opacity
    assert len(scenes) >= 3 and min(mean, key=mean.get) == default and min(worst, key=worst.get) == default, (mean, worst)


def test_the_pedestal_record_splits_the_figure_only() -> None:
    """tuning.md: on the scenes that did not set its thresholds the split fires on the figure on its
    plinth, lifting its IoU, and on no other object (no other mask changes)."""
    cols, rows = _record_rows("pedestal_split")
    at = {c: i for i, c in enumerate(cols)}
    split = [r for r in rows if r[at["split in the first frame"]] == "yes"]
    assert [(r[at["scene"]], r[at["object"]]) for r in split] == [("pedestal", "figure")], split
    assert split[0][at["median IoU, split as it is"]] > split[0][at["median IoU, split off"]] + 0.3
    others = [r for r in rows if r not in split]
    assert others and all(r[at["median IoU, split as it is"]] == r[at["median IoU, split off"]] for r in others)


def test_the_shadow_record_backs_the_shadows_step() -> None:
    """method.md#cast-shadows and #fill, tuning.md: the scenes without a cast shadow find none; the
    light fitted to the 360-degree sims' shadows is the simulator's within a degree; on
    ff_bench_phone_own (reported) the step lifts the method's stage two; on phone_shadow lifting the
    shadow (with the exposure match) takes the method's stage two from 4.4 dB behind per-frame
    painting (a) to within 0.2 dB of it, and every variant that fills the hole from the photos is
    scored higher where the shadow was."""
    rec = json.loads((DOCS / "results" / "sims_shadow.json").read_text())
    found, scores = rec["tables"]
    fc = {c: i for i, c in enumerate(found["columns"])}
    for r in found["rows"]:
        if r[fc["scene"]] in ("multi_box", "multi_all", "grazing", "tilted_far"):
            assert r[fc["found"]].startswith("no"), r
        elif r[fc["scene"]] in ("phone_shadow", "phone_box"):  # the whole shadow seen (360 degrees)
            assert r[fc["found"]] == "yes" and abs(r[fc["light elevation"]] - r[fc["true elevation"]]) <= 1.0, r
    assert sum(r[fc["found"]].startswith("no") for r in found["rows"]) >= 4
    sc = {c: i for i, c in enumerate(scores["columns"])}
    stage2 = {(r[sc["scene"]], r[sc["shadows"]], r[sc["method"]]): r for r in scores["rows"]
              if r[sc["scored on"]] == "held-out views"}

    def psnr(label, method, col="masked PSNR"):
        return stage2["phone_shadow", label, method][sc[col]]

    method, a = "nerase (stage two)", "per-frame 2D inpainting (a), stage two"
    assert psnr("kept", a) - psnr("kept", method) > 4.0
    assert abs(psnr("lifted, exposure matched", a) - psnr("lifted, exposure matched", method)) < 0.2
    for m in (method, a, "no plane estimation (c), stage two", "box on principal axes (d), stage two"):
        assert psnr("lifted, exposure matched", m, "shadow PSNR") > psnr("kept", m, "shadow PSNR") + 10, m
    box = {k[2]: v[sc["masked PSNR"]] for k, v in stage2.items() if k[:2] == ("phone_box", "lifted, exposure matched")}
    assert box[method] > box[a] + 1.0 and box[method] > stage2["phone_box", "kept", method][sc["masked PSNR"]] + 5, box
    ff = {k[1]: v[sc["masked PSNR"]] for k, v in stage2.items() if k[0] == "ff_bench_phone_own" and k[2] == method}
    assert ff["lifted, exposure matched"] > ff["kept, exposure matched"] + 0.2, ff


def test_the_aims_table_says_where_the_method_leads_each_baseline(tmp_path: Path) -> None:
    """benchmarks/fill_tables.py --aims: the method's stage two against each baseline's at the held-out
    views; ahead of (a)-(c) means ahead on masked PSNR and box SSIM both, and (d) may trail by the
    measured spread, no more (an unmeasured spread counts as none)."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("fill_tables", ROOT / "benchmarks" / "fill_tables.py")
    ft = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(ft)

    def s2(psnr, ssim):
        return {"output": "stage2", "splits": {"eval": {"masked_psnr": psnr, "box_ssim": ssim}}}

    (tmp_path / "sc" / "removal").mkdir(parents=True)
    (tmp_path / "sc" / "removal" / "metrics.json").write_text(json.dumps({"methods": {
        "nerase (stage two)": s2(25.0, 0.60),
        "per-frame 2D inpainting (a), stage two": s2(24.9, 0.61),  # behind in PSNR only: not ahead
        "skip render, no inpainting (b), stage two": s2(20.0, 0.50),
        "no plane estimation (c), stage two": s2(25.1, 0.59),
        "box on principal axes (d), stage two": s2(25.003, 0.6002),
    }}))
    cols = {c: i for i, c in enumerate(ft.AIMS_COLUMNS)}

    def met(spread):
        return {r[cols["baseline"]][:-len(", stage two")]: r[cols["met"]] for r in ft.aims_rows(tmp_path, ["sc"], spread)}

    assert met([]) == {"per-frame 2D inpainting (a)": "no", "skip render, no inpainting (b)": "yes",
                       "no plane estimation (c)": "no", "box on principal axes (d)": "no"}
    spread = [["sc", "reported", "nerase (stage two)", 2, "", 25.0, 0.004, "", 0.001]]
    assert met(spread)["box on principal axes (d)"] == "yes"  # 0.003 dB behind, spread 0.004
    spread[0][6] = 0.002
    assert met(spread)["box on principal axes (d)"] == "no"


def test_the_plane_record_backs_the_never_seen_area_s_statements() -> None:
    """method.md's reprojection (the support kept under the object: phone_shadow's dark patch) and
    its plane painting (a checker continued under the object), tuning.md's nsa_paint row: the
    record's erased frames and stage two say so."""
    rec = json.loads((DOCS / "results" / "sims_plane.json").read_text())
    rows = rec["tables"][0]
    c = {k: i for i, k in enumerate(rows["columns"])}
    score = {(r[c["scene"]], r[c["fill"]], r[c["method"]]): r[c["masked PSNR"]] for r in rows["rows"]}
    erased, stage2 = "nerase (erased frames)", "nerase (stage two)"
    before, frame, plane = "in a frame, before the support kept", "in a frame", "on the plane"
    assert score["phone_shadow", frame, erased] > score["phone_shadow", before, erased] + 2.0
    assert score["phone_shadow", frame, erased] > score["phone_shadow", frame, "per-frame 2D inpainting (a)"]
    for s in ("multi_box", "multi_all"):  # checker floors
        assert score[s, plane, erased] > score[s, frame, erased] + 1.5, s
        assert score[s, plane, stage2] > score[s, frame, stage2] + 0.5, s
    scenes = ("multi_box", "multi_all", "grazing", "tilted_far", "phone_box", "phone_shadow")
    ahead = [s for s in scenes if score[s, plane, stage2] > score[s, frame, stage2]]
    assert len(ahead) >= 4 and score["tilted_far", plane, stage2] < score["tilted_far", frame, stage2], ahead
    spread = {r[0]: r[6] for r in rec["tables"][1]["rows"]}
    assert set(spread) == {"phone_shadow", "multi_box", "tilted_far"} and max(spread.values()) < 0.1, spread


def test_the_demo_fill_record_backs_its_statements() -> None:
    """The demo's fill record: the method's erased frames with the default fill ahead of (c) and
    (d) (the issue's complaint no longer holds), the plane and the patch painter behind the
    default in stage two and in the erased frames, the patch painter's texture nearer the truth's
    (the record's notes and tuning.md's rows say so)."""
    rec = json.loads((DOCS / "results" / "demo_fill.json").read_text())
    rows = rec["tables"][0]
    c = {k: i for i, k in enumerate(rows["columns"])}
    row = {(r[c["fill"]], r[c["method"]]): r for r in rows["rows"]}
    erased, stage2 = "nerase (erased frames)", "nerase (stage two)"
    telea, plane, patch = "Telea, in a frame", "Telea, on the plane", "patch, carried, on the plane"

    def psnr(fill, method):
        return row[fill, method][c["masked PSNR"]]

    for other in ("no plane estimation (c)", "box on principal axes (d)", "per-frame 2D inpainting (a)"):
        assert psnr(telea, erased) > psnr(telea, other) + 0.5, other
    for fill in (plane, patch):
        assert psnr(fill, stage2) < psnr(telea, stage2) and psnr(fill, erased) < psnr(telea, erased), fill
    assert row[patch, erased][c["texture distance"]] < row[telea, erased][c["texture distance"]]
    assert row[patch, erased][c["box SSIM"]] < row[telea, erased][c["box SSIM"]]


def test_the_forward_facing_plane_record_backs_its_statements() -> None:
    """method.md's and tuning.md's forward-facing numbers for nsa_paint: the plane a little ahead
    of the frame in stage two on both sims, the erased frames level; the aims table's rows."""
    rec = json.loads((DOCS / "results" / "ff_plane.json").read_text())
    rows = rec["tables"][0]
    c = {k: i for i, k in enumerate(rows["columns"])}
    score = {(r[c["scene"]], r[c["fill"]], r[c["method"]]): r[c["masked PSNR"]] for r in rows["rows"]}
    erased, stage2 = "nerase (erased frames)", "nerase (stage two)"
    for s in ("ff_bench_b_own", "ff_bench_phone_own"):
        lead = score[s, "on the plane", stage2] - score[s, "in a frame", stage2]
        assert 0 < lead < 0.1, (s, lead)
        assert abs(score[s, "on the plane", erased] - score[s, "in a frame", erased]) < 0.05, s
    aims = rec["tables"][1]
    met = {(r[0], r[2][:20]): r[-1] for r in aims["rows"]}
    assert all(v == "yes" for (s, _), v in met.items() if s == "ff_bench_phone_own"), met
    assert met["ff_bench_b_own", "no plane estimation "] == "no", met


def scene_run_rows(rid: str) -> tuple[dict, dict, dict]:
    """A field record, its first table's column indices and its rows by (scene, run) (a blank
    scene cell continues the row above's)."""
    rec = json.loads((DOCS / "results" / f"{rid}.json").read_text())
    t = rec["tables"][0]
    c = {k: i for i, k in enumerate(t["columns"])}
    scene, rows = "", {}
    for r in t["rows"]:
        scene = r[c["scene"]] or scene
        rows[scene, r[c["run"]]] = r
    return rec, c, rows


def test_the_forward_facing_field_record_backs_its_statements() -> None:
    """depth.md's and field.md's forward-facing numbers: the estimate lifts the object-free sims'
    second-sweep views by 1.0-1.4 dB at 5 minutes (1.5-2.1 colour fitted, 1.0-2.4 at 1 minute) and
    costs the statue 0.9 dB (0.6 fitted, 0.56 at a tenth of the weight), which is why
    depth_supervision auto keeps it out there too; appearance codes gain 0.2 dB fitted."""
    rec, c, rows = scene_run_rows("ff_field")
    off, on, light, codes = "no depth", "estimated depth", "estimated depth, weight 0.01", "appearance codes"
    fit = c["colour fitted PSNR"]
    for s, lo, hi, flo, fhi in (("ff_free_b", 1.3, 1.5, 1.5, 1.6), ("ff_free_phone", 0.9, 1.1, 2.0, 2.1)):
        assert lo < rows[s, on][c["5 min"]] - rows[s, off][c["5 min"]] < hi, s
        assert flo < rows[s, on][fit] - rows[s, off][fit] < fhi, s
        assert 0.9 < rows[s, on][c["1 min"]] - rows[s, off][c["1 min"]] < 2.5, s
        assert rows[s, on][c["gap (dB)"]] < rows[s, off][c["gap (dB)"]], s
    assert 0.8 < rows["statue", off][c["5 min"]] - rows["statue", on][c["5 min"]] < 1.0
    assert 0.5 < rows["statue", off][fit] - rows["statue", on][fit] < 0.6
    assert 0.5 < rows["statue", off][c["5 min"]] - rows["statue", light][c["5 min"]] < 0.6
    # appearance codes, scored fairly to them: +0.2 on ff_free_b and the statue; ff_free_phone
    # trained with codes in every run (its spec drifts in exposure), so its two rows are one config
    for s in ("ff_free_b", "statue"):
        assert 0.15 < rows[s, codes][fit] - rows[s, off][fit] < 0.3, s
    assert abs(rows["ff_free_phone", codes][fit] - rows["ff_free_phone", off][fit]) < 0.05
    assert "repeats its no-depth row" in " ".join(rec["notes"])
    assert (DOCS / "results" / "ff_field_ff_free_phone.jpg").is_file()


def test_the_demo_budget_record_backs_field_md() -> None:
    """field.md: the demo's stage one under the old cap made 2898 steps in 240 s and 2824 in 300 s,
    just short of the cap (3000), about 260 in the first minute and ten times as many by the fourth."""
    rec = json.loads((DOCS / "results" / "demo_budget.json").read_text())
    t = rec["tables"][0]
    c = {k: i for i, k in enumerate(t["columns"])}
    steps = [r[c["steps"]] for r in t["rows"]]
    assert steps == [2898, 2824] and all(2800 <= s < 3000 for s in steps)
    assert "2898 steps in 240 s and 2824 in 300 s" in (DOCS / "field.md").read_text()
    assert "270 and 259 in the first minute" in " ".join(rec["notes"])


def test_the_rig_field_record_backs_field_md() -> None:
    """field.md's colour camera offset: on the simulated rig the learned offset lifts the training
    views 1.3 dB (to within 0.1 dB of the same room with exact poses) and the held-out views 2.8,
    and brings the photos' surface points from 3.4 px to under half a pixel; on exact poses and on
    LabelFusion it changes the held-out views by 0.03 and 0.12 dB."""
    rec, c, rows = scene_run_rows("rig_field")
    off, on = "offset off", "offset learned"
    tr, ho, px = c["training views PSNR"], c["held-out PSNR"], c["pixels off"]
    assert 1.2 < rows["room_rig", on][tr] - rows["room_rig", off][tr] < 1.4
    assert 2.7 < rows["room_rig", on][ho] - rows["room_rig", off][ho] < 2.9
    assert abs(rows["room_rig", on][tr] - rows["room", off][tr]) < 0.1  # the aim: within 2 dB
    assert rows["room_rig", off][px] > 3.4 and rows["room_rig", on][px] < 0.45
    assert 0.0 < rows["room", on][ho] - rows["room", off][ho] < 0.05
    assert 0.1 < rows["labelfusion", on][ho] - rows["labelfusion", off][ho] < 0.15
    both = "offset and per-frame corrections"  # fit the photos, not the held-out views
    assert rows["labelfusion", both][tr] - rows["labelfusion", on][tr] > 1.5
    assert rows["labelfusion", both][ho] < rows["labelfusion", on][ho]
    assert rows["room_rig", both][ho] < rows["room_rig", on][ho]
    text = (DOCS / "field.md").read_text()
    for quoted in ("31.63", "30.32", "31.32", "28.54", "3.43 px", "0.44 px", "18.39 against 18.28", "24.93 dB against 23.19"):
        assert quoted in text, quoted
    assert (DOCS / "results" / "rig_field_room_rig.jpg").is_file()
