"""pyroclast serve: a live, progressive view of a scene file in the browser.

    python -m pyroclast.serve SCENE.toml [--port N] [--host ADDRESS] [--open]

(`pyroclast serve` hands over to this.) The page edits the scene file's own TOML document
(tomlkit keeps its comments, order and layout), renders it in passes from coarse to the scene's
own settings, cancelling the pass under way at any change, and saves it back atomically.

Safe by default: it listens on 127.0.0.1; every request carries the random token of the printed
URL; a request from another origin or for another host is refused; it reads and writes the
scene file and files inside its folder alone; an edit whose render would need more memory than
the machine has, or more camera samples than --max-samples, is refused.
"""

from __future__ import annotations

import argparse
import asyncio
import base64
import contextlib
import copy
import json
import os
import secrets
import shutil
import sys
import tempfile
import threading
import time
import webbrowser
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import tomlkit
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import HTMLResponse, JSONResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from . import _pyroclast as core

STATIC = Path(__file__).parent / "static"

#: Progressive passes: (divisor of the resolution, factor on the steps). The passes coarser
#: than half the resolution take single scattering and one ray a pixel, for speed. Where the
#: last full passes took under QUICK_SECONDS (the least of the last three: one slow pass on a
#: busy machine does not bring them back) the middle passes are left out: they would delay the
#: final image more than they show.
PASSES = ((8, 4.0), (4, 2.0), (2, 1.0), (1, 1.0))
QUICK_SECONDS = 1.0

#: Edits of the same key within this many seconds are one step of undo (a slider's drag).
COALESCE_SECONDS = 1.0

#: The tables of entries the page can add, duplicate and delete, and a new entry of each.
NEW_ENTRIES = {"puff": {"center": [0.0, 0.0, 0.0]}, "light": {"position": [4.0, 5.0, 4.0]}}


def key_table() -> dict[tuple[str, str], dict]:
    """The scene-key table by (table, key); a [[points]] entry's shared [[puff]] keys under "points"."""
    keys = {(k["table"], k["name"]): k for k in core.scene_keys()}
    for (table, name), k in list(keys.items()):
        if table == "puff" and k["in_points"]:
            keys[("points", name)] = k
    return keys


KEYS = key_table()
ENTRY_TABLES = ("light", "puff", "volume", "points")


class EditError(ValueError):
    """An edit the page asked for that cannot be made: the message says why."""


def _check_value(key: dict, value: Any, where: str) -> Any:
    """The value of a JSON edit as the TOML document takes it, or EditError."""
    kind = key["kind"]

    def number(v):
        return isinstance(v, (int, float)) and not isinstance(v, bool)

    if kind == "integer":
        if isinstance(value, bool) or not isinstance(value, int):
            raise EditError(f"{where}: expected an integer, got {value!r}")
    elif kind == "number":
        if not number(value):
            raise EditError(f"{where}: expected a number, got {value!r}")
    elif kind == "boolean":
        if not isinstance(value, bool):
            raise EditError(f"{where}: expected true or false, got {value!r}")
    elif kind in ("vec3", "color"):
        if not (isinstance(value, list) and len(value) == 3 and all(number(v) for v in value)):
            raise EditError(f"{where}: expected 3 numbers, got {value!r}")
    elif kind == "temperature":
        if not (isinstance(value, list) and len(value) == 2 and all(number(v) for v in value)):
            raise EditError(f"{where}: expected [T_edge, T_core], got {value!r}")
    elif kind == "color_or_grid":
        if not (isinstance(value, str) or (isinstance(value, list) and len(value) == 3 and all(number(v) for v in value))):
            raise EditError(f"{where}: expected 3 numbers or a grid's name, got {value!r}")
    elif kind == "choice":
        if value not in key["choices"]:
            raise EditError(f"{where}: expected one of {', '.join(key['choices'])}, got {value!r}")
    elif kind == "string":
        if not isinstance(value, str) or not value:
            raise EditError(f"{where}: expected a non-empty string, got {value!r}")
    return value


