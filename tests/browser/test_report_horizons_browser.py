"""The horizon selector in a real browser (headless Chromium through Playwright, as in
test_report_browser.py, whose browser fixture and skip rules this module shares): the report of
an agent with manoeuvre heads opens on its default horizon, and choosing another with the
keyboard or the mouse switches the decision panel, its uncertain marks, the sentences and the
DRX of the selected segment to what `xrlflight explain --horizon` gives.
"""

import json
import re

import pytest
from test_report_browser import (  # noqa: F401 (browser_context: a fixture)
    LOAD_TIMEOUT_MS,
    browser_context,
    by_id,
    cursor_step,
    drx_shown,
)

from xrlflight.explain.sentences import format_signed
from xrlflight.viewer.horizons import unpack


def run_cli(argv, capsys):
    from xrlflight.cli import main

    capsys.readouterr()
    rc = main(argv)
    out = capsys.readouterr()
    assert rc == 0, out.err
    return out.out


@pytest.fixture(scope="module")
def report(manoeuvre_agent_path, tmp_path_factory):
    from xrlflight.cli import main

    out = tmp_path_factory.mktemp("browser-horizons") / "report.html"
    assert main(["report", "--agent", str(manoeuvre_agent_path), "--reference", "scenario-2",
                 "--out", str(out), "--verify-mode", "realised"]) == 0
    return out


@pytest.fixture(scope="module")
def page(browser_context, report):  # noqa: F811
    pg = browser_context.new_page()
    pg.set_default_timeout(30_000)
    outside, errors = [], []

    def guard(route):
        if route.request.url.startswith(("file:", "data:", "blob:")):
            route.continue_()
        else:
            outside.append(route.request.url)
            route.abort()

    pg.route("**/*", guard)
    pg.on("pageerror", lambda e: errors.append(str(e)))
    pg.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    pg.goto(report.as_uri())
    pg.wait_for_selector("body[data-ready='1']", timeout=LOAD_TIMEOUT_MS)
    assert pg.get_attribute("body", "data-charts") == "1", pg.text_content("#banner")
    yield pg
    assert not outside, f"the page asked the network for {outside}"
    assert not errors, errors
    pg.close()


def explained(agent_path, horizon, at, capsys, segments="15-20.5"):
    return json.loads(run_cli(
        ["explain", "--agent", str(agent_path), "--reference", "scenario-2", "--at", at,
         "--segments", segments, "--horizon", horizon, "--verify-mode", "realised", "--json"],
        capsys))


def select_segment(page, a="15", b="20.5"):
    by_id(page, "seg-start").fill(a)
    by_id(page, "seg-end").fill(b)
    by_id(page, "seg-apply").click()


