"""Published results: the small JSON records that the benchmark scripts write into ``docs/results/``,
and the page ``docs/results.md`` built from them alone.

A record (one file, ``docs/results/ID.json``) holds what a reader needs to trust and reproduce a
table: ``id``, ``title``, ``summary`` (what was measured, a markdown paragraph), ``commands`` (the
commands that reproduce it, in order), ``machine`` (CPU, cores, memory, GPUs), ``date``,
``commit`` and ``tree_changed`` (of the code that made the numbers), ``inputs`` (``perfect``: the
inputs that were exact, such as the simulator's poses and depth; ``estimated``: those the pipeline
made), ``tables`` (each ``caption``, ``columns``, ``rows`` and optionally ``best``: a column's
``max`` or ``min`` marked in bold per ``group`` of rows), ``figures`` and ``files`` (pictures and
data files beside it) and ``notes``. :func:`make_record` fills the machine, date and commit in;
:func:`write_record` writes it whole or not at all.

``python -m nerase.publish`` writes ``docs/results.md`` from every record (ordered by ``order``,
then ``id``), then appends ``docs/results/older.md`` (measurements no committed file backs, marked
as such); ``--check`` fails when the page differs from what the records give.
:func:`quoted_files` / :func:`check_quoted` find every ``docs/results/...`` file that a markdown
page quotes and check that it exists and parses.
"""

from __future__ import annotations

import argparse
import csv
import datetime as _dt
import json
import math
import os
import platform
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

from nerase.io import InputError, atomic_file, describe_machine, read_json

#: The keys every record has (``make_record`` fills the machine, date and commit).
REQUIRED = ("id", "title", "summary", "commands", "machine", "date", "commit", "inputs", "tables")
ID_RE = re.compile(r"^[a-z0-9_]+$")


def git(base: str | os.PathLike, *args: str) -> str:
    """``git -C base ARGS``'s output, stripped; "" when git or the repository is not there."""
    try:
        out = subprocess.run(["git", "-C", str(base), *args], capture_output=True, text=True, timeout=20)
    except (OSError, subprocess.SubprocessError):
        return ""
    return out.stdout.strip() if out.returncode == 0 else ""


def code_state(base: str | os.PathLike) -> dict:
    """The commit of the repository at ``base`` and whether its code (src, rules, scripts,
    benchmarks, Snakefile, config) differs from it."""
    status = git(base, "status", "--porcelain", "--", "src", "rules", "scripts", "benchmarks", "Snakefile", "config")
    return {"commit": git(base, "rev-parse", "HEAD") or None, "tree_changed": bool(status)}


def memory_gib() -> float | None:
    try:
        return round(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30, 2)
    except (ValueError, OSError, AttributeError):
        return None


def gpus() -> list[str]:
    """The CUDA devices torch sees (none where torch is missing or sees none)."""
    try:
        import torch
    except ImportError:
        return []
    if not torch.cuda.is_available():
        return []
    return [torch.cuda.get_device_name(i) for i in range(torch.cuda.device_count())]


def machine() -> dict:
    """This machine, for a timing: CPU model, cores (and those this process may use), memory, GPUs,
    system and Python."""
    base = describe_machine()
    return {"cpu": base["cpu"] or platform.machine(), "cores": base["cores"],
            "affinity_cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
            "memory_gib": memory_gib(), "gpus": gpus(), "system": platform.platform(), "python": base["python"]}


def run_provenance(results: str | os.PathLike, checkout: bool = False) -> tuple[dict, str, dict]:
    """The commit, date and machine of the run that made the results folder ``results``: its
    summary's ``provenance.json`` (numbers published without them could not say what made them).
    Where a failed scene kept the summary from running (``--keep-going``) and ``checkout``: the
    repository the folder lies in (the checkout that ran it), today and this machine; else a
    folder without one is refused (SystemExit)."""
    results = Path(results)
    prov = results / "summary" / "provenance.json"
    if not prov.is_file():
        repo = results.resolve().parent
        if checkout and (repo / ".git").exists():
            return code_state(repo), _dt.date.today().isoformat(), machine()
        raise SystemExit(f"{prov}: missing; run the workflow's summary (`snakemake --cores 2`) before publishing"
                         + (f" ({repo} is not the checkout that ran it)" if checkout else ""))
    data = read_json(prov)
    git_state, host = data.get("git"), data.get("machine")
    if not isinstance(git_state, dict) or not isinstance(host, dict):
        raise SystemExit(f"{prov}: has no git or machine record; rerun the summary")
    return git_state, _dt.date.fromtimestamp(prov.stat().st_mtime).isoformat(), {**host, "python": data.get("python")}