def check_files_inside(scene: core.Scene, folder: Path) -> None:
    """EditError where a [[points]] or [[volume]] entry names a file outside `folder`: the server
    reads the scene's folder alone."""
    config = scene.image.ocio_config
    if config and not (folder / config).resolve().is_relative_to(folder):
        raise EditError(f"[image] ocio_config {config!r} is outside the scene's folder; pyroclast serve reads files "
                        "inside it only (copy the config beside the scene, or set $OCIO before starting serve)")
    for table, entries in (("points", scene.points), ("volume", scene.volumes)):
        for i, e in enumerate(entries, 1):
            path = Path(e.path).resolve()
            if not path.is_relative_to(folder):
                raise EditError(f"[[{table}]] {i} file {e.file!r} is outside the scene's folder; pyroclast serve "
                                "reads files inside it only (move the file, or serve a scene beside it)")


class SceneDocument:
    """The scene file as the page edits it: its TOML document, every edit undoable."""

    def __init__(self, path: Path):
        self.path = Path(path).resolve()
        self.folder = self.path.parent
        self.saved_text = self.path.read_text(encoding="utf-8")
        self.doc = tomlkit.parse(self.saved_text)
        self.undo_stack: list[str] = []
        self.redo_stack: list[str] = []
        self._last_edit: tuple[str, float] | None = None

    @property
    def text(self) -> str:
        """The document as it would be saved."""
        return tomlkit.dumps(self.doc)

    @property
    def dirty(self) -> bool:
        return self.text != self.saved_text

    def scene(self) -> core.Scene:
        """The scene the document describes (SceneError where it breaks the format's rules,
        EditError where it names a file outside its folder)."""
        scene = core.Scene.from_toml(self.text, base_dir=self.folder, name=self.path.name)
        check_files_inside(scene, self.folder)
        return scene

    def _checkpoint(self, what: str) -> None:
        now = time.monotonic()
        last = self._last_edit
        self._last_edit = (what, now)
        if last and last[0] == what and now - last[1] < COALESCE_SECONDS and self.undo_stack:
            return
        self.undo_stack.append(self.text)
        self.redo_stack.clear()

    def _container(self, table: str, index: int | None, create: bool):
        """The table of `table` (entry `index` from 1 of an array of tables), made if asked."""
        if table == "":
            return self.doc
        if table in ENTRY_TABLES:
            entries = self.doc.get(table)
            if index is None or entries is None or not 1 <= index <= len(entries):
                count = 0 if entries is None else len(entries)
                raise EditError(f"{table}.{index}: no such entry (the scene has {count} [[{table}]])")
            return entries[index - 1]
        if table not in self.doc:
            if not create:
                return None
            self.doc[table] = tomlkit.table()
        return self.doc[table]

    def parse_path(self, path: str) -> tuple[str, int | None, dict]:
        """(table, index from 1 or None, key) of a --set path: puff.2.radius, camera.fov, format."""
        parts = path.split(".")
        if len(parts) == 1:
            table, index, name = "", None, parts[0]
        elif len(parts) == 3 and parts[0] in ENTRY_TABLES and parts[1].isdigit():
            table, index, name = parts[0], int(parts[1]), parts[2]
        elif len(parts) == 2 and parts[0] not in ENTRY_TABLES:
            table, index, name = parts[0], None, parts[1]
        else:
            raise EditError(f"{path}: expected TABLE.KEY or TABLE.N.KEY")
        key = KEYS.get((table, name))
        if key is None:
            raise EditError(f"{path}: no such key")
        return table, index, key

    def set(self, changes: list[tuple[str, Any]]) -> None:
        """Sets each (path, value); a value of None removes the key (its default again).
        All or none: the document is unchanged where one fails."""
        before = self.text
        try:
            self._checkpoint(" ".join(p for p, _ in changes))
            for path, value in changes:
                table, index, key = self.parse_path(path)
                container = self._container(table, index, create=value is not None)
                name = key["name"]
                if container is not None and isinstance(container.get(name), dict):
                    raise EditError(f"{path} is keyframed: edit its keys in the file")
                if value is None:
                    if container is not None and name in container:
                        del container[name]
                    continue
                value = _check_value(key, value, path)
                if name in ("file", "ocio_config"):
                    self._check_inside(value, path)
                container[name] = value
        except Exception:
            self.doc = tomlkit.parse(before)
            if self.undo_stack and self.undo_stack[-1] == before:
                self.undo_stack.pop()
            raise

    def _check_inside(self, file: str, path: str) -> None:
        """A file the scene names must lie inside its folder."""
        target = (self.folder / file).resolve()
        if Path(file).is_absolute() or not target.is_relative_to(self.folder):
            raise EditError(f"{path}: {file!r} is outside the scene's folder; the page reads files inside it only")

    def add(self, table: str) -> None:
        """Appends a new [[puff]] or [[light]] entry."""
        if table not in NEW_ENTRIES:
            raise EditError(f"add: expected one of {', '.join(NEW_ENTRIES)}, got {table!r}")
        self._checkpoint("add")
        entry = tomlkit.table()
        for k, v in NEW_ENTRIES[table].items():
            entry[k] = v
        self._append(table, entry)

    def duplicate(self, table: str, index: int) -> None:
        """Appends a copy of entry `index` (from 1) of `table`."""
        if table not in NEW_ENTRIES:
            raise EditError(f"duplicate: expected one of {', '.join(NEW_ENTRIES)}, got {table!r}")
        entry = copy.deepcopy(self._container(table, index, create=False))
        self._checkpoint("duplicate")
        self._append(table, entry)

    def delete(self, table: str, index: int) -> None:
        """Removes entry `index` (from 1) of `table`."""
        if table not in ENTRY_TABLES:
            raise EditError(f"delete: expected one of {', '.join(ENTRY_TABLES)}, got {table!r}")
        self._container(table, index, create=False)
        self._checkpoint("delete")
        entries = self.doc[table]
        del entries[index - 1]
        if len(entries) == 0:
            del self.doc[table]

    def _append(self, table: str, entry) -> None:
        entries = self.doc.get(table)
        if entries is None:
            self.doc[table] = tomlkit.aot()
            entries = self.doc[table]
        elif len(entries) and not tomlkit.dumps(self.doc).endswith("\n\n"):
            entries[-1].add(tomlkit.nl())
        entries.append(entry)

    def snapshot(self) -> tuple:
        """The document and its history, for restore()."""
        return self.text, list(self.undo_stack), list(self.redo_stack), self._last_edit

    def restore(self, snapshot: tuple) -> None:
        """The document and its history as snapshot() found them."""
        text, undo, redo, last = snapshot
        self.doc = tomlkit.parse(text)
        self.undo_stack, self.redo_stack, self._last_edit = undo, redo, last

    def undo(self) -> None:
        if self.undo_stack:
            self.redo_stack.append(self.text)
            self.doc = tomlkit.parse(self.undo_stack.pop())
            self._last_edit = None

    def redo(self) -> None:
        if self.redo_stack:
            self.undo_stack.append(self.text)
            self.doc = tomlkit.parse(self.redo_stack.pop())
            self._last_edit = None

    def save(self) -> None:
        """Writes the document over the file: to a temporary file beside it, then renamed."""
        text = self.text
        fd, tmp = tempfile.mkstemp(prefix="." + self.path.name + ".", suffix=".tmp", dir=self.folder)
        try:
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(text)
                f.flush()
                os.fsync(f.fileno())
            if self.path.exists():
                shutil.copymode(self.path, tmp)
            os.replace(tmp, self.path)
        except BaseException:
            Path(tmp).unlink(missing_ok=True)
            raise
        self.saved_text = text

    def state(self) -> dict:
        """What the page shows: the resolved values, the keys the file sets, and where it stands."""
        out: dict[str, Any] = {"type": "state", "dirty": self.dirty, "undo": len(self.undo_stack),
                               "redo": len(self.redo_stack), "file": self.path.name, "error": None}
        set_in_file: dict[str, Any] = {}
        for table, item in self.doc.items():
            if table in ENTRY_TABLES:
                set_in_file[table] = [{k: isinstance(v, dict) for k, v in e.items()} for e in item]
            elif isinstance(item, dict):
                set_in_file[table] = {k: isinstance(v, dict) for k, v in item.items()}
            else:
                set_in_file.setdefault("", {})[table] = False
        out["set"] = set_in_file
        try:
            scene = self.scene()
            out["values"] = tomlkit.parse(scene.to_toml()).unwrap()
            out["frames"] = list(scene.frames)
            out["fps"] = scene.fps
            out["displays"] = scene.display_views()  # for the display and view controls
        except (core.SceneError, ValueError) as e:
            out["error"] = str(e)
            out["values"] = None
        return out