def go_to(page, step: int):
    page.locator("h1").click()  # focus the page, not a control
    page.keyboard.press("Home")
    for _ in range(step // 20):
        page.keyboard.press("Shift+ArrowRight")  # one second
    for _ in range(step % 20):
        page.keyboard.press("ArrowRight")
    assert cursor_step(page) == step


def assert_page_shows(page, rep):
    """The header and the decision panel show the explain report's horizon and instant."""
    inst = rep["instants"][0]
    assert page.get_attribute("body", "data-horizon") == rep["horizon"]["key"]
    assert by_id(page, "horizon-name").text_content() == rep["horizon"]["name"]
    assert by_id(page, "horizon-select").input_value() == rep["horizon"]["key"]
    assert cursor_step(page) == inst["step"]
    for a, row in enumerate(inst["q"]):
        for c, value in enumerate(row):
            assert float(by_id(page, f"q-{a}-{c}").get_attribute("data-value")) == value
    for cmp in inst["comparisons"]:
        vs = cmp["vs_action"]
        card = page.locator(f"[data-testid='comparison'][data-vs='{vs}']")
        assert card.is_visible()
        for i, value in enumerate(cmp["rdx"]):
            cell = by_id(page, f"rdx-{vs}-{i}")
            assert float(cell.get_attribute("data-value")) == value
            assert cell.text_content() == format_signed(value)
            assert float(by_id(page, f"rdx-real-{vs}-{i}").get_attribute("data-value")) == (
                cmp["rdx_realised"][i])
            row = by_id(page, f"rdx-row-{vs}-{i}")
            unresolved = rep["q_names"][i] in cmp["unresolved"]
            assert ("unresolved" in (row.get_attribute("class") or "")) == unresolved
        assert by_id(page, f"sentence-{vs}").text_content() == cmp["sentence"]
        assert by_id(page, f"alarm-{vs}").is_visible() == cmp["alarm"]
        assert by_id(page, f"uncertain-{vs}").is_visible() == cmp["uncertain"]
        assert card.get_attribute("data-uncertain") == ("1" if cmp["uncertain"] else "0")
        assert by_id(page, f"uncertain-note-{vs}").is_visible() == bool(
            cmp["uncertain"] or cmp["unresolved"])
        assert by_id(page, f"msx-plus-{vs}").text_content() == (
            ", ".join(cmp["msx_plus"]) or "none")
    seg = rep["segments"][0]
    assert drx_shown(page, rep["q_names"]) == seg["counts"]
    assert int(by_id(page, "drx-comparisons").text_content()) == seg["n_comparisons"]
    assert int(by_id(page, "drx-alarms").text_content()) == seg["n_alarms"]


def first_uncertain_step(report, key: str) -> int:
    html = report.read_text(encoding="utf-8")
    packed = re.search(r'id="horizons-gz">(.*?)</script>', html, re.S).group(1)
    data = json.loads(re.search(r'id="report-data">(.*?)</script>', html, re.S).group(1))
    steps = ({data["horizon"]["key"]: data} | unpack(packed))[key]["steps"]
    return next(k for k, st in enumerate(steps) if any(c.get("u") for c in st["c"]))


def test_the_page_opens_on_the_agents_default_horizon(page):
    select = by_id(page, "horizon-select")
    assert select.is_visible()
    options = select.locator("option")
    assert [options.nth(i).get_attribute("value") for i in range(options.count())] == [
        "step", "0.25", "0.5"]
    assert all(options.nth(i).is_enabled() for i in range(options.count()))  # all unpacked
    assert page.get_attribute("body", "data-horizon") == "0.5"
    assert by_id(page, "horizon-name").text_content() == "0.5 s"


def test_the_keyboard_and_the_mouse_switch_every_panel(page, manoeuvre_agent_path, capsys):
    go_to(page, 412)
    select_segment(page)
    assert_page_shows(page, explained(manoeuvre_agent_path, "0.5", "20.6", capsys))
    by_id(page, "horizon-select").focus()
    page.keyboard.press("ArrowUp")  # the previous entry: 0.25 s
    assert_page_shows(page, explained(manoeuvre_agent_path, "0.25", "20.6", capsys))
    by_id(page, "horizon-select").select_option("step")
    assert_page_shows(page, explained(manoeuvre_agent_path, "step", "20.6", capsys))
    assert page.get_attribute("body", "data-drx-mismatch") is None
    by_id(page, "horizon-select").select_option("0.5")
    assert page.get_attribute("body", "data-horizon") == "0.5"


def test_an_uncertain_comparison_is_greyed_with_a_note(page, report, manoeuvre_agent_path,
                                                       capsys):
    step = first_uncertain_step(report, "0.25")
    by_id(page, "horizon-select").select_option("0.25")
    go_to(page, step)
    select_segment(page)
    rep = explained(manoeuvre_agent_path, "0.25", f"{step * 0.05:.2f}", capsys)
    assert any(cmp["uncertain"] for cmp in rep["instants"][0]["comparisons"])
    assert_page_shows(page, rep)
    for cmp in rep["instants"][0]["comparisons"]:
        if cmp["uncertain"]:
            note = by_id(page, f"uncertain-note-{cmp['vs_action']}").text_content()
            assert "within the agent's own uncertainty" in note
            assert "no reason is stated" in cmp["sentence"]
    line = by_id(page, "horizon-line")
    assert int(line.get_attribute("data-uncertain")) > 0
    strips = "() => document.getElementById('ts-plot').data.map((t) => t.name)"
    page.wait_for_function(f"({strips})().includes('uncertain')", timeout=10_000)
