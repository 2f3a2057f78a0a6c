"""pyroclast serve: the scene document's edits, the server's refusals, and the page in a real
browser (Playwright driving Debian's chromium)."""

import asyncio
import base64
import difflib
import functools
import http.server
import json
import os
import shutil
import subprocess
import sys
import threading
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pytest

import pyroclast
from pyroclast import serve

REPO = Path(__file__).resolve().parents[2]
DEMO = REPO / "scenes" / "demo.toml"
CHROMIUM = os.environ.get("PYROCLAST_CHROMIUM", "/usr/bin/chromium")


@pytest.fixture
def demo(tmp_path):
    path = tmp_path / "demo.toml"
    shutil.copy(DEMO, path)
    return path


def changed_lines(before: str, after: str) -> list[str]:
    return [l for l in difflib.ndiff(before.splitlines(), after.splitlines()) if l[:1] in "+-"]


def test_an_edit_changes_only_its_value_and_keeps_the_comments(demo):
    before = demo.read_text()
    doc = serve.SceneDocument(demo)
    doc.set([("puff.1.radius", 1.4), ("march.step", 0.01)])
    doc.save()
    after = demo.read_text()
    assert changed_lines(before, after) == [
        "- step = 0.02          # Δs along camera rays, world units",
        "+ step = 0.01          # Δs along camera rays, world units",
        "- radius = 1.0",
        "+ radius = 1.4",
    ]
    assert pyroclast.Scene.load(demo).puffs[0].radius == 1.4
    assert not [p for p in demo.parent.iterdir() if p.name != "demo.toml"], "no temporary file left"


def test_undo_redo_add_duplicate_and_delete(demo):
    doc = serve.SceneDocument(demo)
    original = doc.text
    doc.add("puff")
    doc.duplicate("light", 1)
    scene = doc.scene()
    assert len(scene.puffs) == 4 and len(scene.lights) == 3
    assert scene.lights[2].position == scene.lights[0].position
    doc.delete("puff", 1)
    assert len(doc.scene().puffs) == 3
    doc.undo()
    doc.undo()
    doc.undo()
    assert doc.text == original and not doc.dirty
    doc.redo()
    assert len(doc.scene().puffs) == 4
    # A slider's drag is one step of undo.
    doc.set([("puff.2.radius", 1.0)])
    doc.set([("puff.2.radius", 1.1)])
    doc.undo()
    assert doc.scene().puffs[1].radius == 1.2


def test_bad_edits_are_refused_and_leave_the_document(demo):
    doc = serve.SceneDocument(demo)
    original = doc.text
    cases = [
        (("puff.9.radius", 1), "no such entry"),
        (("puff.1.raduis", 1), "no such key"),
        (("march.lighting", "glowing"), "expected one of emissive, lit"),
        (("camera.position", [1, 2]), "expected 3 numbers"),
        (("image.width", 1.5), "expected an integer"),
    ]
    for change, message in cases:
        with pytest.raises(serve.EditError, match=message):
            doc.set([("puff.1.radius", 2.0), change])
        assert doc.text == original, change
    # A value the format refuses is the scene's error, where a file's would be.
    doc.set([("puff.1.radius", -1)])
    assert "demo.toml:29:10: [[puff]] 1 radius: must be > 0" in doc.state()["error"]


def test_files_outside_the_scene_folder_are_refused(demo):
    doc = serve.SceneDocument(demo)
    doc.set([("format", 4)])
    doc.doc.add("points", serve.tomlkit.aot())
    doc.doc["points"].append({"file": "p.csv"})
    for outside in ["../p.csv", "/etc/passwd", "sub/../../p.csv"]:
        with pytest.raises(serve.EditError, match="outside the scene's folder"):
            doc.set([("points.1.file", outside)])
    doc.set([("points.1.file", "sub/p.csv")])
    # A scene file that names one outside is shown its error, and not rendered.
    doc.doc["points"][0]["file"] = "../p.csv"
    assert "outside the scene's folder" in doc.state()["error"]


@pytest.fixture
def running(demo):
    r = serve.Running(demo).start()
    r.base = f"http://127.0.0.1:{r.port}"
    yield r
    r.stop()


def http_status(url: str, headers: dict | None = None) -> int:
    try:
        with urllib.request.urlopen(urllib.request.Request(url, headers=headers or {})) as response:
            return response.status
    except urllib.error.HTTPError as e:
        return e.code