@dataclass
class Job:
    generation: int
    text: str
    frame: float | None
    cancel: threading.Event


class ProgressiveRenderer:
    """Renders each requested scene in PASSES on a thread of its own; a new request cancels the
    pass under way. `publish(message)` is called from that thread with each pass's image."""

    def __init__(self, folder: Path, publish: Callable[[dict], None], threads: int = 0, name: str = "scene"):
        self.folder = folder
        self.name = name  # of the scene file, for errors
        self.publish = publish
        self.threads = threads
        self._cv = threading.Condition()
        self._job: Job | None = None
        self._running: Job | None = None
        self._generation = 0
        self._full_seconds: list[float] = []  # the last few full passes' times
        self._stop = False
        self._tmp = Path(tempfile.mkdtemp(prefix="pyroclast-serve-"))
        self._thread = threading.Thread(target=self._run, name="pyroclast-render", daemon=True)
        self._thread.start()

    def request(self, text: str, frame: float | None) -> int:
        with self._cv:
            self._generation += 1
            if self._running:
                self._running.cancel.set()
            self._job = Job(self._generation, text, frame, threading.Event())
            self._cv.notify()
            return self._generation

    def png(self, rgba, scene: core.Scene | None = None) -> bytes:
        """The PNG file of a render, as write_image makes it: over the scene's background,
        through its display and view (the sRGB curve without a config)."""
        fd, name = tempfile.mkstemp(suffix=".png", dir=self._tmp)
        os.close(fd)
        path = Path(name)
        try:
            if scene is None:
                core.write_image(path, rgba)
            else:
                core.write_image(path, rgba, background=scene.image.background, blend=scene.image.background_blend,
                                 scene=scene)
            return path.read_bytes()
        finally:
            path.unlink(missing_ok=True)

    def close(self) -> None:
        with self._cv:
            self._stop = True
            if self._running:
                self._running.cancel.set()
            self._cv.notify()
        self._thread.join(timeout=5)
        shutil.rmtree(self._tmp, ignore_errors=True)

    def _run(self) -> None:
        while True:
            with self._cv:
                while self._job is None and not self._stop:
                    self._cv.wait()
                if self._stop:
                    return
                job, self._job = self._job, None
                self._running = job
            try:
                self._render(job)
            finally:
                with self._cv:
                    self._running = None

    def _pass_scene(self, text: str, divisor: int, step_factor: float) -> core.Scene:
        scene = core.Scene.from_toml(text, base_dir=self.folder, name=self.name)
        if divisor > 1:
            scene.image.width = max(1, round(scene.image.width / divisor))
            scene.image.height = max(1, round(scene.image.height / divisor))
            scene.image.samples = 1
            scene.march.step *= step_factor
            scene.march.shadow_step *= step_factor
            if divisor > 2:
                scene.march.scattering = "single"
        return scene

    def _render(self, job: Job) -> None:
        try:
            full = core.Scene.from_toml(job.text, base_dir=self.folder, name=self.name)
            check_files_inside(full, self.folder)
        except (core.SceneError, ValueError) as e:
            self.publish({"type": "error", "generation": job.generation, "message": str(e)})
            return
        passes = [p for p in PASSES if p[0] == 1 or full.image.width / p[0] >= 16]
        if self._full_seconds and min(self._full_seconds) < QUICK_SECONDS:
            passes = [passes[0], passes[-1]] if len(passes) > 1 else passes
        for number, (divisor, factor) in enumerate(passes, 1):
            if job.cancel.is_set():
                return
            stats: dict = {}
            try:
                scene = self._pass_scene(job.text, divisor, factor)
                start = time.perf_counter()
                rgba = scene.render(threads=self.threads, frame=job.frame, cancel=job.cancel, stats=stats)
                seconds = time.perf_counter() - start
                data = self.png(rgba, scene)
            except core.Cancelled:
                return
            except (core.SceneError, MemoryError, ValueError, RuntimeError) as e:
                self.publish({"type": "error", "generation": job.generation, "message": str(e)})
                return
            if divisor == 1:
                self._full_seconds = self._full_seconds[-2:] + [seconds]
            self.publish({
                "type": "image", "generation": job.generation, "pass": number, "passes": len(passes),
                "width": scene.image.width, "height": scene.image.height, "seconds": seconds,
                "camera_samples": stats["camera_samples"], "shadow_samples": stats["shadow_samples"],
                "cache_bytes": stats["light_cache_bytes"] + stats["sky_cache_bytes"] + stats["scattering_bytes"],
                "warnings": stats["warnings"], "png": base64.b64encode(data).decode("ascii"),
            })


