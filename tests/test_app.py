"""The app: its prompt writing, progress reading and path gate as units; its HTTP routes
against a real server on 127.0.0.1; and, where Debian's Chromium and ChromeDriver are installed,
the whole flow in a headless browser (choose the demo, import, click the box, check the mask, run
the removal, see the after-render and the metrics)."""

from __future__ import annotations

import json
import os
import shutil
import time
import urllib.error
import urllib.request
from pathlib import Path

import pytest
import yaml
from browser import assert_video_plays, browser, require_browser
from tiny_scene import red_box_spec, simulate_and_import

from nerase.app.runner import Runner
from nerase.app.server import serve
from nerase.app.state import Workspace, progress, scene_info, targets, write_prompt
from nerase.io import InputError

ROOT = Path(__file__).resolve().parents[1]


def workspace(tmp_path: Path, scenes: dict, **more) -> Workspace:
    cfg = {"results": str(tmp_path / "results"), "scenes": {"demo": {"enabled": False}, **scenes}, **more}
    (tmp_path / "extra.yaml").write_text(yaml.safe_dump(cfg))
    return Workspace(ROOT, [tmp_path / "extra.yaml"])


@pytest.fixture()
def imported(tmp_path: Path) -> Workspace:
    """A workspace whose scene ``tiny`` (a user capture folder) is imported into its results."""
    simulate_and_import(tmp_path / "cap", red_box_spec(frames=4, size=(64, 48)), "tiny")
    ws = workspace(tmp_path, {"tiny": {"path": str(tmp_path / "cap" / "capture")}})
    shutil.copytree(tmp_path / "cap" / "scene", ws.results / "tiny" / "scene")
    return ws


def test_the_prompt_goes_to_the_apps_own_config_and_replaces_the_configs(imported: Workspace) -> None:
    repo_config = (ROOT / "config" / "config.yaml").read_bytes()
    p = write_prompt(imported, "tiny", "frame-000001", points=[[30.4, 20.6]], negative=[[2, 3]])
    assert p == {"frame": "frame-000001", "object": "object", "points": [[30, 21]], "negative": [[2, 3]]}
    # the object keeps the name the scene's prompt gave it (a simulated scene's truth is looked up by it)
    assert write_prompt(imported, "tiny", "frame-000001", points=[[30, 21]], obj="box")["object"] == "box"
    assert write_prompt(imported, "tiny", "frame-000001", points=[[30, 21]])["object"] == "box"
    p = write_prompt(imported, "tiny", "frame-000001", points=[[30.4, 20.6]], negative=[[2, 3]], obj="object")
    assert imported.user == imported.results / "app" / "config.yaml" and imported.user.is_file()
    assert (ROOT / "config" / "config.yaml").read_bytes() == repo_config  # never the repository's config
    # the pipeline's discovery reads it (a one-item list: it replaces the config's prompt whole)
    assert imported.scene("tiny").prompt == [p]
    assert imported.config_files[-1] == imported.user
    write_prompt(imported, "tiny", "frame-000002", box=[5, 5, 40, 30])
    assert imported.scene("tiny").prompt == [{"frame": "frame-000002", "object": "object", "box": [5, 5, 40, 30]}]


@pytest.mark.parametrize("kwargs, message", [
    ({"frame": "frame-000001", "points": [[64, 10]]}, r"outside the image of frame frame-000001"),
    ({"frame": "frame-000009", "points": [[5, 5]]}, r"frame-000009"),
    ({"frame": "frame-000001", "negative": [[5, 5]]}, r"click the object at least once"),
])
def test_a_bad_prompt_is_refused_and_nothing_written(imported: Workspace, kwargs, message) -> None:
    with pytest.raises(InputError, match=message):
        write_prompt(imported, "tiny", **kwargs)
    assert not imported.user.exists()


