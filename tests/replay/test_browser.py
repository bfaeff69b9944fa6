"""A replay page in a real browser (flapmav_env.replay.browser): Debian's chromium, headless,
WebGL through SwiftShader, opened from file:// with every other request aborted. Skips, with
the reason, only where chromium or Playwright is not installed (make build-all installs both
where it is root on Debian)."""

import io

import numpy as np
import pytest

from flapmav_env import replay
from flapmav_env.replay import browser
from flapmav_env.study.flight import fly

pytestmark = pytest.mark.skipif(browser.missing() is not None, reason=str(browser.missing()))

#: How far the drawn body may be from the history's position (m): the page's rounding is 0.1 mm.
TOLERANCE_M = 2e-4


@pytest.fixture(scope="module")
def flights():
    return [fly("mim", "square", duration_s=2.0), fly("scfm", "square", duration_s=2.0)]


@pytest.fixture(scope="module")
def opened(tmp_path_factory, flights):
    path = replay.write(tmp_path_factory.mktemp("replay") / "square.html", flights)
    with browser.open_page(path) as (page, errors):
        yield page, errors


def _slide_to(page, t):
    page.evaluate(
        "t => { const s = document.getElementById('slider'); s.value = t; s.dispatchEvent(new Event('input')); }", t
    )


def _drawn(page, i):
    return page.evaluate(
        "i => { const v = new THREE.Vector3(); window.replay.scene.getObjectByName('body-' + i).getWorldPosition(v); "
        "return [v.x, v.y, v.z]; }",
        i,
    )


def test_the_page_is_ready_offline_without_console_errors(opened):
    page, errors = opened
    assert page.evaluate("window.replayReady") is True
    assert page.evaluate("typeof THREE.OrbitControls") == "function"
    assert page.evaluate("THREE.REVISION") == "111"
    assert errors == []


def test_the_scene_holds_the_bodies_wings_and_paths(opened):
    page, _ = opened
    names = set(
        page.evaluate("(() => { const n = []; window.replay.scene.traverse(o => n.push(o.name)); return n; })()")
    )
    for i in (0, 1):
        for name in ("body", "wing-r", "wing-l", "reference", "reference-point", "trail", "stroke-arc"):
            assert f"{name}-{i}" in names, name
    assert "grid" in names


def test_the_slider_moves_each_vehicle_to_its_history_position(opened, flights):
    page, errors = opened
    for i, f in enumerate(flights):  # each at its own rows' times (SCFM's cycles vary in length)
        h = f.history
        for k in (0, 13, 37, len(h["t_s"]) - 1):
            t = float(h["t_s"][k])
            _slide_to(page, t)
            assert page.evaluate("window.replay.time") == pytest.approx(t)
            want = [h["x_m"][k], h["y_m"][k], h["z_m"][k]]
            assert _drawn(page, i) == pytest.approx(want, abs=TOLERANCE_M), (t, i)
    # between two rows the body is on the straight line between them
    h = flights[0].history
    t = float(h["t_s"][20] + h["t_s"][21]) / 2
    _slide_to(page, t)
    want = [(h[c][20] + h[c][21]) / 2 for c in ("x_m", "y_m", "z_m")]
    assert _drawn(page, 0) == pytest.approx(want, abs=TOLERANCE_M)
    assert page.inner_text("#clock") == f"{t:.3f} s"
    assert errors == []


def test_the_wings_flap_within_a_cycle(opened):
    page, _ = opened
    period = page.evaluate("2 * Math.PI / window.replay.data.runs[0].omega[10]")
    t0 = page.evaluate("window.replay.data.runs[0].t[10]")
    tips = []
    for j in range(8):  # eight instants of one cycle
        _slide_to(page, t0 + j * period / 8)
        wing = "window.replay.scene.getObjectByName('wing-r-0').geometry.attributes.position.array"
        tips.append(page.evaluate(f"Array.from({wing})"))
    tips = np.array(tips)
    assert len({tuple(np.round(p, 5)) for p in tips}) == 8, "a new wing pose at each of 8 samples of a cycle"
    assert np.ptp(tips[:, 3]) > 0.05, "the tip sweeps the stroke arc (body x, m)"


def test_play_advances_the_clock(opened):
    page, _ = opened
    _slide_to(page, 0.0)
    page.click("#play")
    page.wait_for_timeout(400)
    page.click("#play")
    assert 0 < page.evaluate("window.replay.time") < 0.4


def test_the_follow_mode_and_reset_view_move_the_camera(opened):
    page, errors = opened
    far = page.evaluate("window.replay.camera.position.toArray()")
    page.click("#follow")
    near = page.evaluate("window.replay.camera.position.distanceTo(window.replay.vehicles[0].group.position)")
    assert near < 0.6
    page.click("#follow")
    page.click("#reset")
    assert page.evaluate("window.replay.camera.position.toArray()") == pytest.approx(far)
    assert errors == []


def test_a_screenshot_is_not_blank(opened):
    from PIL import Image

    page, _ = opened
    _slide_to(page, 1.0)
    image = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("L"), dtype=float)
    assert image.std() > 10, f"pixel standard deviation {image.std():.1f}: the page looks blank"
    # the 3-D view itself (left of the plot, above the bar) holds the drawing, not only the HUD
    canvas = page.evaluate(
        "(() => { const c = window.replay.renderer.domElement; const g = c.getContext('webgl'); "
        "const px = new Uint8Array(4 * 64 * 64); g.readPixels(c.width / 2 - 32, c.height / 2 - 32, 64, 64, g.RGBA, g.UNSIGNED_BYTE, px); "
        "return Array.from(px); })()"
    )
    assert np.std(canvas) > 1, "WebGL drew something at the centre of the view"


def test_each_stroke_arc_spans_the_amplitude_about_beta_phi_and_holds_the_wing_tip(opened):
    page, _ = opened
    _slide_to(page, 1.0)
    got = page.evaluate(
        """(() => { const r = window.replay, ve = r.vehicles[0], v = ve.run.vehicle, k = ve.now.k, out = {};
        for (const side of ['r', 'l']) {
          const a = r.scene.getObjectByName(`stroke-arc-${side}-0`), p = a.geometry.attributes.position, ends = [];
          for (const j of [0, p.count - 1]) {
            const q = new THREE.Vector3(p.getX(j), p.getY(j), p.getZ(j)).applyMatrix4(a.matrix);
            ends.push(Math.atan2(q.x - v.root_m[0], Math.abs(q.y)));
          }
          const w = r.scene.getObjectByName(`wing-${side}-0`).geometry.attributes.position;
          const tip = Math.atan2(w.getX(1) - v.root_m[0], Math.abs(w.getY(1)));
          out[side] = { ends, tip };
        }
        out.bias = ve.run.bias[k]; out.amplitude = v.amplitude; return out; })()"""
    )
    b, a = got["bias"], got["amplitude"]
    assert abs(b) > 0.01, "a flight with a stroke bias, so that the test can tell the two arcs' turns apart"
    for side in ("r", "l"):
        assert got[side]["ends"] == pytest.approx([b - a, b + a], abs=1e-6), side
        assert b - a - 1e-4 <= got[side]["tip"] <= b + a + 1e-4, side  # the samples are rounded to 1e-4 rad