#: The most camera samples a full render of an edited scene may take (`check`'s estimate, an
#: upper bound): about 200 times the demo's, minutes on a laptop. An edit past it is refused.
MAX_CAMERA_SAMPLES = 2e9


#: The tables whose keys set what a render costs (resolution, samples, steps): an edit of one
#: is checked against check_bounds. Others (a puff's radius, the camera) are not: the estimate
#: takes 0.4 s for 3000 puffs, too long for every drag of a slider or of the camera.
BOUNDED_TABLES = ("image", "march", "format")


def check_bounds(scene: core.Scene, frame: float | None, max_camera_samples: float = MAX_CAMERA_SAMPLES) -> None:
    """EditError where a render of `scene` would need more memory than this process may use, or
    more camera samples than `max_camera_samples`, by the command line's own estimates."""
    est = scene.estimate(frame)
    need = est["memory_bytes"] + est["light_cache_bytes"]
    if need > est["memory_limit_bytes"]:
        raise EditError(f"a render of {scene.image.width}x{scene.image.height} would need {need / 1e9:.1f} GB of "
                        f"memory; {est['memory_limit_reason']} leaves {est['memory_limit_bytes'] / 1e9:.1f} GB")
    if est["camera_samples"] > max_camera_samples:
        raise EditError(f"a render of this would take about {est['camera_samples']:.3g} camera samples, more than "
                        f"the {max_camera_samples:.3g} that pyroclast serve allows (--max-samples): lower "
                        "image.width, image.height or image.samples, or raise march.step")