def test_a_scene_must_be_imported_and_configured(tmp_path: Path) -> None:
    (tmp_path / "tiny.yaml").write_text(yaml.safe_dump(red_box_spec("tiny", frames=4, size=(64, 48))))
    ws = workspace(tmp_path, {"tiny": {"simulate": str(tmp_path / "tiny.yaml")}})
    with pytest.raises(InputError, match="import it first"):
        write_prompt(ws, "tiny", "frame-000000", points=[[1, 1]])
    with pytest.raises(InputError, match="no scene 'other'"):
        targets(ws, "other", "masks")
    with pytest.raises(InputError, match="stage must be one of"):
        targets(ws, "tiny", "rm -rf /")


def test_targets_are_the_scenes_pipeline_outputs(imported: Workspace) -> None:
    res = str(imported.results.relative_to(ROOT)) if imported.results.is_relative_to(ROOT) else str(imported.results)
    assert targets(imported, "tiny", "import") == [f"{res}/tiny/scene"]
    assert targets(imported, "tiny", "masks") == [f"{res}/tiny/masks_report.json"]
    # the default job's list for the scene (nerase.discovery.chain_targets): no prompt, no removal
    assert targets(imported, "tiny", "chain") == [f"{res}/tiny/{t}" for t in (
        "scene", "stage1/render_metrics.json", "accumulation/stage1.json", "render_sheet.png")]
    write_prompt(imported, "tiny", "frame-000000", points=[[30, 20]])  # with a prompt, the scene removes its object
    chain = targets(imported, "tiny", "chain")
    assert f"{res}/tiny/path/without_object.json" in chain and f"{res}/tiny/render_sheet.png" in chain
    assert not any("removal/metrics" in t for t in chain)  # a user capture has no truth to score against
    cmd = Runner(imported).command("tiny", "masks")
    assert cmd[1:4] == ["-m", "snakemake", f"{res}/tiny/masks_report.json"]
    # the repository's config first, then the extra ones, the app's own last (it holds the prompts)
    assert cmd[cmd.index("--configfile") + 1:] == [str(p) for p in imported.config_files]
    assert imported.config_files[0] == ROOT / "config" / "config.yaml" and imported.config_files[-1] == imported.user


def test_served_files_stay_inside_the_results_and_dataset_folders(imported: Workspace, tmp_path: Path) -> None:
    image = scene_info(imported, "tiny")["frames"][0]["image"]
    assert imported.safe_path(image).is_file()
    assert imported.safe_path(tmp_path / "cap" / "capture" / "frame-000000.color.png").is_file()  # the capture
    (tmp_path / "secret.txt").write_text("x")
    (imported.results / "link.txt").symlink_to(tmp_path / "secret.txt")
    for bad in ("/etc/passwd", str(imported.results / ".." / "secret.txt"), str(imported.results / "link.txt"),
                "README.md", "config/config.yaml"):
        with pytest.raises(InputError, match="outside the results and dataset folders"):
            imported.safe_path(bad)
    with pytest.raises(InputError, match="no such file"):
        imported.safe_path(imported.results / "tiny" / "nothing.png")


SNAKEMAKE_LOG = """Building DAG of jobs...
Job stats:
[Tue Dec 22 11:31:29 2026]
localrule train_stage1:
    input: results/x/scene
    output: results/x/stage1/field.pt
    log: results/logs/train_stage1/x.log
    jobid: 3
[Tue Dec 22 11:31:30 2026]
localrule object_masks:
    input: results/x/scene
    log: results/logs/object_masks/x.log
    jobid: 4
    benchmark: results/benchmarks/object_masks/x.tsv
Finished jobid: 4 (Rule: object_masks)
1 of 5 steps (20%) done
"""