def rounded(x: Any, digits: int) -> float | None:
    """``x`` rounded for a table: None for None, NaN and infinities."""
    return None if x is None or not math.isfinite(float(x)) else round(float(x), digits)


def make_record(rid: str, title: str, summary: str, commands: list[str], tables: list[dict], *,
                inputs: dict | None = None, figures: list[dict] | None = None, files: list[str] | None = None,
                notes: list[str] | None = None, order: int = 100, base: str | os.PathLike = ".",
                code: dict | None = None, date: str | None = None, host: dict | None = None) -> dict:
    """A record of a run made now on this machine: ``code`` (commit, tree_changed), ``date`` and
    ``host`` (the machine) default to the repository at ``base``, today and :func:`machine`; a
    script that publishes numbers made earlier passes those of the run that made them (a results
    folder's ``provenance.json``)."""
    if not ID_RE.match(rid):
        raise ValueError(f"record id {rid!r}: lower-case letters, digits and _ only")
    code = code if code is not None else code_state(base)
    rec = {"id": rid, "order": order, "title": title, "summary": summary, "commands": list(commands),
           "machine": host if host is not None else machine(), "date": date or _dt.date.today().isoformat(),
           "commit": code.get("commit"),
           "tree_changed": bool(code.get("tree_changed")), "inputs": inputs or {"perfect": [], "estimated": []},
           "tables": tables, "figures": figures or [], "files": files or [], "notes": notes or []}
    validate(rec, rid)
    return rec


def table(caption: str, columns: list[str], rows: list[list[Any]], best: dict[str, str] | None = None,
          group: str | None = None, digits: dict[str, int] | None = None) -> dict:
    """One table of a record: ``best`` maps a column to ``max`` or ``min`` (marked in bold), within
    each run of rows that share the ``group`` column (all rows when none); ``digits`` the decimals
    a column's numbers are shown with (as stored when not given)."""
    t = {"caption": caption, "columns": list(columns), "rows": [list(r) for r in rows]}
    if best:
        t["best"] = dict(best)
    if group:
        t["group"] = group
    if digits:
        t["digits"] = dict(digits)
    return t


def validate(rec: Any, where: str) -> None:
    """An InputError naming ``where`` unless ``rec`` is a well-formed record."""
    if not isinstance(rec, dict):
        raise InputError(f"{where}: a result record must be a JSON object")
    missing = [k for k in REQUIRED if k not in rec]
    if missing:
        raise InputError(f"{where}: result record lacks {', '.join(missing)}")
    if not isinstance(rec["id"], str) or not ID_RE.match(rec["id"]):
        raise InputError(f"{where}: id {rec['id']!r}: lower-case letters, digits and _ only")
    strings = {"title": rec["title"], "summary": rec["summary"], "date": rec["date"]}
    for key, value in strings.items():
        if not isinstance(value, str):
            raise InputError(f"{where}: {key} must be a string")
    for key in ("commands", "files", "notes"):
        if not isinstance(rec.get(key, []), list) or not all(isinstance(c, str) for c in rec.get(key, [])):
            raise InputError(f"{where}: {key} must be a list of strings")
    if not isinstance(rec["machine"], dict):
        raise InputError(f"{where}: machine must be an object")
    inputs = rec["inputs"]
    if not isinstance(inputs, dict) or not all(isinstance(inputs.get(k, []), list) and all(
            isinstance(v, str) for v in inputs.get(k, [])) for k in ("perfect", "estimated")):
        raise InputError(f"{where}: inputs must be an object whose perfect and estimated are lists of strings")
    figures = rec.get("figures", [])
    if not isinstance(figures, list) or not all(isinstance(f, dict) and isinstance(f.get("file"), str) for f in figures):
        raise InputError(f"{where}: figures must be a list of objects with a file")
    if not isinstance(rec["tables"], list) or not all(isinstance(t, dict) for t in rec["tables"]):
        raise InputError(f"{where}: tables must be a list of objects")
    for k, t in enumerate(rec["tables"]):
        cols = t.get("columns")
        if not isinstance(cols, list) or not isinstance(t.get("rows"), list):
            raise InputError(f"{where}: tables[{k}] needs columns and rows")
        if any(not isinstance(r, list) or len(r) != len(cols) for r in t["rows"]):
            raise InputError(f"{where}: tables[{k}]: every row needs {len(cols)} cells")
        for col, how in (t.get("best") or {}).items():
            if col not in cols or how not in ("max", "min"):
                raise InputError(f"{where}: tables[{k}].best: {col!r}: {how!r} (a column, max or min)")
        if t.get("group") is not None and t["group"] not in cols:
            raise InputError(f"{where}: tables[{k}].group {t['group']!r} is no column")
        for col, n in (t.get("digits") or {}).items():
            if col not in cols or not isinstance(n, int) or isinstance(n, bool) or n < 0:
                raise InputError(f"{where}: tables[{k}].digits: {col!r}: {n!r} (a column, a count of decimals)")