def output_inside(folder: Path, output: str) -> Path:
    """The path of an output the page names, which must lie inside the scene's folder."""
    if not output or not isinstance(output, str):
        raise EditError("render to file: name the output file, as in render.exr")
    target = (folder / output).resolve()
    if Path(output).is_absolute() or not target.is_relative_to(folder) or target == folder:
        raise EditError(f"render to file: {output!r} is outside the scene's folder; the page writes files inside "
                        "it only")
    return folder / output


class FileRender:
    """The page's "render to file": the command line's render or flipbook of the document as it
    stands, through the same library calls, on a thread of its own, its progress published."""

    def __init__(self, document: "SceneDocument", request: dict, publish: Callable[[dict], None], threads: int,
                 max_camera_samples: float):
        self.folder = document.folder
        self.publish = publish
        self.cancel = threading.Event()
        self.finished = threading.Event()  # set before the last message goes out
        self.kind = request.get("kind", "render")
        if self.kind not in ("render", "flipbook"):
            raise EditError(f"render to file: kind: expected render or flipbook, got {self.kind!r}")
        self.output = output_inside(self.folder, request.get("output", ""))
        frames = str(request.get("frames") or "").strip()
        try:
            self.frames = core.parse_frames(frames) if frames else None
        except ValueError as e:
            raise EditError(f"render to file: {e}") from None
        self.alpha = bool(request.get("alpha", False))
        self.skip_existing = bool(request.get("skip_existing", False))
        self.scene = document.scene()
        check_bounds(self.scene, None, max_camera_samples)
        self.threads = threads
        self.command = self._command_line(document.path.name, frames)
        self._last = 0.0
        self.thread = threading.Thread(target=self._run, name="pyroclast-file", daemon=True)

    def _command_line(self, scene_name: str, frames: str) -> str:
        """The command line that writes the same files (of the saved scene)."""
        words = ["pyroclast", self.kind, scene_name, "-o", str(self.output.relative_to(self.folder))]
        if frames:
            words += ["--frames", frames]
        if self.alpha and self.kind == "render":
            words.append("--alpha")
        if self.skip_existing and self.kind == "render":
            words.append("--skip-existing")
        return " ".join(words)

    def start(self) -> None:
        self.thread.start()

    def _progress(self, frame: int, index: int, count: int, fraction: float) -> None:
        now = time.monotonic()
        if fraction < 1.0 and now - self._last < 0.1:
            return
        self._last = now
        self.publish({"type": "file", "state": "running", "command": self.command, "frame": frame,
                      "index": index, "count": count, "fraction": fraction})

    def _run(self) -> None:
        message: dict[str, Any] = {"type": "file", "command": self.command}
        try:
            if self.kind == "flipbook":
                report = core.render_flipbook(self.scene, self.output, frames=self.frames, threads=self.threads,
                                              progress=self._progress, cancel=self.cancel)
                outputs = [self.output, Path(report["layout"])]
                message.update(state="done", rendered=report["frames"], skipped=0, failed=0)
            else:
                report = core.render_to_file(self.scene, self.output, frames=self.frames, threads=self.threads,
                                             alpha=self.alpha, skip_existing=self.skip_existing,
                                             progress=self._progress, cancel=self.cancel)
                outputs = [Path(f["output"]) for f in report["frames"] if f["status"] == "rendered"]
                failed = [f"frame {f['frame']}: {f['error']}" for f in report["frames"] if f["status"] == "failed"]
                message.update(state="failed" if failed else "done", rendered=report["rendered"],
                               skipped=report["skipped"], failed=report["failed"], errors=failed)
            message.update(seconds=report["seconds"], warnings=report["warnings"],
                           outputs=[str(Path(o).relative_to(self.folder)) for o in outputs])
        except core.Cancelled:
            message.update(state="cancelled")
        except (core.SceneError, ValueError, MemoryError, OSError, RuntimeError) as e:
            message.update(state="failed", errors=[str(e)])
        self.finished.set()
        self.publish(message)


