"""The app's web server: the standard library's threading HTTP server on 127.0.0.1, one static page
(``static/index.html``) and a small JSON API over :mod:`nerase.app.state` and
:mod:`nerase.app.runner`. No framework: nothing to install, nothing listening beyond localhost,
and every route testable with plain HTTP.

    nerase-app [--port 8765] [--configfile extra.yaml ...]      (or: make app)
"""

from __future__ import annotations

import argparse
import json
import logging
import math
import mimetypes
import threading
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, urlparse

from nerase.app.runner import Runner
from nerase.app.state import Workspace, scene_info, scene_summary, write_prompt
from nerase.io import InputError

STATIC = Path(__file__).with_name("static")
LOCALHOST = "127.0.0.1"
log = logging.getLogger("nerase.app")


def finite(obj):
    """``obj`` with every non-finite float as None (JSON has no NaN; a browser refuses it)."""
    if isinstance(obj, float):
        return obj if math.isfinite(obj) else None
    if isinstance(obj, dict):
        return {k: finite(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [finite(v) for v in obj]
    return obj


def byte_range(header: str, size: int) -> tuple[int, int] | None:
    """One ``bytes=`` range of a file of ``size`` bytes as (start, end), inclusive; None where it
    cannot be served (416). Suffix ranges (``bytes=-N``) are the last N bytes."""
    spec = header[len("bytes="):].strip()
    if "," in spec or "-" not in spec:
        return None
    first, _, last = spec.partition("-")
    try:
        if not first:
            n = int(last)
            if n <= 0 or size == 0:
                return None
            return max(size - n, 0), size - 1
        start = int(first)
        end = int(last) if last else size - 1
    except ValueError:
        return None
    if start < 0 or start >= size or end < start:
        return None
    return start, min(end, size - 1)


def make_handler(ws: Workspace, runner: Runner):
    class Handler(BaseHTTPRequestHandler):
        server_version = "nerase-app"

        def log_message(self, fmt, *args):  # quiet: the app's output is the runs' logs
            pass

        def _send(self, status: int, body: bytes, kind: str, extra: dict | None = None) -> None:
            self.send_response(status)
            self.send_header("Content-Type", kind)
            self.send_header("Content-Length", str(len(body)))
            self.send_header("Cache-Control", "no-store")
            for k, v in (extra or {}).items():
                self.send_header(k, v)
            self.end_headers()
            if self.command != "HEAD":
                self.wfile.write(body)

        def _json(self, data, status: int = 200) -> None:
            self._send(status, json.dumps(finite(data), default=str, allow_nan=False).encode(), "application/json")

        def _local(self) -> bool:
            """The request was meant for this server on localhost: its Host is 127.0.0.1 or
            localhost at our port (not a name rebound to 127.0.0.1 by another site), and a
            cross-site Origin, where the browser sends one, is refused."""
            port = self.server.server_address[1]
            hosts = {f"{LOCALHOST}:{port}", f"localhost:{port}"}
            if self.headers.get("Host") not in hosts:
                return False
            origin = self.headers.get("Origin")
            return origin is None or origin in {f"http://{h}" for h in hosts}

        def _error(self, exc: Exception, status: int = HTTPStatus.BAD_REQUEST) -> None:
            self._json({"error": str(exc)}, status)

        def _body(self) -> dict:
            if (self.headers.get("Content-Type") or "").split(";")[0].strip() != "application/json":
                raise InputError("requests must be JSON (Content-Type: application/json)")
            n = int(self.headers.get("Content-Length") or 0)
            if n < 0 or n > 1_000_000:
                raise InputError("request too large (or a negative length)")
            data = json.loads(self.rfile.read(n) or b"{}")
            if not isinstance(data, dict):
                raise InputError("the request body must be a JSON object")
            return data

        def _file(self, path: Path) -> None:
            data = path.read_bytes()
            kind = mimetypes.guess_type(path.name)[0] or "application/octet-stream"
            rng = self.headers.get("Range")
            if rng and rng.startswith("bytes="):  # video seeking
                span = byte_range(rng, len(data))
                if span is None:
                    self._send(HTTPStatus.REQUESTED_RANGE_NOT_SATISFIABLE, b"", kind,
                               {"Content-Range": f"bytes */{len(data)}"})
                    return
                start, end = span
                self._send(HTTPStatus.PARTIAL_CONTENT, data[start:end + 1], kind,
                           {"Content-Range": f"bytes {start}-{end}/{len(data)}", "Accept-Ranges": "bytes"})
                return
            self._send(200, data, kind, {"Accept-Ranges": "bytes"})

        def do_GET(self):  # noqa: N802 - http.server's name
            url = urlparse(self.path)
            q = {k: v[-1] for k, v in parse_qs(url.query).items()}
            if not self._local():
                self._json({"error": "only http://127.0.0.1 (or localhost) at this port is served"}, HTTPStatus.FORBIDDEN)
                return
            try:
                if url.path in ("/", "/index.html"):
                    self._send(200, (STATIC / "index.html").read_bytes(), "text/html; charset=utf-8")
                elif url.path == "/api/scenes":
                    self._json([scene_summary(ws, n, s) for n, s in ws.scenes().items()])
                elif url.path == "/api/scene":
                    self._json(scene_info(ws, q.get("name", "")))
                elif url.path == "/api/run":
                    run = runner.current
                    self._json(None if run is None else run.status(ws.root))
                elif url.path == "/file":
                    self._file(ws.safe_path(q.get("path", "")))
                else:
                    self._json({"error": f"no route {url.path}"}, HTTPStatus.NOT_FOUND)
            except InputError as exc:
                self._error(exc, HTTPStatus.FORBIDDEN if url.path == "/file" else HTTPStatus.BAD_REQUEST)
            except ValueError as exc:  # e.g. a NUL byte in a path
                self._error(exc)
            except Exception as exc:  # noqa: BLE001 - the page gets an answer, the log the traceback
                log.exception("GET %s failed", url.path)
                self._error(exc, HTTPStatus.INTERNAL_SERVER_ERROR)

        do_HEAD = do_GET

        def do_POST(self):  # noqa: N802
            url = urlparse(self.path)
            if not self._local():
                self._json({"error": "only http://127.0.0.1 (or localhost) at this port is served"}, HTTPStatus.FORBIDDEN)
                return
            try:
                body = self._body()
                if url.path == "/api/prompt":
                    if runner.current is not None and runner.current.returncode is None:
                        raise InputError("a run is using the prompts: wait for it before changing them")
                    prompt = write_prompt(ws, str(body.get("scene", "")), str(body.get("frame", "")),
                                          body.get("points"), body.get("negative"), body.get("box"),
                                          body.get("object"))
                    self._json({"prompt": prompt, "config": str(ws.user)})
                elif url.path == "/api/run":
                    run = runner.start(str(body.get("scene", "")), str(body.get("stage", "")))
                    self._json(run.status(ws.root))
                else:
                    self._json({"error": f"no route {url.path}"}, HTTPStatus.NOT_FOUND)
            except (InputError, ValueError, TypeError, OverflowError) as exc:
                self._error(exc)
            except Exception as exc:  # noqa: BLE001
                log.exception("POST %s failed", url.path)
                self._error(exc, HTTPStatus.INTERNAL_SERVER_ERROR)

    return Handler


def serve(ws: Workspace, port: int = 8765, cores: int = 2) -> tuple[ThreadingHTTPServer, Runner]:
    """The app's server on 127.0.0.1:``port`` (0: a free port), serving in a background thread."""
    runner = Runner(ws, cores=cores)
    httpd = ThreadingHTTPServer((LOCALHOST, port), make_handler(ws, runner))
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    return httpd, runner


def main(argv: list[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description="The nerase app: click the object, check the masks, run, see the result.")
    ap.add_argument("--root", default=".", help="the nerase workflow folder (Snakefile, config/)")
    ap.add_argument("--configfile", nargs="*", default=[], help="extra config files, read after config/config.yaml")
    ap.add_argument("--user-config", default=None, help="the app's own config file (default RESULTS/app/config.yaml)")
    ap.add_argument("--port", type=int, default=8765)
    ap.add_argument("--cores", type=int, default=2)
    args = ap.parse_args(argv)
    ws = Workspace(Path(args.root), [Path(p) for p in args.configfile], Path(args.user_config) if args.user_config else None)
    if not (ws.root / "Snakefile").is_file():
        raise SystemExit(f"{ws.root}: no Snakefile (give --root, the nerase workflow folder)")
    httpd, runner = serve(ws, args.port, args.cores)
    print(f"nerase app on http://{LOCALHOST}:{httpd.server_address[1]}/  (prompts written to {ws.user}; Ctrl-C stops)",
          flush=True)
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        runner.stop_all()
        httpd.shutdown()


if __name__ == "__main__":
    main()