def write_record(folder: str | os.PathLike, rec: dict) -> Path:
    """``folder/ID.json``, written whole or not at all."""
    validate(rec, rec.get("id", "record") if isinstance(rec, dict) else "record")
    path = Path(folder) / f"{rec['id']}.json"
    with atomic_file(path) as fh:
        json.dump(_plain(rec), fh, indent=1, allow_nan=False)  # NaN is no JSON: a missing value is null
        fh.write("\n")
    return path


def _plain(obj: Any) -> Any:
    """``obj`` with numpy values as Python ones, paths as strings and non-finite numbers as None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if hasattr(obj, "tolist"):  # numpy arrays and scalars
        return _plain(obj.tolist())
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def read_records(folder: str | os.PathLike) -> list[dict]:
    """Every record of ``folder``, checked, in page order."""
    recs = []
    for path in sorted(Path(folder).glob("*.json")):
        rec = read_json(path)
        validate(rec, str(path))
        if rec["id"] != path.stem:
            raise InputError(f"{path}: its id {rec['id']!r} is not its file name")
        recs.append(rec)
    return sorted(recs, key=lambda r: (r.get("order", 100), r["id"]))


def _number(v: Any) -> float | None:
    if isinstance(v, bool) or v is None:
        return None
    if isinstance(v, (int, float)):
        return float(v) if math.isfinite(v) else None
    return None


def _cell(v: Any, digits: int | None = None) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if digits is not None and isinstance(v, (int, float)):
        return f"{v:.{digits}f}"
    return str(v).replace("|", "\\|").replace("\n", " ")


def best_cells(t: dict) -> set[tuple[int, int]]:
    """(row, column) of every best cell: the ``max`` / ``min`` of each ``best`` column over the rows
    of its group (a row whose ``group`` cell is empty belongs to the group named above it), compared
    as shown (rounded to the column's ``digits``), ties all marked; cells that are no number never."""
    cols = t["columns"]
    rows = t["rows"]
    g = cols.index(t["group"]) if t.get("group") else None
    groups: dict[Any, list[int]] = {}
    key = None
    for i, r in enumerate(rows):
        if g is not None and r[g] not in (None, ""):
            key = r[g]
        groups.setdefault(key, []).append(i)
    out = set()
    for col, how in (t.get("best") or {}).items():
        c = cols.index(col)
        digits = (t.get("digits") or {}).get(col)
        for members in groups.values():
            vals = [(i, _number(rows[i][c])) for i in members]
            vals = [(i, v if digits is None else round(v, digits)) for i, v in vals if v is not None]
            if len(vals) < 2:
                continue
            target = max(v for _, v in vals) if how == "max" else min(v for _, v in vals)
            out |= {(i, c) for i, v in vals if v == target}
    return out


def render_table(t: dict) -> list[str]:
    bold = best_cells(t)
    lines = ["| " + " | ".join(_cell(c) for c in t["columns"]) + " |", "|" + "---|" * len(t["columns"])]
    digits = [(t.get("digits") or {}).get(col) for col in t["columns"]]
    for i, r in enumerate(t["rows"]):
        cells = [f"**{_cell(v, digits[c])}**" if (i, c) in bold else _cell(v, digits[c]) for c, v in enumerate(r)]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def _machine_line(m: dict) -> str:
    mem = f", {m['memory_gib']:.0f} GiB" if m.get("memory_gib") else ""
    gpu = ", GPU: " + ", ".join(m["gpus"]) if m.get("gpus") else ", no GPU"
    cores = m.get("affinity_cores") or m.get("cores")
    return f"{m.get('cpu') or 'unknown CPU'}, {cores} cores{mem}{gpu}"


def render_record(rec: dict) -> list[str]:
    inputs = rec.get("inputs") or {}
    perfect = ", ".join(inputs.get("perfect") or []) or "none"
    estimated = ", ".join(inputs.get("estimated") or []) or "none"
    commit = (rec["commit"] or "unknown")[:10] + (" (with uncommitted changes)" if rec.get("tree_changed") else "")
    out = [f'<a id="{rec["id"]}"></a>', "", f"## {rec['title']}", "", rec["summary"].strip(), ""]
    out += ["| | |", "|---|---|",
            "| reproduce | " + "<br>".join(f"`{c.strip()}`" for c in rec["commands"]) + " |",
            f"| machine | {_cell(_machine_line(rec['machine']))} |",
            f"| date, commit | {rec['date']}, `{commit}` |",
            f"| perfect inputs | {_cell(perfect)} |",
            f"| estimated inputs | {_cell(estimated)} |",
            f"| record | [`{rec['id']}.json`](results/{rec['id']}.json)"
            + "".join(f", [`{f}`](results/{f})" for f in rec.get("files") or []) + " |", ""]
    if inputs.get("note"):
        out += [inputs["note"], ""]
    for t in rec["tables"]:
        if t.get("caption"):
            out += [t["caption"], ""]
        out += render_table(t) + [""]
    for f in rec.get("figures") or []:
        out += [f"![{f.get('caption', '')}](results/{f['file']})", "", f.get("caption", ""), ""]
    for n in rec.get("notes") or []:
        out += [f"- {n}"]
    if rec.get("notes"):
        out.append("")
    return out


HEADER = """# Published results

Every table here is built by `make results` (`python -m nerase.publish`) from the records in
[`results/`](results/), each written by the benchmark script named in its "reproduce" line; do
not edit this page by hand. Bold marks the best value of a column (within a scene where a table
has several). Numbers with no committed record are at the end, marked as such.
"""


def build_page(folder: str | os.PathLike) -> str:
    """``docs/results.md``: the header, every record of ``folder``, then ``folder/tuning.md`` (which
    scenes each default was chosen on and where it is reported) and ``folder/older.md``."""
    folder = Path(folder)
    recs = read_records(folder)
    contents = [f"[{r['title']}](#{r['id']})" for r in recs]
    if (folder / "tuning.md").is_file():
        contents.append("[where each default was tuned](#tuning)")
    if (folder / "older.md").is_file():
        contents.append("[older measurements](#older)")
    lines = [HEADER, "Contents: " + ", ".join(contents) + "." if contents else "No published records yet.", ""]
    for rec in recs:
        lines += render_record(rec)
    if (folder / "tuning.md").is_file():
        lines += ['<a id="tuning"></a>', "", "## Where each default was tuned, and where it is reported", "",
                  (folder / "tuning.md").read_text().strip(), ""]
    if (folder / "older.md").is_file():
        lines += ['<a id="older"></a>', "", "## Older measurements (no committed result file backs these)", "",
                  (folder / "older.md").read_text().strip(), ""]
    return "\n".join(lines).rstrip() + "\n"


#: A file under docs/results/ quoted in a markdown page (as a link, an image or in code).
QUOTED_RE = re.compile(r"(?:docs/)?results/([\w.\-]+\.(?:json|csv|png|jpg|md))")


def quoted_files(text: str) -> list[str]:
    """The ``docs/results/`` files a page's text quotes (``docs/results/x.json`` or, from a page in
    docs/, ``results/x.json``), in order, each once."""
    seen: list[str] = []
    for m in QUOTED_RE.finditer(text):
        before = text[max(0, m.start() - 1):m.start()]
        if before and (before.isalnum() or before in "_-/."):  # another folder's results/, e.g. stage1/results/
            continue
        name = m.group(1)
        if name not in seen:
            seen.append(name)
    return seen


def check_file(path: Path) -> str | None:
    """Why ``path`` does not parse (None when it does)."""
    if not path.is_file():
        return f"{path}: missing"
    try:
        if path.suffix == ".json":
            json.loads(path.read_text())
        elif path.suffix == ".csv":
            with open(path, newline="") as fh:
                rows = list(csv.reader(fh))
            if len(rows) < 2 or any(len(r) != len(rows[0]) for r in rows):
                return f"{path}: not a CSV table with a header and rows of its width"
        elif path.suffix in (".png", ".jpg"):
            from PIL import Image

            with Image.open(path) as im:
                im.verify()
    except Exception as exc:  # any parse failure is the answer
        return f"{path}: does not parse ({exc})"
    return None


def check_quoted(pages: list[Path], folder: Path) -> list[str]:
    """Every problem with the ``folder`` files that ``pages`` quote (empty when all exist and parse)."""
    problems = []
    for page in pages:
        for name in quoted_files(page.read_text()):
            why = check_file(folder / name)
            if why:
                problems.append(f"{page}: quotes {why}")
    return problems


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m nerase.publish", description="Build docs/results.md from docs/results/*.json.")
    ap.add_argument("--folder", default="docs/results")
    ap.add_argument("--out", default="docs/results.md")
    ap.add_argument("--check", action="store_true", help="fail if the page is not what the records give")
    args = ap.parse_args(argv)
    try:
        page = build_page(args.folder)
    except InputError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    out = Path(args.out)
    if args.check:
        if not out.is_file() or out.read_text() != page:
            print(f"{out} is not what {args.folder}/*.json give: run make results", file=sys.stderr)
            return 1
        return 0
    with atomic_file(out) as fh:
        fh.write(page)
    print(f"wrote {out} from {len(read_records(args.folder))} records")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