class Server:
    """The page, its WebSocket and the security rules around them."""

    def __init__(self, scene_path: Path, host: str = "127.0.0.1", port: int = 8000, token: str | None = None,
                 threads: int = 0, max_camera_samples: float = MAX_CAMERA_SAMPLES):
        self.document = SceneDocument(scene_path)
        self.threads = threads
        self.max_camera_samples = max_camera_samples
        self.file_render: FileRender | None = None
        self.host, self.port = host, port
        self.token = token or secrets.token_urlsafe(24)
        self.frame: float | None = None
        self.clients: set[WebSocket] = set()
        self.refused: list[str] = []  # why each refused request was refused, newest last
        self.loop: asyncio.AbstractEventLoop | None = None
        self.lock = threading.Lock()
        self.renderer = ProgressiveRenderer(self.document.folder, self._publish_from_thread, threads,
                                            self.document.path.name)
        self.app = Starlette(routes=[
            Route("/", self.page),
            Route("/app.js", self.static_file),
            Route("/style.css", self.static_file),
            Route("/keys", self.keys),
            WebSocketRoute("/ws", self.websocket),
        ], lifespan=self._lifespan)

    @contextlib.asynccontextmanager
    async def _lifespan(self, app):
        self.loop = asyncio.get_running_loop()
        yield
        if self.file_render:
            self.file_render.cancel.set()
            self.file_render.thread.join(timeout=5)
        self.renderer.close()

    @property
    def url(self) -> str:
        return f"http://{self.host}:{self.port}/?token={self.token}"

    def _allowed_hosts(self) -> set[str]:
        names = {self.host, "localhost", "127.0.0.1"} if self.host in ("127.0.0.1", "localhost") else {self.host}
        return {f"{n}:{self.port}" for n in names}

    def refusal(self, headers, query) -> str | None:
        """Why a request is refused, or None: a wrong or missing token, another host (DNS
        rebinding) or another origin."""
        token = query.get("token", "")
        if not secrets.compare_digest(token.encode(), self.token.encode()):
            return "a missing or wrong token: open the URL that pyroclast serve printed"
        if headers.get("host") not in self._allowed_hosts():
            return f"host {headers.get('host')!r} is not this server's"
        origin = headers.get("origin")
        if origin is not None and origin.removeprefix("http://") not in self._allowed_hosts():
            return f"origin {origin!r} is not this page's"
        return None

    def _guard(self, request: Request) -> Response | None:
        why = self.refusal(request.headers, request.query_params)
        if why:
            self.refused.append(why)
        return Response(f"refused: {why}\n", status_code=403, media_type="text/plain") if why else None

    async def page(self, request: Request) -> Response:
        if refused := self._guard(request):
            return refused
        html = (STATIC / "index.html").read_text(encoding="utf-8")
        return HTMLResponse(html.replace("{{token}}", self.token).replace("{{file}}", self.document.path.name))

    async def static_file(self, request: Request) -> Response:
        if refused := self._guard(request):
            return refused
        name = request.url.path.lstrip("/")
        media = "text/javascript" if name.endswith(".js") else "text/css"
        return Response((STATIC / name).read_text(encoding="utf-8"), media_type=media)

    async def keys(self, request: Request) -> Response:
        if refused := self._guard(request):
            return refused
        # JSON has no infinity: an open end of a range is null.
        table = [dict(k, range=[x if abs(x) != float("inf") else None for x in k["range"][:2]] + list(k["range"][2:]))
                 for k in core.scene_keys()]
        return JSONResponse(table)

    def _publish_from_thread(self, message: dict) -> None:
        if self.loop is not None:
            asyncio.run_coroutine_threadsafe(self._broadcast(message), self.loop)

    async def _broadcast(self, message: dict) -> None:
        text = json.dumps(message)
        for ws in list(self.clients):
            try:
                await ws.send_text(text)
            except Exception:
                self.clients.discard(ws)

    async def _send_state(self, generation: int | None = None) -> None:
        state = self.document.state()
        state["frame"] = self.frame
        state["generation"] = generation
        await self._broadcast(state)

    def _rerender(self) -> int:
        return self.renderer.request(self.document.text, self.frame)

    async def websocket(self, ws: WebSocket) -> None:
        why = self.refusal(ws.headers, ws.query_params)
        if why is None and ws.headers.get("origin") is None:
            why = "no origin: connect from the page"
        if why:
            self.refused.append(why)
            await ws.close(code=1008, reason=why[:120])
            return
        self.loop = asyncio.get_running_loop()
        await ws.accept()
        self.clients.add(ws)
        await self._send_state(self._rerender())
        try:
            while True:
                message = json.loads(await ws.receive_text())
                await self.handle(message)
        except WebSocketDisconnect:
            pass
        finally:
            self.clients.discard(ws)

    async def handle(self, message: dict) -> None:
        """Carries out one request of the page, then sends the new state and renders it."""
        op = message.get("op")
        doc = self.document
        render = True
        try:
            with self.lock:
                before = doc.snapshot()
                if op == "set":
                    doc.set([(c[0], c[1]) for c in message["changes"]])
                elif op == "add":
                    doc.add(message["table"])
                elif op == "duplicate":
                    doc.duplicate(message["table"], int(message["index"]))
                elif op == "delete":
                    doc.delete(message["table"], int(message["index"]))
                elif op == "undo":
                    doc.undo()
                elif op == "redo":
                    doc.redo()
                elif op == "frame":
                    self.frame = float(message["frame"])
                elif op == "save":
                    doc.save()
                    render = False
                elif op == "overlay":
                    await self._send_overlay()
                    return
                elif op == "render_file":
                    self._start_file_render(message)
                    return
                elif op == "cancel_file":
                    if self.file_render:
                        self.file_render.cancel.set()
                    return
                else:
                    raise EditError(f"unknown request {op!r}")
                if op in ("add", "duplicate") or (op == "set" and any(
                        str(c[0]).split(".")[0] in BOUNDED_TABLES for c in message["changes"])):
                    self._bounded(before)
        except (EditError, KeyError, TypeError, ValueError) as e:
            # A refused file render is said beside its form; any other refusal in the messages.
            if op == "render_file":
                await self._broadcast({"type": "file", "state": "refused", "errors": [str(e)], "command": None})
            else:
                await self._broadcast({"type": "error", "message": str(e)})
            return
        # The render first: its first pass is under way while the state goes out.
        await self._send_state(self._rerender() if render else None)

    def _bounded(self, before: tuple) -> None:
        """Takes back an edit whose render would be too large (check_bounds), raising EditError."""
        try:
            scene = self.document.scene()
        except (core.SceneError, ValueError):
            return  # the page shows what is wrong; nothing renders
        try:
            check_bounds(scene, self.frame, self.max_camera_samples)
        except EditError:
            self.document.restore(before)
            raise

    def _start_file_render(self, message: dict) -> None:
        if self.file_render and not self.file_render.finished.is_set():
            raise EditError("render to file: a render is under way; cancel it first")
        try:
            job = FileRender(self.document, message, self._publish_from_thread, self.threads, self.max_camera_samples)
        except core.SceneError as e:
            raise EditError(f"render to file: {e}") from None
        self.file_render = job
        job.start()

    async def _send_overlay(self) -> None:
        """The layout preview of `pyroclast preview`, for the page to lay over the render."""
        try:
            scene = self.document.scene()
            rgba = await asyncio.to_thread(scene.preview, self.frame)
            data = self.renderer.png(rgba)
        except (core.SceneError, ValueError, MemoryError) as e:
            await self._broadcast({"type": "error", "message": str(e)})
            return
        await self._broadcast({"type": "overlay", "png": base64.b64encode(data).decode("ascii")})


