"""The HTML report in a real browser: headless Chromium (Debian's `chromium`) driven by
Playwright. The cursor is moved to t = 20.6 s with the keyboard, by clicking the chart and by
dragging the cursor line; the page must show what `xrlflight explain --json` gives for that
step, and a selected segment the DRX counts of `xrlflight explain --segments`.

This test fails when the browser or Playwright is missing (CI installs both); set
XRLFLIGHT_SKIP_BROWSER=1 to skip it on a machine without them. Screenshots go to pytest's
tmp dir; with XRLFLIGHT_SCREENSHOTS=DIR they are also copied into DIR (docs/images for the
manual, see docs/viewer.md), and XRLFLIGHT_BROWSER_AGENT=PATH runs it on that agent instead of
the tiny test agent.
"""

import json
import os
import shutil
from pathlib import Path

import pytest

from xrlflight.explain.sentences import format_signed

CHROMIUM = Path(os.environ.get("XRLFLIGHT_CHROMIUM", "/usr/bin/chromium"))
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
]
# A loaded CI machine parses the 4.8 MB of plotly.js slowly.
LOAD_TIMEOUT_MS = 120_000


@pytest.fixture(scope="module")
def agent_path(request):
    """The tiny test agent, or the agent file named by XRLFLIGHT_BROWSER_AGENT (for the
    manual's screenshots)."""
    given = os.environ.get("XRLFLIGHT_BROWSER_AGENT")
    return Path(given) if given else request.getfixturevalue("tiny_agent_path")


def run_cli(argv, capsys):
    from xrlflight.cli import main

    capsys.readouterr()
    rc = main(argv)
    out = capsys.readouterr()
    assert rc == 0, out.err
    return out.out