def test_requests_without_the_token_or_from_elsewhere_are_refused(running):
    token = running.server.token
    assert http_status(f"{running.base}/?token={token}") == 200
    assert http_status(f"{running.base}/") == 403
    assert http_status(f"{running.base}/?token=guess") == 403
    assert http_status(f"{running.base}/keys?token=guess") == 403
    assert http_status(f"{running.base}/app.js") == 403
    assert http_status(f"{running.base}/?token={token}", {"Origin": "http://evil.example"}) == 403
    assert http_status(f"{running.base}/?token={token}", {"Host": "evil.example"}) == 403
    assert http_status(f"{running.base}/../demo.toml?token={token}") == 404

    import websockets

    async def refused(url, origin):
        try:
            async with websockets.connect(url, origin=origin) as ws:
                await ws.recv()
        except websockets.ConnectionClosed as e:
            return e.rcvd.code
        except websockets.InvalidStatus as e:
            return e.response.status_code
        return None

    ws = f"ws://127.0.0.1:{running.port}/ws"
    assert asyncio.run(refused(f"{ws}?token={token}", "http://evil.example")) in (1008, 403)
    assert asyncio.run(refused(f"{ws}?token=guess", running.base)) in (1008, 403)


def test_the_websocket_renders_passes_and_saves(running, demo):
    import websockets

    async def session():
        async with websockets.connect(f"ws://127.0.0.1:{running.port}/ws?token={running.server.token}",
                                      origin=running.base, max_size=2**26) as ws:
            async def until(kind, **want):
                while True:
                    m = json.loads(await ws.recv())
                    if m["type"] == kind and all(m.get(k) == v for k, v in want.items()):
                        return m

            state = await until("state")
            assert state["values"]["image"]["width"] == 640 and not state["dirty"]
            first = await until("image", **{"pass": 1})
            assert (first["width"], first["height"]) == (80, 45)
            await until("image", **{"pass": first["passes"]})
            await ws.send(json.dumps({"op": "set", "changes": [["puff.1.radius", 1.3]]}))
            state = await until("state")
            assert state["dirty"] and state["values"]["puff"][0]["radius"] == 1.3
            last = await until("image")
            while last["pass"] != last["passes"]:
                last = await until("image")
            await ws.send(json.dumps({"op": "set", "changes": [["points.1.file", "../x.csv"]]}))
            error = await until("error")
            assert "no such entry" in error["message"]
            await ws.send(json.dumps({"op": "save"}))
            assert not (await until("state"))["dirty"]
            return last

    last = asyncio.run(session())
    assert "radius = 1.3" in demo.read_text()
    assert last["width"] == 640 and last["warnings"] == []


def test_edits_past_the_work_and_memory_bounds_are_refused(demo):
    server = serve.Server(demo, port=0, max_camera_samples=1e8)
    try:
        before = server.document.text
        asyncio.run(server.handle({"op": "set", "changes": [["image.width", 16000], ["image.height", 9000]]}))
        assert server.document.text == before and server.document.undo_stack == [], "taken back, history and all"
        with pytest.raises(serve.EditError, match=r"camera samples, more than the 1e\+08"):
            serve.check_bounds(pyroclast.Scene.load(demo, overrides=["image.width=6400", "image.height=3600"]), None, 1e8)
        # Memory: under an address-space limit of 8 GB (ulimit -v), whatever this machine has, a
        # 32768x32768 image (47 GB of pixels) is refused.
        probe = (
            "import resource, sys, pyroclast\n"
            "from pyroclast import serve\n"
            "resource.setrlimit(resource.RLIMIT_AS, (8 << 30, 8 << 30))\n"
            "scene = pyroclast.Scene.load(sys.argv[1], overrides=['image.width=32768', 'image.height=32768'])\n"
            "try:\n"
            "    serve.check_bounds(scene, None, 1e30)\n"
            "except serve.EditError as e:\n"
            "    print(e)\n"
        )
        out = subprocess.run([sys.executable, "-c", probe, str(demo)], capture_output=True, text=True, check=True)
        assert "GB of memory; the address-space limit (ulimit -v) leaves" in out.stdout, out.stdout + out.stderr
        serve.check_bounds(pyroclast.Scene.load(demo), None, 1e8)  # the demo itself: 1.1e7
    finally:
        server.renderer.close()


