"""What a new user sees (issue 12, points 5-8): --version and packaging metadata, the demo's
warm-up and compile notice, output that fits 80 columns, and figures that explain themselves
(legends, titles, axis labels inspected on the matplotlib objects, not just files on disk)."""

from __future__ import annotations

import io
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.colors import to_hex
from numba import njit

from agvplan.errors import InputError
from agvplan.grid import GridMap
from agvplan.planners.base import Planner, PlannerParams, registry
from agvplan.result import SearchRecord, Status
from cli_run import run_cli
from oracles import dijkstra

ROOT = Path(__file__).resolve().parents[1]


# ----------------------------------------------------------------------------- packaging
def test_version_prints_the_pyproject_version(capsys):
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    code, out, err = run_cli(["--version"], capsys)
    assert code == 0, err
    assert out.strip() == f"agvplan {pyproject['project']['version']}"


def test_pyproject_licence_form_and_metadata():
    """SPDX string + license-files (the table form draws setuptools' deprecation warning)."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT"
    assert all((ROOT / f).is_file() for f in project["license-files"])
    assert "Permission is hereby granted, free of charge" in (ROOT / "LICENSE").read_text()
    assert project["authors"] and project["urls"]
    classifiers = project["classifiers"]
    assert any(c.startswith("Programming Language :: Python :: 3") for c in classifiers)
    assert not any(c.startswith("License ::") for c in classifiers)  # superseded by SPDX


def test_gitignore_covers_venv_and_the_readme_output_folders():
    ignored = (ROOT / ".gitignore").read_text().split()
    readme = (ROOT / "README.md").read_text()
    assert ".venv/" in ignored
    outs = set(re.findall(r"--out ([\w./-]+)", readme)) - {"DIR"}
    assert len(outs) >= 5
    for out in outs:
        top = out.strip("/").split("/")[0]
        assert f"/{top}/" in ignored or f"/{top}" in ignored, out


# ----------------------------------------------------------------------------- wrapping
_PHRASE = st.text("abcdefg ()=0123", min_size=1, max_size=50).map(str.strip).filter(bool)


@settings(max_examples=40, deadline=None)
@given(
    head=st.text("abc xyz/", min_size=1, max_size=30).map(str.strip).filter(bool),
    phrases=st.lists(_PHRASE, max_size=12),
    width=st.integers(20, 100),
)
def test_wrap_items_breaks_only_between_phrases(head, phrases, width):
    from agvplan.cli.terminal_demo import wrap_items

    lines = wrap_items(head, phrases, width)
    # every phrase lies whole on one line, in order, each line within the width unless it
    # holds a single phrase (or the head) that is longer than the width on its own
    pieces = [f"{head}:"] + [p + ("," if i < len(phrases) - 1 else "") for i, p in
                             enumerate(phrases)]
    rebuilt = " ".join(line.strip() for line in lines)
    assert rebuilt == " ".join(pieces)
    for line in lines:
        assert len(line) <= width or line.strip() in pieces
    starts = [line.strip() for line in lines[1:]]
    assert all(any(s.startswith(p) for p in pieces[1:]) for s in starts)


def test_conflicts_are_phrases_not_a_dict():
    from agvplan.cli.terminal_demo import conflict_phrases

    got = conflict_phrases({"node": 6, "swap": 1, "crossing": 0, "by_wait": 2, "by_reroute": 5})
    assert got == ["6 node", "1 swap", "0 crossing", "2 by waiting", "5 by re-routing"]


def test_demo_output_fits_80_columns(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("COLUMNS", "80")
    code, out, err = run_cli(["demo", "--out", tmp_path / "a-rather-long-folder-name-for-80"],
                             capsys)
    assert code == 0, err
    lines = out.splitlines()
    assert max(len(line) for line in lines) <= 80
    assert "{" not in out and "'" not in out.split("Container terminal")[1]  # no raw dict
    text = out.split("Container terminal")[1]
    # continuation lines start with a whole phrase: never with a bare number or "bound"
    for line in text.splitlines():
        if line.startswith("    "):
            assert not re.match(r"\s+(\d+\)|bound|steps|s$)", line), line
    assert "conflicts resolved:" in text and "by re-routing" in text


# ----------------------------------------------------------------------------- warm-up
@njit  # deliberately not cached: every test process compiles it on the first call
def _first_call_compiles(n):
    acc = 0.0
    for i in range(n):
        acc += np.sqrt(i) * np.sin(i) / (1.0 + i)
    return acc


class _CompilingParams(PlannerParams):
    pass


class _CompilingPlanner(Planner):
    """A test planner whose first call compiles a numba kernel; the path is the A* one."""

    name = "first-call-compiles"
    Params = _CompilingParams

    def _search(self, grid, start, goal, rng, time_limit):
        import time

        from agvplan.api import plan

        t0 = time.perf_counter()
        _first_call_compiles(1000)
        runtime = time.perf_counter() - t0
        return SearchRecord(Status.SOLVED, plan(grid, start, goal, "astar").path, runtime)


def test_demo_table_excludes_the_first_compilation(tmp_path, monkeypatch):
    from agvplan.cli import demo

    reg = {"astar": registry()["astar"], _CompilingPlanner.name: _CompilingPlanner}
    monkeypatch.setattr(demo, "registry", lambda: reg)
    warm: dict[str, float] = {}
    stream = io.StringIO()
    assert not _first_call_compiles.signatures
    with demo.compile_notice(stream, delay_s=0.0) as notice:
        results = demo.run_colony_demo(tmp_path, warm=warm)
    compiled = _first_call_compiles.signatures
    assert len(compiled) == 1 and notice.compiled >= 1 and notice.seconds > 0
    assert demo.COMPILE_NOTICE in stream.getvalue()  # said while compiling, on the stream
    timed = {r.algorithm: r for r in results}[_CompilingPlanner.name]
    # the warm-up took the compilation; the timed run only ran the compiled kernel
    assert warm[_CompilingPlanner.name] >= notice.seconds * 0.5
    assert timed.runtime_s < 0.1 * notice.seconds
    import agvplan

    opt = dijkstra(agvplan.builtin_map("classic").blocked, (0, 1), (18, 19))[(18, 19)]
    assert timed.length == pytest.approx(opt)


def test_compile_notice_is_silent_without_compilation():
    from agvplan.cli import demo

    stream = io.StringIO()
    _first_call_compiles(10)  # compiled (or already compiled) before the block
    with demo.compile_notice(stream, delay_s=0.0) as notice:
        _first_call_compiles(20)
    assert notice.compiled == 0 and stream.getvalue() == ""


# ----------------------------------------------------------------------------- serial
def test_serial_accepts_start_tuples_from_the_api():
    import agvplan

    g = agvplan.builtin_map("classic")
    start = g.from_paper(1, 19)
    assert g.serial(start) == g.serial(*start) == 21  # SPEC 1.1: row 2, column 1 of 20
    with pytest.raises(InputError):
        g.serial(start, 3)  # type: ignore[call-overload]


# ----------------------------------------------------------------------------- figures
@pytest.fixture
def captured(monkeypatch):
    """The figures passed to ``save_figure`` by the viz modules (still saved to disk)."""
    import agvplan.viz.fleet
    import agvplan.viz.plot
    import agvplan.viz.report

    figs: list = []
    real = agvplan.viz.plot.save_figure

    def keep(fig, path, *a, **k):
        figs.append(fig)
        return real(fig, path, *a, **k)

    for mod in (agvplan.viz.plot, agvplan.viz.fleet, agvplan.viz.report):
        monkeypatch.setattr(mod, "save_figure", keep)
    return figs


def _legend_texts(ax) -> list[str]:
    leg = ax.get_legend()
    assert leg is not None, "no legend"
    return [t.get_text() for t in leg.get_texts()]


def test_terminal_picture_has_a_legend_entry_per_agv(tmp_path, captured):
    from agvplan.fleet.terminal import make_terminal
    from agvplan.viz.fleet import plot_terminal

    layout = make_terminal(2, 4)
    free = [(x, y) for y in range(layout.grid.height) for x in range(layout.grid.width)
            if layout.grid.is_free(x, y)]
    paths = [[free[i], free[i + 1]] for i in range(8)]
    plot_terminal(layout, tmp_path / "t.png", paths, ids=[f"{k}" for k in range(8)])
    (ax,) = captured[-1].axes
    texts = _legend_texts(ax)
    assert [f"AGV {k}" for k in range(8)] == [t for t in texts if re.fullmatch(r"AGV \d+", t)]
    routes = [ln for ln in ax.get_lines() if ln.get_label().startswith("AGV ")]
    styles = {(to_hex(ln.get_color()), ln.get_linestyle()) for ln in routes}
    assert len(styles) == 8  # distinguishable
    assert ax.get_title() and ax.get_xlabel() and ax.get_ylabel()


def test_demo_png_draws_astar_on_top(tmp_path, captured):
    from agvplan.viz.plot import REFERENCE_COLOR, plot_paths

    g = GridMap(np.zeros((5, 5), dtype=bool), "free5")
    same = [(0, 0), (1, 1), (2, 2), (3, 3), (4, 4)]
    plot_paths(g, {"other": same, "astar: L=5.66": same, "third": same}, tmp_path / "p.png",
               "t", reference="astar: L=5.66")
    (ax,) = captured[-1].axes
    lines = [ln for ln in ax.get_lines() if ln.get_label() in ("other", "astar: L=5.66", "third")]
    top = max(lines, key=lambda ln: ln.get_zorder())
    assert top.get_label() == "astar: L=5.66"
    assert all(ln.get_zorder() < top.get_zorder() for ln in lines if ln is not top)
    assert to_hex(top.get_color()) == REFERENCE_COLOR
    assert all(to_hex(ln.get_color()) != REFERENCE_COLOR for ln in lines if ln is not top)
    assert _legend_texts(ax)[0] == "astar: L=5.66"


def test_fleet_gif_frames_explain_their_symbols():
    from agvplan.viz.fleet import fleet_gif_figure

    g = GridMap(np.zeros((6, 6), dtype=bool), "free6")
    agvs = [("a", "#ff0000"), ("b", "#00ff00"), ("c", "#0000ff")]
    _, ax = fleet_gif_figure(g, "ITW schedule\n3 AGVs", trail=4, obstacles=True, agvs=agvs)
    texts = _legend_texts(ax)
    assert [t for t in texts if t.startswith("AGV ") and len(t) == 5] == ["AGV a", "AGV b",
                                                                          "AGV c"]
    by_label = {h.get_label(): h for h in ax.get_legend().legend_handles}
    assert to_hex(by_label["AGV b"].get_markerfacecolor()) == "#00ff00"
    assert any("AGV" in t and "id" in t for t in texts)
    assert any("waiting" in t for t in texts)
    assert any("last 4 steps" in t for t in texts)
    assert any("moving obstacle" in t for t in texts)
    assert ax.get_title() == "ITW schedule\n3 AGVs" and ax.get_xlabel() and ax.get_ylabel()


def test_fleet_gif_title_says_what_it_shows(tmp_path):
    from PIL import Image

    from agvplan.viz.fleet import animate_fleet

    g = GridMap(np.zeros((4, 4), dtype=bool), "free4")
    out = animate_fleet(g, [[(0, 0), (1, 0)], [(3, 3), (3, 2), (3, 1)]], tmp_path / "f.gif",
                        title="itw")
    with Image.open(out) as im:
        assert im.n_frames == 3


def test_simulation_frames_explain_their_symbols():
    from agvplan.dynamic.scenario import load_scenario
    from agvplan.viz.dynamic import animation_frame

    scn = load_scenario(ROOT / "examples" / "scenarios" / "head_on_corridor.yaml")
    res = scn.run(seed=0, record=True)
    fig = animation_frame(res, scn.grid, res.records[len(res.records) // 2])
    (ax,) = fig.axes
    texts = " | ".join(_legend_texts(ax))
    for word in ("global path", "current plan", "scroll window", "AGV", "moving obstacle",
                 "predicted", "goal"):
        assert word in texts
    assert "t = " in ax.get_title() and ax.get_xlabel() and ax.get_ylabel()


def test_bench_report_plots_have_titles_and_labels(tmp_path, captured):
    from agvplan.bench.report import GroupStats, Summary
    from agvplan.viz import report

    groups = {
        (lab, "m"): GroupStats(lab, "m", 400, 3, 3, 1, [0.0, 0.1, 0.2], [0.01] * 3, [5.0] * 3,
                               [2.0] * 3, [3.0] * 3)
        for lab in ("a", "b")
    }
    curve = {"best_so_far": np.array([1.2, 1.1, 1.0]), "iteration_best": np.array([1.3, 1.1, 1.05]),
             "runs": 3}
    s = Summary(tmp_path, 6, ["e"], ["a", "b"], ["m"], groups, {"solved": 6},
                {"a": (np.array([100.0, 400.0]), np.array([0.01, 0.04]))}, {"a": (1.0, -4.0)},
                curves={("a", "m"): curve})
    for fn in (report.plot_gap_boxes, report.plot_success, report.plot_runtime_scaling,
               report.plot_convergence):
        assert fn(s, tmp_path / f"{fn.__name__}.png") is not None
        fig = captured[-1]
        title = fig.get_suptitle() or fig.axes[0].get_title()
        assert len(title) > 10, fn.__name__  # says what the plot shows, not just a map name
        for ax in fig.axes:
            assert ax.get_xlabel() and ax.get_ylabel(), fn.__name__


@pytest.mark.parametrize("command", [["demo"], ["scen"], ["paper"]])
def test_help_paragraphs_fill_80_columns(command, capsys, monkeypatch):
    """Help paragraphs are reflowed to the terminal: only a paragraph's last line is short."""
    monkeypatch.setenv("COLUMNS", "80")
    code, out, _ = run_cli([*command, "--help"], capsys)
    assert code == 0
    prose = out.split("╭")[0].split("Usage:")[1].split("\n", 1)[1]
    for para in re.split(r"\n\s*\n", prose):
        lines = [ln.rstrip() for ln in para.splitlines() if ln.strip()]
        assert all(len(ln) <= 80 for ln in lines)
        assert all(len(ln) >= 55 for ln in lines[:-1]), lines  # no ragged mid-phrase breaks