def test_progress_from_the_run_log_and_the_rule_logs(tmp_path: Path) -> None:
    run = tmp_path / "run.log"
    run.write_text(SNAKEMAKE_LOG)
    (tmp_path / "results" / "logs" / "train_stage1").mkdir(parents=True)
    (tmp_path / "results" / "logs" / "train_stage1" / "x.log").write_text(
        "INFO start\ntrain:  10%|#         | 30/300 [00:01<00:09]\rtrain:  45%|####5     | 135/300 [00:05<00:06]")
    p = progress(run, tmp_path)
    assert (p["done"], p["total"], p["percent"]) == (1, 5, 20)
    assert p["running"] == [{"rule": "train_stage1", "log": "results/logs/train_stage1/x.log",
                             "bar": {"name": "train", "percent": 45}}]
    assert p["failed"] is None and p["finished"] == [{"rule": "object_masks", "log": "results/logs/object_masks/x.log",
                                                      "seconds": None}]
    (tmp_path / "results" / "benchmarks" / "object_masks").mkdir(parents=True)
    (tmp_path / "results" / "benchmarks" / "object_masks" / "x.tsv").write_text("s\th:m:s\tmax_rss\n5.25\t0:00:05\t100\n")
    assert progress(run, tmp_path)["finished"][0]["seconds"] == 5.25
    failed = SNAKEMAKE_LOG + ("Error in rule train_stage1:\n    message: None\n    jobid: 3\n"
                              "    log: results/logs/train_stage1/x.log (check log file(s) for error details)\n")
    (tmp_path / "results" / "logs" / "train_stage1" / "x.log").write_text("ERROR nerase: bad input: frame-000003.png")
    run.write_text(failed)
    p = progress(run, tmp_path)
    assert p["failed"]["rule"] == "train_stage1" and "bad input: frame-000003.png" in p["failed"]["tail"]
    assert progress(tmp_path / "none.log", tmp_path)["total"] == 0


def _get(url: str, headers: dict | None = None, data: bytes | None = None):
    req = urllib.request.Request(url, data=data, headers=headers or {}, method="POST" if data is not None else "GET")
    try:
        with urllib.request.urlopen(req, timeout=10) as r:
            return r.status, r.read()
    except urllib.error.HTTPError as e:
        return e.code, e.read()


JSON = {"Content-Type": "application/json"}


def test_the_server_listens_on_localhost_and_guards_its_routes(imported: Workspace) -> None:
    httpd, _ = serve(imported, port=0)
    try:
        host, port = httpd.server_address[:2]
        assert host == "127.0.0.1"
        base = f"http://127.0.0.1:{port}"
        status, body = _get(base + "/api/scenes")
        assert status == 200 and [s["name"] for s in json.loads(body)] == ["tiny"]
        status, body = _get(base + "/api/scene?name=tiny")
        info = json.loads(body)
        assert status == 200 and info["imported"] and len(info["frames"]) == 4
        status, body = _get(base + "/file?path=" + urllib.request.quote(info["frames"][0]["image"]))
        assert status == 200 and body[:4] == b"\x89PNG"
        assert _get(base + "/file?path=/etc/passwd")[0] == 403
        assert _get(base + "/api/scene?name=../../etc")[0] == 400
        assert _get(base + "/nothing")[0] == 404
        prompt = json.dumps({"scene": "tiny", "frame": "frame-000000", "points": [[20, 20]]}).encode()
        status, body = _get(base + "/api/prompt", JSON, prompt)
        assert status == 200 and json.loads(body)["prompt"]["points"] == [[20, 20]]
        status, body = _get(base + "/api/run", JSON, json.dumps({"scene": "tiny", "stage": "; rm"}).encode())
        assert status == 400 and b"stage must be one of" in body
        # another site's page: a plain-text POST (no preflight), a foreign Origin, a rebound host name
        assert _get(base + "/api/prompt", {"Content-Type": "text/plain"}, prompt)[0] == 400
        assert _get(base + "/api/prompt", {**JSON, "Origin": "http://evil.example"}, prompt)[0] == 403
        assert _get(base + "/api/scenes", {"Host": f"evil.example:{port}"})[0] == 403
        assert _get(base + "/api/scenes", {"Host": f"localhost:{port}"})[0] == 200
        # bad input never drops the connection: a NUL byte, a range past the end, a suffix range
        assert _get(base + "/file?path=a%00b")[0] == 400
        image = urllib.request.quote(info["frames"][0]["image"])
        size = len(_get(base + "/file?path=" + image)[1])
        assert _get(base + "/file?path=" + image, {"Range": f"bytes={size}-"})[0] == 416
        status, part = _get(base + "/file?path=" + image, {"Range": "bytes=-10"})
        assert status == 206 and len(part) == 10
    finally:
        httpd.shutdown()