def test_render_to_file_over_the_websocket(running, demo):
    import websockets

    async def session():
        async with websockets.connect(f"ws://127.0.0.1:{running.port}/ws?token={running.server.token}",
                                      origin=running.base, max_size=2**26) as ws:
            async def file_message(*states):
                while True:
                    m = json.loads(await asyncio.wait_for(ws.recv(), 60))
                    if m["type"] == "file" and m["state"] in states:
                        return m

            await ws.send(json.dumps({"op": "set", "changes": [["image.width", 64], ["image.height", 36]]}))
            await ws.send(json.dumps({"op": "render_file", "output": "../outside.png"}))
            refused = await file_message("refused")
            await ws.send(json.dumps({"op": "render_file", "output": "missing/x.png"}))
            failed = await file_message("failed")
            await ws.send(json.dumps({"op": "render_file", "output": "small.exr"}))
            done = await file_message("done")
            return refused, failed, done

    refused, failed, done = asyncio.run(session())
    assert "outside the scene's folder" in refused["errors"][0]
    assert not (demo.parent.parent / "outside.png").exists()
    assert "does not exist" in failed["errors"][0]
    assert done["outputs"] == ["small.exr"] and done["command"] == "pyroclast render demo.toml -o small.exr"
    rgba, metadata = pyroclast.read_image(demo.parent / "small.exr")
    assert rgba.shape == (36, 64, 4), "the unsaved edit is rendered"
    assert "width = 64\n" in metadata["pyroclast:scene"]
    assert "width = 64\n" not in demo.read_text(), "and the file is not saved by it"


def test_the_page_shows_the_scenes_view_and_reads_no_config_outside(tmp_path):
    import websockets

    from test_pyroclast import OCIO_CONFIG, SMALL

    (tmp_path / "config.ocio").write_text(OCIO_CONFIG)
    scene = tmp_path / "s.toml"
    scene.write_text("format = 6\n" + SMALL.replace("[image]", '[image]\nocio_config = "config.ocio"\nexposure = 0.5'))
    running = serve.Running(scene).start()
    base = f"http://127.0.0.1:{running.port}"

    try:
        shown = None

        displays = None

        async def run():
            nonlocal shown, displays
            async with websockets.connect(f"ws://127.0.0.1:{running.port}/ws?token={running.server.token}",
                                          origin=base, max_size=2**26) as ws:
                while True:
                    m = json.loads(await ws.recv())
                    if m["type"] == "state" and displays is None:
                        displays = m["displays"]
                    if m["type"] == "image" and m["pass"] == m["passes"]:
                        shown = base64.b64decode(m["png"])
                        break
                await ws.send(json.dumps({"op": "set", "changes": [["image.ocio_config", "../config.ocio"]]}))
                while (m := json.loads(await ws.recv()))["type"] != "error":
                    pass
                return m

        error = asyncio.run(run())
    finally:
        running.stop()
    assert "outside the scene's folder" in error["message"]
    assert displays == {"sRGB": ["Gamma 2.2", "Raw"]}, "the view control's choices"
    cli = os.environ.get("PYROCLAST_CLI", str(REPO / "build" / "pyroclast"))
    subprocess.run([cli, "render", str(scene), "-o", str(tmp_path / "cli.png"), "-q"], check=True)
    page = png_pixels(shown, tmp_path / "page.png")
    np.testing.assert_array_equal(page, pyroclast.read_image(tmp_path / "cli.png")[0])
    assert pyroclast.read_image(tmp_path / "page.png")[1]["oiio:ColorSpace"] == "gamma22"


def png_pixels(data: bytes, path: Path) -> np.ndarray:
    path.write_bytes(data)
    rgba, _ = pyroclast.read_image(path)
    return rgba