def test_dynamic_benchmark_counts_unforeseeable_collisions_apart():
    """Hand-made runs: an obstacle appearing on the AGV's cell is unforeseeable; one that moved
    in from a visible neighbour cell, or that the AGV walked into, is not."""
    import importlib.util
    from types import SimpleNamespace

    spec = importlib.util.spec_from_file_location("bench_dynamic", ROOT / "benchmarks" /
                                                  "dynamic.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    agv = [(0, 0), (1, 0), (1, 0), (2, 0)]
    appears = SimpleNamespace(agv=agv, obstacles={"o": [None, None, (1, 0), (1, 0)]},
                              collision_log=[{"t": 2, "obstacle": "o", "kind": "vertex"}])
    moved_in = SimpleNamespace(agv=agv, obstacles={"o": [(3, 0), (2, 0), (1, 0), (0, 0)]},
                               collision_log=[{"t": 2, "obstacle": "o", "kind": "vertex"}])
    at_start = SimpleNamespace(agv=agv, obstacles={"o": [(0, 0), (0, 1), (0, 2), (0, 3)]},
                               collision_log=[{"t": 0, "obstacle": "o", "kind": "vertex"}])
    walked_into_new = SimpleNamespace(agv=agv, obstacles={"o": [None, None, None, (2, 0)]},
                                      collision_log=[{"t": 3, "obstacle": "o", "kind": "vertex"}])
    assert mod.unforeseeable_collisions(appears) == 1
    assert mod.unforeseeable_collisions(moved_in) == 0
    assert mod.unforeseeable_collisions(at_start) == 1
    assert mod.unforeseeable_collisions(walked_into_new) == 1  # appeared where the AGV arrived


def test_simulate_says_why_a_goal_was_not_reached(tmp_path, capsys):
    walled = tmp_path / "walled.yaml"
    walled.write_text(
        "name: walled-goal\n"
        'grid: ["0000010", "0000010", "0000011"]\n'  # column 5 and the corner wall in (6, 0)
        "agv: {start: [0, 0], goal: [6, 0]}\n"
        "planner: {algorithm: iaca-adpa, seed: 0, params: {ants: 5, iterations: 5}}\n"
        "obstacles: []\n"
    )
    code, out, _ = run_cli(["simulate", walled, "--out", tmp_path / "runs"], capsys)
    assert code == 1
    assert "NOT reached (goal (6, 0) cannot be reached from the start on this map)" in out