# ---- the whole flow in a real headless Chromium -------------------------------------------------

def _wait_js(driver, script: str, timeout: float = 60.0):
    """The first truthy value ``script`` returns, polled (the page answers after a server round trip)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        value = driver.execute_script(script)
        if value:
            return value
        time.sleep(0.5)
    raise AssertionError(f"timed out waiting for: {script}")


def _wait_run(driver, timeout: float, number: int) -> str:
    """Wait for run ``number``'s state on the page to be done or failed (read in one script: the
    progress panel is redrawn every second)."""
    deadline = time.time() + timeout
    script = ("var e = document.getElementById('run-state');"
              "return e ? [e.dataset.state, e.dataset.number] : null;")
    while time.time() < deadline:
        got = driver.execute_script(script)
        if got and got[1] == str(number) and got[0] in ("done", "failed"):
            time.sleep(2.0)  # the page reloads the scene after the run
            return got[0]
        time.sleep(1.0)
    raise AssertionError("the run did not finish in time: " + driver.execute_script(
        "return document.getElementById('progress').innerText"))


@pytest.mark.integration
def test_the_whole_flow_in_a_headless_browser(tmp_path: Path) -> None:
    require_browser()
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    spec = yaml.safe_load((ROOT / "config" / "sim" / "demo.yaml").read_text())
    spec["frames"] //= 2
    spec["image"].update(width=128, height=96)
    (tmp_path / "demo_half.yaml").write_text(yaml.safe_dump(spec))
    cfg = {"results": str(tmp_path / "results"),
           "field": {"preset": "fast", "max_time_s": 100000, "max_steps": 150, "resolution_schedule": [[0, 32]],
                     "batch_rays": 2048},
           "removal": {"path": {"frames": 4}, "stage2": {"max_steps": 100, "max_time_s": 100000}, "baselines": []},
           "scenes": {"demo": {"simulate": str(tmp_path / "demo_half.yaml"), "mesh": False, "isolate": False,
                               "edits": []}}}
    (tmp_path / "short.yaml").write_text(yaml.safe_dump(cfg))
    ws = Workspace(ROOT, [tmp_path / "short.yaml"])
    shots = Path(os.environ.get("NERASE_SCREENSHOTS") or tmp_path / "shots")
    shots.mkdir(parents=True, exist_ok=True)
    httpd, runner = serve(ws, port=0)
    driver = browser()
    try:
        driver.get(f"http://127.0.0.1:{httpd.server_address[1]}/")
        time.sleep(1.0)
        Select(driver.find_element(By.ID, "scene")).select_by_value("demo")
        driver.find_element(By.ID, "import").click()
        assert _wait_run(driver, 300, 1) == "done"
        driver.save_screenshot(str(shots / "1_imported.png"))
        img = driver.find_element(By.ID, "frame-image")
        assert driver.execute_script("return arguments[0].naturalWidth", img) == 128
        w, h = img.size["width"], img.size["height"]

        def at(u, v):  # offsets from the image's centre of pixel (u, v) of 128x96, shown 4x
            return int(u * w / 128 - w / 2), int(v * h / 96 - h / 2)

        # a box prompt: dragged from (40, 30) to (90, 70), saved, read back
        driver.find_element(By.ID, "box-mode").click()
        ActionChains(driver).move_to_element_with_offset(img, *at(40, 30)).click_and_hold().move_to_element_with_offset(
            img, *at(90, 70)).release().perform()
        driver.find_element(By.ID, "save-prompt").click()
        _wait_js(driver, "return /saved|error/.test(document.getElementById('prompt-msg').innerText) || null;")
        saved = yaml.safe_load(ws.user.read_text())["scenes"]["demo"]["prompt"][0]
        assert "points" not in saved and all(abs(a - b) <= 2 for a, b in zip(saved["box"], [40, 30, 90, 70], strict=True)), saved
        driver.find_element(By.ID, "box-mode").click()
        driver.find_element(By.ID, "clear").click()
        # the click prompt the run uses: the box in frame 0 at pixel (64, 47)
        ActionChains(driver).move_to_element_with_offset(img, *at(64, 47)).click().perform()
        driver.find_element(By.ID, "save-prompt").click()
        msg = _wait_js(driver, "var t = document.getElementById('prompt-msg').innerText;"
                               "return /saved|error|outside|first/.test(t) ? t : null;")
        assert "prompt saved" in msg, msg
        saved = yaml.safe_load(ws.user.read_text())["scenes"]["demo"]["prompt"][0]
        assert saved["object"] == "box"  # the demo's prompt names it so: its removal truth is the box's
        assert saved["frame"] == "frame-000000" and abs(saved["points"][0][0] - 64) <= 2 and abs(saved["points"][0][1] - 47) <= 2
        driver.save_screenshot(str(shots / "2_clicked.png"))
        driver.find_element(By.ID, "run-masks").click()
        assert _wait_run(driver, 300, 2) == "done"
        mask = driver.find_element(By.ID, "overlay-mask")
        assert _wait_js(driver, "var m = document.getElementById('overlay-mask');"
                                "return m.complete && m.naturalWidth;") == 128
        assert "/demo/masks/frame-" in urllib.request.unquote(mask.get_attribute("src"))
        report = json.loads((ws.results / "demo" / "masks_report.json").read_text())
        assert report["frames"] == 27 and min(report["coverage"]) > 0.03  # the box in every training frame
        driver.execute_script("var s = document.getElementById('slider'); s.value = 10; s.oninput();")
        _wait_js(driver, "var m = document.getElementById('overlay-mask'); return m.complete && m.naturalWidth;")
        assert _wait_js(driver, "var m = document.getElementById('mask-sheet'); return m && m.complete && m.naturalWidth;")
        driver.save_screenshot(str(shots / "3_mask_overlay.png"))
        driver.find_element(By.ID, "run-chain").click()
        time.sleep(3.0)
        driver.save_screenshot(str(shots / "4_running.png"))
        assert _wait_run(driver, 900, 3) == "done", driver.find_element(By.ID, "progress").text
        assert _wait_js(driver, "var a = document.getElementById('after'); return a && a.complete && a.naturalWidth;") == 128
        driver.execute_script("document.getElementById('after').scrollIntoView()")
        rows = driver.find_elements(By.CSS_SELECTOR, "#metrics tr")
        assert len(rows) == 1 + 2 and "nerase (stage two)" in driver.find_element(By.ID, "metrics").text
        # every result it shows is the pipeline's: the removal metrics the table shows are the rule's,
        # the best of each column marked (masked PSNR: the erased frames here, higher than stage two's)
        table = json.loads((ws.results / "demo" / "removal" / "metrics.json").read_text())["methods"]
        assert f"{table['nerase (stage two)']['masked_psnr']:.2f}" in driver.find_element(By.ID, "metrics").text
        best = {m: max(table, key=lambda k: table[k][m]) for m in ("psnr", "masked_psnr")}
        marked = driver.execute_script(
            "var out = {}; document.querySelectorAll('#metrics tr').forEach(function (r, i) {"
            " if (i) out[r.cells[0].innerText] = Array.from(r.cells).slice(1).map(function (c) {"
            " return c.classList.contains('best'); }); }); return out;")
        assert marked[best["psnr"]][1] and not marked[next(k for k in table if k != best["psnr"])][1], marked
        assert marked[best["masked_psnr"]][3], marked
        # which inputs were exact: the simulator's depth and poses; the masks came from the click
        inputs = driver.find_element(By.ID, "inputs").text
        assert "depth sensor, exact (simulator) exact" in inputs and "from a prompt (click)" in inputs, inputs
        # the held-out curve has its axes, with units and ticks
        assert driver.find_element(By.ID, "xlabel").text == "training time (s)"
        assert driver.find_element(By.ID, "ylabel").text == "held-out PSNR (dB)"
        assert len(driver.find_elements(By.CSS_SELECTOR, "#curve .ytick")) >= 3
        assert len(driver.find_elements(By.CSS_SELECTOR, "#curve .xtick")) >= 3
        # both novel-path videos decode and play (H.264: Chromium refuses mp4v)
        for which in ("with_object", "without_object"):
            video = driver.find_element(By.ID, f"video-{which}")
            driver.execute_script("arguments[0].scrollIntoView()", video)
            state = assert_video_plays(driver, video)
            assert state["width"] == 128 and state["height"] == 96, state
        driver.execute_script("document.getElementById('before').scrollIntoView()")
        driver.save_screenshot(str(shots / "5_result.png"))  # the videos stopped on a frame after the first
    finally:
        driver.quit()
        runner.stop_all()
        httpd.shutdown()


def test_progress_tells_jobs_of_one_rule_apart_and_reads_decimal_percentages(tmp_path: Path) -> None:
    run = tmp_path / "run.log"
    run.write_text("""localrule erase_frames:
    log: results/logs/erase_frames/x.skip.log
    jobid: 7
    wildcards: scene=x, variant=skip