class Running:
    """A server listening on a thread of its own (for scripts and tests): `url`, `stop()`."""

    def __init__(self, scene: Path, host: str = "127.0.0.1", port: int = 0, threads: int = 0,
                 max_camera_samples: float = MAX_CAMERA_SAMPLES):
        import socket

        import uvicorn

        self.sock = socket.socket(socket.AF_INET6 if ":" in host else socket.AF_INET)
        self.sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.sock.bind((host, port))
        self.port = self.sock.getsockname()[1]
        self.server = Server(scene, host, self.port, threads=threads, max_camera_samples=max_camera_samples)
        self.url = self.server.url
        self._uvicorn = uvicorn.Server(uvicorn.Config(self.server.app, log_level="warning"))
        self._thread = threading.Thread(target=self._uvicorn.run, kwargs={"sockets": [self.sock]}, daemon=True)

    def start(self) -> "Running":
        self._thread.start()
        while not self._uvicorn.started and self._thread.is_alive():
            time.sleep(0.01)
        return self

    def run(self) -> None:
        """Serves on this thread until interrupted."""
        self._uvicorn.run(sockets=[self.sock])

    def stop(self) -> None:
        self._uvicorn.should_exit = True
        self._thread.join(timeout=10)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="pyroclast serve", description=__doc__.split("\n\n")[0])
    parser.add_argument("scene", type=Path, help="the scene file to view and edit")
    parser.add_argument("--port", type=int, default=8000, help="TCP port (default 8000; 0 picks a free one)")
    parser.add_argument("--host", default="127.0.0.1",
                        help="address to listen on (default 127.0.0.1; another exposes the scene folder to that network)")
    parser.add_argument("--open", action="store_true", help="open the page in a browser")
    parser.add_argument("--threads", type=int, default=0, help="render threads (0: every core)")
    parser.add_argument("--max-samples", type=float, default=MAX_CAMERA_SAMPLES,
                        help=f"refuse edits whose render would take more camera samples (default {MAX_CAMERA_SAMPLES:g})")
    args = parser.parse_args(argv)
    if not args.max_samples > 0:
        print(f"pyroclast: error: --max-samples: must be > 0, got {args.max_samples:g}", file=sys.stderr)
        return 2
    if not args.scene.is_file():
        print(f"pyroclast: error: {args.scene}: cannot read scene file: no such file", file=sys.stderr)
        return 2
    if not 0 <= args.port <= 65535:
        print(f"pyroclast: error: --port: must be in [0, 65535], got {args.port}", file=sys.stderr)
        return 2
    try:
        import uvicorn
    except ImportError:
        print("pyroclast: error: pyroclast serve needs uvicorn: pip install uvicorn starlette tomlkit", file=sys.stderr)
        return 2
    if args.host not in ("127.0.0.1", "localhost"):
        print(f"pyroclast: warning: listening on {args.host}: anyone who can reach it and has the token can edit "
              f"{args.scene} and read the files of its folder", file=sys.stderr)
    try:
        running = Running(args.scene, args.host, args.port, threads=args.threads, max_camera_samples=args.max_samples)
    except OSError as e:
        print(f"pyroclast: error: cannot listen on {args.host}:{args.port}: {e.strerror}", file=sys.stderr)
        return 2
    print(f"pyroclast serve: {args.scene} at {running.url}", flush=True)
    if args.open:
        webbrowser.open(running.url)
    running.run()
    return 0


if __name__ == "__main__":
    sys.exit(main())