@pytest.fixture(scope="module")
def report(agent_path, tmp_path_factory):
    from xrlflight.cli import main

    out = tmp_path_factory.mktemp("browser-report") / "report-scenario-2.html"
    assert (
        main(
            [
                "report",
                "--agent",
                str(agent_path),
                "--reference",
                "scenario-2",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    return out


@pytest.fixture(scope="module")
def browser_context(tmp_path_factory):
    if os.environ.get("XRLFLIGHT_SKIP_BROWSER") == "1":
        pytest.skip("XRLFLIGHT_SKIP_BROWSER=1")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.fail(
            "the browser test needs Playwright: pip install playwright "
            "(or set XRLFLIGHT_SKIP_BROWSER=1 to skip it)"
        )
    if not CHROMIUM.is_file():
        pytest.fail(
            f"the browser test needs Chromium at {CHROMIUM}: apt-get install -y "
            "chromium (or set XRLFLIGHT_SKIP_BROWSER=1 to skip it)"
        )
    profile = tmp_path_factory.mktemp("chromium-profile")
    with sync_playwright() as pw:
        ctx = pw.chromium.launch_persistent_context(
            str(profile),
            executable_path=str(CHROMIUM),
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1400, "height": 1000},
        )
        try:
            yield ctx
        finally:
            ctx.close()


@pytest.fixture(scope="module")
def page(browser_context, report):
    pg = browser_context.new_page()
    pg.set_default_timeout(30_000)
    outside, errors = [], []

    def guard(route):
        url = route.request.url
        if url.startswith(("file:", "data:", "blob:")):
            route.continue_()
        else:
            outside.append(url)
            route.abort()

    pg.route("**/*", guard)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.goto(report.as_uri())
    pg.wait_for_selector("body[data-ready='1']", timeout=LOAD_TIMEOUT_MS)
    assert pg.get_attribute("body", "data-charts") == "1", pg.text_content("#banner")
    pg.outside, pg.errors = outside, errors
    yield pg
    assert not outside, f"the page asked the network for {outside}"
    assert not errors, errors
    pg.close()


@pytest.fixture(scope="module")
def explained(agent_path):
    """`xrlflight explain --json` at 20.6 s and the DRX of 15-20.5 s."""
    import contextlib
    import io

    from xrlflight.cli import main

    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert (
            main(
                [
                    "explain",
                    "--agent",
                    str(agent_path),
                    "--reference",
                    "scenario-2",
                    "--at",
                    "20.6",
                    "--segments",
                    "15-20.5",
                    "--json",
                ]
            )
            == 0
        )
    return json.loads(buf.getvalue())


def by_id(page, name):
    return page.locator(f"[data-testid='{name}']")


def cursor_step(page) -> int:
    return int(by_id(page, "cursor-step").text_content())


def assert_page_shows(page, inst):
    """The decision panel shows the explain report's instant exactly."""
    assert float(by_id(page, "cursor-time").get_attribute("data-t")) == inst["t_s"]
    assert by_id(page, "cursor-time").text_content() == f"{inst['t_s']:.2f}"
    assert cursor_step(page) == inst["step"]
    assert by_id(page, "action-taken").text_content() == inst["greedy_action_name"]
    for a, row in enumerate(inst["q"]):
        for c, value in enumerate(row):
            assert float(by_id(page, f"q-{a}-{c}").get_attribute("data-value")) == value
    greedy = inst["greedy_action"]
    assert page.locator(f"[data-testid='comparison'][data-vs='{greedy}']").is_hidden()
    for cmp in inst["comparisons"]:
        vs = cmp["vs_action"]
        assert page.locator(f"[data-testid='comparison'][data-vs='{vs}']").is_visible()
        for i, value in enumerate(cmp["rdx"]):
            cell = by_id(page, f"rdx-{vs}-{i}")
            assert float(cell.get_attribute("data-value")) == value
            assert cell.text_content() == format_signed(value)
        assert by_id(page, f"sentence-{vs}").text_content() == cmp["sentence"]
        assert by_id(page, f"alarm-{vs}").is_visible() == cmp["alarm"]
        assert by_id(page, f"msx-plus-{vs}").text_content() == (
            ", ".join(cmp["msx_plus"]) or "none"
        )
        assert by_id(page, f"msx-minus-{vs}").text_content() == (
            ", ".join(cmp["msx_minus"]) or "none"
        )
        # Realised values sit beside the predicted ones.
        for i in range(len(cmp["rdx"])):
            assert by_id(page, f"rdx-real-{vs}-{i}").get_attribute("data-value")


def chart_point(page, t_s: float, axis: str = "yaxis2") -> tuple[float, float]:
    """Viewport coordinates of time t_s on the time history, halfway up one of its panels
    (the page scrolled to its top, where the chart is)."""
    page.evaluate("window.scrollTo(0, 0)")
    return tuple(
        page.evaluate(
            """([t, axis]) => {
            const gd = document.getElementById('ts-plot');
            const xa = gd._fullLayout.xaxis, ya = gd._fullLayout[axis];
            const r = gd.getBoundingClientRect();
            return [r.left + xa._offset + xa.l2p(t), r.top + ya._offset + ya._length / 2];
        }""",
            [t_s, axis],
        )
    )


def drx_shown(page, q_names) -> dict:
    return {
        name: int(by_id(page, f"drx-count-{i}").text_content()) for i, name in enumerate(q_names)
    }


def test_keyboard_moves_the_cursor_step_by_step(page, explained):
    inst = explained["instants"][0]
    page.locator("h1").click()  # focus the page, not a control
    page.keyboard.press("Home")
    assert cursor_step(page) == 0
    for _ in range(20):
        page.keyboard.press("Shift+ArrowRight")  # one second
    assert cursor_step(page) == 400
    for _ in range(13):
        page.keyboard.press("ArrowRight")  # one decision
    page.keyboard.press("ArrowLeft")
    assert cursor_step(page) == inst["step"] == 412
    assert_page_shows(page, inst)
    # On the focused slider an arrow moves one decision too (not two).
    by_id(page, "cursor-slider").focus()
    page.keyboard.press("ArrowRight")
    assert cursor_step(page) == 413
    page.keyboard.press("ArrowLeft")
    assert_page_shows(page, inst)


def test_clicking_the_chart_moves_the_cursor(page, explained):
    inst = explained["instants"][0]
    page.keyboard.press("Home")
    assert cursor_step(page) == 0
    x, y = chart_point(page, 20.6)
    page.mouse.move(x, y)
    page.wait_for_timeout(300)  # plotly computes the hover point on mouse move
    page.mouse.click(x, y)
    page.wait_for_function(
        "document.querySelector(\"[data-testid='cursor-step']\").textContent === '412'",
        timeout=10_000,
    )
    assert_page_shows(page, inst)


def test_dragging_the_cursor_line(page, explained):
    page.keyboard.press("Home")
    page.keyboard.press("PageDown")
    assert cursor_step(page) == 20
    box = by_id(page, "cursor-line").bounding_box()
    assert box and box["height"] > 300
    x0, y0 = box["x"] + box["width"] / 2, box["y"] + box["height"] / 2
    x1, _ = chart_point(page, 20.6)
    page.mouse.move(x0, y0)
    page.mouse.down()
    page.mouse.move((x0 + x1) / 2, y0, steps=5)
    page.mouse.move(x1, y0, steps=5)
    page.mouse.up()
    assert_page_shows(page, explained["instants"][0])


def test_typed_segment_shows_the_drx_of_explain(page, explained):
    seg = explained["segments"][0]
    by_id(page, "seg-start").fill("15")
    by_id(page, "seg-end").fill("20.5")
    by_id(page, "seg-apply").click()
    assert drx_shown(page, explained["q_names"]) == seg["counts"]
    assert int(by_id(page, "drx-comparisons").text_content()) == seg["n_comparisons"]
    assert int(by_id(page, "drx-alarms").text_content()) == seg["n_alarms"]
    assert int(by_id(page, "drx-steps").text_content()) == seg["steps"]
    assert by_id(page, "seg-error").text_content() == ""
    # A segment outside the flight is refused with the command's reason.
    by_id(page, "seg-end").fill("31")
    by_id(page, "seg-apply").click()
    assert "ends after the flight" in by_id(page, "seg-error").text_content()
    assert drx_shown(page, explained["q_names"]) == seg["counts"]


def test_segment_selected_on_the_chart(page, agent_path, capsys):
    x0, y = chart_point(page, 10.02, "yaxis")
    x1, _ = chart_point(page, 14.49, "yaxis")
    page.mouse.move(x0, y)
    page.mouse.down()
    page.mouse.move((x0 + x1) / 2, y, steps=8)
    page.mouse.move(x1, y, steps=8)
    page.mouse.up()
    rng = by_id(page, "drx-range")
    page.wait_for_function(
        "document.querySelector(\"[data-testid='drx-range']\").dataset.tStart === '10'",
        timeout=10_000,
    )
    a, b = float(rng.get_attribute("data-t-start")), float(rng.get_attribute("data-t-end"))
    assert (a, b) == (10.0, 14.5)  # snapped to the decision grid
    rep = json.loads(
        run_cli(
            [
                "explain",
                "--agent",
                str(agent_path),
                "--reference",
                "scenario-2",
                "--at",
                "12",
                "--segments",
                f"{a:g}-{b:g}",
                "--json",
            ],
            capsys,
        )
    )
    seg = rep["segments"][0]
    assert drx_shown(page, rep["q_names"]) == seg["counts"]
    assert int(by_id(page, "drx-comparisons").text_content()) == seg["n_comparisons"]


def test_preset_segment_buttons(page, agent_path, capsys):
    rep = json.loads(
        run_cli(
            [
                "explain",
                "--agent",
                str(agent_path),
                "--reference",
                "scenario-2",
                "--at",
                "12",
                "--segments",
                "0-4,4-15,15-20.5,20.5-25,25-30",
                "--json",
            ],
            capsys,
        )
    )
    for seg in rep["segments"]:
        by_id(page, f"preset-{seg['label']}").click()
        assert drx_shown(page, rep["q_names"]) == seg["counts"], seg["label"]
    assert page.get_attribute("body", "data-drx-mismatch") is None


def test_one_horizon_needs_no_selector(page):
    horizons = page.evaluate(
        "() => JSON.parse(document.getElementById('report-data').textContent).horizons.length")
    if horizons > 1:
        pytest.skip("an agent with manoeuvre heads: test_report_horizons_browser.py")
    assert by_id(page, "horizon-select").is_hidden()
    assert by_id(page, "horizon-name").text_content() == "one step (0.05 s)"
    assert page.get_attribute("body", "data-horizon") == "step"


def test_screenshot(page, explained, tmp_path):
    page.locator("h1").click()
    page.keyboard.press("Home")
    for _ in range(20):
        page.keyboard.press("Shift+ArrowRight")
    for _ in range(12):
        page.keyboard.press("ArrowRight")
    by_id(page, "preset-III").click()
    assert_page_shows(page, explained["instants"][0])
    page.wait_for_timeout(1500)  # let the charts catch up with the cursor
    shots = {
        "report-scenario-2.png": None,
        "report-scenario-2-flight.png": "#flight-section",
        "report-scenario-2-decision.png": "#decision-section",
    }
    for name, selector in shots.items():
        path = tmp_path / name
        if selector is None:
            page.screenshot(path=str(path), full_page=True)
        else:
            page.locator(selector).screenshot(path=str(path))
        assert path.stat().st_size > 30_000
    target = os.environ.get("XRLFLIGHT_SCREENSHOTS")
    if target:
        Path(target).mkdir(parents=True, exist_ok=True)
        for name in shots:
            shutil.copy(tmp_path / name, Path(target) / name)
