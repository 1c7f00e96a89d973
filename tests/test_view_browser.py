"""The viewer page in a real headless Chromium: a live `namo-bt run --view` mission (PyBullet backend),
the recorded run directory it leaves, and a live mission followed over Zenoh by `namo-bt view ENDPOINT`.

Skipped with a one-line reason when Chromium is not installed (``apt-get install chromium``).
Set ``NAMO_BT_FIGURES=DIR`` to keep the screenshots (the README's pictures come from here).
"""

from __future__ import annotations

import json
import os
import re
import shutil
import socket
import subprocess
import threading
import time
from pathlib import Path

import pytest
from browser import Browser, require_chromium
from mission_helpers import TINY, namo_bt
from view_helpers import namo_mission

from namo_bt.bt.snapshot import read_log, replay_states
from namo_bt.view.attach import LiveViewOptions, attach_live_views

STATUSES_JS = "JSON.stringify(Object.fromEntries([...document.querySelectorAll('#tree g.node')]" \
              ".map(g => [g.dataset.path, g.dataset.status])))"


def _statuses(browser: Browser) -> dict[str, str]:
    return json.loads(browser.eval(STATUSES_JS))


def _url_from(stream, pattern: str, proc: subprocess.Popen, timeout: float = 60.0) -> str:
    """Read ``stream`` until a line matches ``pattern``; the rest is drained in a thread."""
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        line = stream.readline()
        if not line:
            if proc.poll() is not None:
                break
            continue
        seen.append(line)
        m = re.search(pattern, line)
        if m:
            threading.Thread(target=stream.read, daemon=True).start()
            return m.group(1)
    raise AssertionError(f"no URL printed: {''.join(seen)}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _keep(browser: Browser, name: str, tmp_path: Path, clip_selector: str | None = None) -> Path:
    path = tmp_path / name
    if clip_selector is None:
        browser.screenshot(path)
    else:
        import base64

        rect = json.loads(browser.eval(f"(() => {{ const r = document.querySelector('{clip_selector}')"
                                       ".getBoundingClientRect(); return JSON.stringify({x: r.x + scrollX, "
                                       "y: r.y + scrollY, width: r.width, height: r.height}); })()"))
        data = browser.call("Page.captureScreenshot", format="png", captureBeyondViewport=True,
                            clip={**rect, "scale": 1})
        path.write_bytes(base64.b64decode(data["data"]))
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    keep = os.environ.get("NAMO_BT_FIGURES")
    if keep:
        shutil.copyfile(path, Path(keep) / name)
    return path


@pytest.fixture(scope="module")
def chromium():
    return require_chromium()


@pytest.fixture(scope="module")
def live_run(chromium, tmp_path_factory):
    """`namo-bt run TINY --view 0` watched by the browser from start to end; returns (samples, run dir)."""
    out = tmp_path_factory.mktemp("view-run")
    proc = namo_bt("run", str(TINY), "--view", "0", "--out", str(out), "--no-pictures", "-q")
    samples: list[dict] = []
    try:
        url = _url_from(proc.stderr, r"\[run\] viewer: (http://\S+)", proc)
        threading.Thread(target=proc.stdout.read, daemon=True).start()
        with Browser(chromium) as browser:
            browser.open(url)
            browser.wait_for("document.body.dataset.loaded === '1'", timeout=60)
            deadline = time.monotonic() + 120
            while time.monotonic() < deadline:
                sample = json.loads(browser.eval(
                    "JSON.stringify({root: document.getElementById('root-status').dataset.status, "
                    f"statuses: {STATUSES_JS}, "
                    "fill: Object.fromEntries([...document.querySelectorAll('#tree g.node')].map(g => "
                    "[g.dataset.name, getComputedStyle(g.querySelector('rect')).fill])), "
                    "active: [...document.querySelectorAll('#tree g.node.active')].map(g => g.dataset.name)})"))
                sample["statuses"] = json.loads(sample["statuses"])
                samples.append(sample)
                if sample.get("root") == "SUCCESS":
                    break
                time.sleep(0.1)
        assert proc.wait(timeout=120) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    return samples, out


def test_live_mission_colours_change_while_it_runs(live_run):
    samples, _ = live_run
    assert samples[-1]["root"] == "SUCCESS"
    assert any(s.get("root") == "RUNNING" for s in samples)
    push = [s["statuses"].get(next(p for p in s["statuses"] if p.endswith("/Push")), "") for s in samples]
    assert "RUNNING" in push and push[-1] == "SUCCESS"
    fills = {s["fill"]["Push"] for s in samples}
    assert len(fills) >= 2                                   # the node's colour changed on the page
    assert any("Push" in s["active"] for s in samples)       # highlighted as the running node


def test_recorded_run_loads_with_every_node_at_a_chosen_tick(live_run, chromium, tmp_path):
    _, out = live_run
    header, ticks = read_log(out / "tree.jsonl")
    states = list(replay_states(header, ticks))
    push_path = next(n["path"] for n in header["nodes"] if n["name"] == "Push")
    chosen = next(s for s in states if s.status[push_path] == "RUNNING")
    world = None
    for rec in ticks:
        world = rec.get("world", world)
        if rec["tick"] == chosen.tick:
            break
    proc = namo_bt("view", str(out), "--port", "0")
    try:
        url = _url_from(proc.stdout, r"at (http://\S+)", proc)
        with Browser(chromium, width=1500, height=1250) as browser:
            browser.open(f"{url}?at={chosen.tick}")
            browser.wait_for("document.body.dataset.complete === '1' && document.body.dataset.tick === "
                             f"'{chosen.tick}'", timeout=60)
            shown = _statuses(browser)
            assert len(shown) == len(header["nodes"]) + 1                 # every node, and the root
            assert {p: s for p, s in shown.items() if p} == chosen.status
            boxes = json.loads(browser.eval("JSON.stringify([...document.querySelectorAll('.box-live')].map(g => "
                                            "[g.dataset.box, +g.dataset.x, +g.dataset.y]))"))
            assert boxes and world is not None
            for box_id, x, y in boxes:
                assert (x, y) == pytest.approx(tuple(world["boxes"][box_id][:2]), abs=1e-3)
            robot = json.loads(browser.eval("JSON.stringify(document.querySelector('.robot-live').dataset)"))
            assert (float(robot["x"]), float(robot["y"])) == pytest.approx(tuple(world["robot"][:2]), abs=1e-3)
            assert browser.eval("document.querySelectorAll('#timeline li').length") >= 3
            _keep(browser, "viewer.png", tmp_path, "body")             # the whole page, timeline included
            _keep(browser, "viewer_map.png", tmp_path, "#map-panel")
            # scrub to the end: the whole tree succeeded
            browser.eval("const s = document.getElementById('scrubber'); s.value = s.max; "
                         "s.dispatchEvent(new Event('input'));")
            browser.wait_for("document.getElementById('root-status').dataset.status === 'SUCCESS'")
            final = _statuses(browser)
            assert {p: s for p, s in final.items() if p} == states[-1].status
            assert final[""] == "SUCCESS"
            # the door box ends at its final pose
            last_world = [r["world"] for r in ticks if "world" in r][-1]
            door = json.loads(browser.eval("JSON.stringify(document.querySelector('.box-live').dataset)"))
            assert float(door["x"]) == pytest.approx(last_world["boxes"][door["box"]][0], abs=1e-3)
    finally:
        proc.terminate()
        proc.wait(timeout=20)


def test_live_mission_over_zenoh_is_caught_up_and_followed(chromium):
    endpoint = f"tcp/127.0.0.1:{_free_port()}"
    views = attach_live_views(LiveViewOptions(listen=endpoint))
    viewer = None
    try:
        m = namo_mission(views.hooks, push_ticks=60)
        for _ in range(8):                         # the mission runs before any viewer exists
            m.executive.tick()
        viewer = namo_bt("view", endpoint, "--port", "0", "--timeout", "20")
        url = _url_from(viewer.stdout, r"at (http://\S+)", viewer)
        with Browser(chromium) as browser:
            browser.open(url)
            caught_up = int(browser.wait_for("document.body.dataset.tick", timeout=60))
            assert caught_up >= 8                  # from the tree/latest catch-up query
            seen = set()
            status = m.executive.status.value
            while status == "RUNNING":
                status = m.executive.tick().value
                time.sleep(0.02)                   # let the publisher's rate limit pass now and then
                seen.add(browser.eval("document.getElementById('root-status').dataset.status"))
            assert status == "SUCCESS"
            browser.wait_for("document.getElementById('root-status').dataset.status === 'SUCCESS'", timeout=20)
            assert "RUNNING" in seen
            assert int(browser.eval("document.body.dataset.tick")) == m.executive.ticks
            assert "live" in browser.eval("document.getElementById('source').textContent")
    finally:
        if viewer is not None:
            viewer.terminate()
            viewer.wait(timeout=20)
        views.close()