localrule erase_frames:
    log: results/logs/erase_frames/x.nsa.log
    jobid: 8
Finished jobid: 7 (Rule: erase_frames)
1 of 300 steps (0.3%) done
localrule all:
    jobid: 0
""")
    p = progress(run, tmp_path)
    assert (p["done"], p["total"]) == (1, 300)
    assert [a["log"] for a in p["running"]] == ["results/logs/erase_frames/x.nsa.log"]
    run.write_text("Building DAG of jobs...\nNothing to be done (all requested files are present and up to date).\n")
    assert progress(run, tmp_path)["percent"] == 100


def test_the_removal_table_marks_each_columns_best_and_says_what_was_exact() -> None:
    from nerase.app.state import removal_table

    data = {"methods": {"nerase (erased frames)": {"frames": 27, "psnr": 30.0, "ssim": 0.9, "masked_psnr": 33.0,
                                                   "flicker": 0.003},
                        "per-frame 2D inpainting (a)": {"frames": 27, "psnr": 31.0, "ssim": 0.9, "masked_psnr": 24.9,
                                                        "flicker": 0.016},
                        "nerase (stage two)": {"frames": 30, "psnr": 29.0, "ssim": 0.8, "masked_psnr": float("nan")}},
            "inputs": {"masks": "from a prompt (click), propagated", "depth": "sensor, exact (simulator)",
                       "poses": "exact (simulator)", "perfect": ["depth", "poses"]}, "mask_source": "true masks of box"}
    t = removal_table(data)
    assert t["removal_columns"] == ["method", "frames", "PSNR (dB)", "SSIM", "masked PSNR (dB)", "flicker"]
    best = {r["method"]: [c["best"] for c in r["cells"]] for r in t["removal_table"]}
    # frames are no score; PSNR: (a); SSIM: a tie; masked PSNR: the method's frames (NaN never); flicker: the lowest
    assert best["per-frame 2D inpainting (a)"] == [False, True, True, False, False]
    assert best["nerase (erased frames)"] == [False, False, True, True, True]
    assert best["nerase (stage two)"] == [False] * 5
    assert t["removal_inputs"]["perfect"] == ["depth", "poses"] and t["removal_mask_source"] == "true masks of box"
    # the page shows each column at its decimals, and the best is chosen at them: 0.0031 ties 0.0034
    assert t["removal_digits"] == [None, 0, 2, 3, 2, 4]
    data["methods"]["per-frame 2D inpainting (a)"]["flicker"] = 0.00304
    best = {r["method"]: [c["best"] for c in r["cells"]] for r in removal_table(data)["removal_table"]}
    assert best["per-frame 2D inpainting (a)"][4] and best["nerase (erased frames)"][4]