@pytest.mark.skipif(not Path(CHROMIUM).exists(), reason="needs Debian's chromium (scripts/install-deps.sh)")
def test_the_page_in_a_browser(running, demo, tmp_path):
    from playwright.sync_api import sync_playwright

    shots = os.environ.get("PYROCLAST_SCREENSHOTS")
    with sync_playwright() as p:
        browser = p.chromium.launch(executable_path=CHROMIUM, args=["--no-sandbox"])
        page = browser.new_page(viewport={"width": 1280, "height": 720})
        page.goto(running.url)
        numbers = page.locator("#numbers")
        page.wait_for_function("document.querySelector('#numbers').dataset.done === 'true'", timeout=30000)
        if shots:  # the README's picture: the scene as it opens
            page.screenshot(path=str(Path(shots) / "serve.png"))
        before = page.locator("#render").get_attribute("src")
        generation = int(numbers.get_attribute("data-generation"))

        # Drag the first puff's radius slider to the right.
        slider = page.locator('.key[data-path="puff.1.radius"] input[type=range]')
        slider.scroll_into_view_if_needed()
        box = slider.bounding_box()
        page.mouse.move(box["x"] + box["width"] * 0.3, box["y"] + box["height"] / 2)
        page.mouse.down()
        page.mouse.move(box["x"] + box["width"] * 0.45, box["y"] + box["height"] / 2, steps=5)
        page.mouse.up()
        page.wait_for_function(
            f"+document.querySelector('#numbers').dataset.generation > {generation} && "
            "document.querySelector('#numbers').dataset.done === 'true'", timeout=30000)
        assert page.locator("#render").get_attribute("src") != before, "the image changed"
        assert "ms after the change" in numbers.text_content(), "the time is reported"
        radius = float(page.locator('.key[data-path="puff.1.radius"] input[type=number]').input_value())
        assert radius != 1.0

        # Orbit the camera: drag across the image.
        view = page.locator("#frame").bounding_box()
        cx, cy = view["x"] + view["width"] / 2, view["y"] + view["height"] / 2
        page.mouse.move(cx, cy)
        page.mouse.down()
        page.mouse.move(cx + 120, cy + 30, steps=8)
        page.mouse.up()
        page.wait_for_function(
            "document.querySelector('#status').textContent === 'unsaved changes' && "
            "+document.querySelector('.key[data-path=\"camera.position\"] input').value !== 0", timeout=10000)
        generation = int(numbers.get_attribute("data-generation"))
        page.wait_for_timeout(300)
        page.wait_for_function(
            f"document.querySelector('#numbers').dataset.done === 'true' && "
            f"+document.querySelector('#numbers').dataset.generation >= {generation}", timeout=30000)

        # Save, and the file renders on the command line as the page showed it.
        page.click("#save")
        page.wait_for_function("document.querySelector('#status').textContent === 'saved'", timeout=10000)
        page.wait_for_function("document.querySelector('#numbers').dataset.done === 'true'", timeout=30000)
        shown = page.locator("#render").get_attribute("src").split(",", 1)[1]

        # Render to file: a path outside the folder is refused, one inside is written.
        page.fill("#fileOutput", "../outside.png")
        page.click("#fileStart")
        page.wait_for_function("document.querySelector('#fileStatus').dataset.state === 'refused'", timeout=10000)
        assert "outside the scene's folder" in page.locator("#fileStatus").text_content()
        page.fill("#fileOutput", "page.png")
        page.click("#fileStart")
        page.wait_for_function("document.querySelector('#fileStatus').dataset.state === 'done'", timeout=60000)
        assert "pyroclast render demo.toml -o page.png" in page.locator("#fileStatus").text_content()
        if shots:  # the README's second picture: a file written from the page
            page.locator("#view").screenshot(path=str(Path(shots) / "serve_render_to_file.png"))

        # The refusals, as a browser meets them: no token, and a page of another origin that
        # knows the token.
        other = browser.new_page()
        response = other.goto(running.url.split("?")[0])
        assert response.status == 403 and "refused" in other.content()
        # Another origin: a page served from another port of this machine.
        site = tmp_path / "elsewhere"
        site.mkdir()
        (site / "index.html").write_text("<title>elsewhere</title>")
        handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
        elsewhere = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
        threading.Thread(target=elsewhere.serve_forever, daemon=True).start()
        other.goto(f"http://127.0.0.1:{elsewhere.server_address[1]}/index.html")
        code = other.evaluate("""url => new Promise(done => {
            const ws = new WebSocket(url);
            ws.onopen = () => done('open');
            ws.onclose = (e) => done(e.code);
        })""", f"ws://127.0.0.1:{running.port}/ws?token={running.server.token}")
        elsewhere.shutdown()
        assert code != "open"
        assert running.server.refused[-1] == f"origin 'http://127.0.0.1:{elsewhere.server_address[1]}' is not this page's"
        browser.close()

    saved = pyroclast.Scene.load(demo)
    assert saved.puffs[0].radius == pytest.approx(radius)
    assert saved.camera.position != (0.0, 0.6, 8.0), "the orbit was saved"
    assert "# key: warm, high on the right" in demo.read_text(), "comments kept"
    cli = os.environ.get("PYROCLAST_CLI", str(REPO / "build" / "pyroclast"))
    out = tmp_path / "cli.png"
    subprocess.run([cli, "render", str(demo), "-o", str(out), "-q"], check=True)
    assert (demo.parent / "page.png").read_bytes() == out.read_bytes(), "the page's file is the command line's"
    assert not (demo.parent.parent / "outside.png").exists()
    np.testing.assert_array_equal(png_pixels(base64.b64decode(shown), tmp_path / "page.png"),
                                  pyroclast.read_image(out)[0])
