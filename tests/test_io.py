"""Map and scenario readers (SPEC 1, FORMATS.md) and the shipped 20x20 maps."""

from __future__ import annotations

import re

import numpy as np
import pytest

from agvplan import api, load_map
from agvplan.errors import InputError
from agvplan.io import read_movingai_map, read_scen, write_movingai_map
from oracles import read_01_matrix, require_shared, shortest

# A 4x3 map using every terrain character; expected obstacle layout written by hand.
TERRAIN_ROWS = ["..GS", "@OTW", ".T.S"]
TERRAIN_BLOCKED = np.array(
    [[0, 0, 0, 0], [1, 1, 1, 1], [0, 1, 0, 0]],
    dtype=bool,
)


def _map_text(rows, height=None, width=None, eol="\n"):
    h = len(rows) if height is None else height
    w = len(rows[0]) if width is None else width
    lines = ["type octile", f"height {h}", f"width {w}", "map", *rows]
    return eol.join(lines) + eol


# ---------------------------------------------------------------------------------- MovingAI .map
def test_movingai_every_terrain_character(tmp_path):
    p = tmp_path / "terrain.map"
    p.write_text(_map_text(TERRAIN_ROWS))
    g = load_map(p)
    assert (g.width, g.height) == (4, 3)
    assert np.array_equal(g.blocked, TERRAIN_BLOCKED)
    assert g.name == "terrain"
    g2 = read_movingai_map(p)
    assert np.array_equal(g2.blocked, TERRAIN_BLOCKED)


def test_movingai_crlf(tmp_path):
    p = tmp_path / "crlf.map"
    p.write_bytes(_map_text(TERRAIN_ROWS, eol="\r\n").encode("ascii"))
    assert b"\r\n" in p.read_bytes()
    assert np.array_equal(load_map(p).blocked, TERRAIN_BLOCKED)


def test_movingai_move_model_passed_through(tmp_path):
    p = tmp_path / "m.map"
    p.write_text(_map_text(["..", ".."]))
    g = load_map(p, connectivity=4, corner_cutting=True)
    assert g.connectivity == 4 and g.corner_cutting


def test_movingai_write_read_round_trip(tmp_path):
    rng = np.random.default_rng(3)
    from agvplan.grid import GridMap

    g = GridMap(rng.random((7, 11)) < 0.3, "rt")
    p = tmp_path / "rt.map"
    write_movingai_map(g, p)
    lines = p.read_text().splitlines()
    assert lines[:4] == ["type octile", "height 7", "width 11", "map"]
    assert np.array_equal(load_map(p).blocked, g.blocked)


@pytest.mark.parametrize(
    ("text", "what"),
    [
        (_map_text(TERRAIN_ROWS).replace("height 3", "height"), "header"),  # bad header line
        (_map_text(TERRAIN_ROWS).replace("width 4", "width four"), "integer"),
        (_map_text(TERRAIN_ROWS).replace("type octile\n", ""), "type"),
        (_map_text(["....", "...", "...."]), "row"),  # ragged row
        (_map_text(["....", "..x.", "...."]), "unknown"),  # unknown character
        (_map_text(TERRAIN_ROWS, height=4), "rows"),  # too few rows
        (_map_text(TERRAIN_ROWS, height=2), "extra"),  # too many rows
        ("type octile\nheight 3\nwidth 4\n", "map"),  # header never ends
        ("", "empty"),
        ("   \n\n", "empty"),
    ],
)
def test_movingai_malformed(tmp_path, text, what):
    p = tmp_path / "bad.map"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        load_map(p)
    msg = str(exc.value)
    assert str(p) in msg, msg  # names the file
    assert what in msg.lower(), msg
    assert "\n" not in msg


def test_missing_file(tmp_path):
    p = tmp_path / "nope.map"
    with pytest.raises(InputError, match=re.escape(str(p))):
        load_map(p)
    with pytest.raises(InputError):
        load_map(tmp_path)  # a directory


# ---------------------------------------------------------------------------------- 0/1 matrices
MATRIX = np.array([[0, 1, 0], [0, 0, 1]], dtype=bool)  # 3 columns, 2 rows; row 1 = top


@pytest.mark.parametrize(
    "text",
    [
        "0 1 0\n0 0 1\n",  # space-separated
        "010\n001\n",  # no separator
        "0 1 0\r\n0 0 1\r\n",  # CRLF
        "0,1,0\n0,0,1\n",  # commas
        "\n0  1 0\n\n0 0 1\n\n",  # blank lines and double spaces
    ],
)
def test_matrix_text(tmp_path, text):
    p = tmp_path / "m.txt"
    p.write_bytes(text.encode())
    g = load_map(p)
    assert (g.width, g.height) == (3, 2)
    assert np.array_equal(g.blocked, MATRIX)
    assert g.is_free(0, 0) and not g.is_free(1, 0) and not g.is_free(2, 1)


@pytest.mark.parametrize(
    ("text", "what"),
    [
        ("0 1 0\n0 1\n", "ragged"),
        ("010\n01\n", "ragged"),
        ("0 2 0\n0 0 1\n", "unknown"),
        ("0 1 x\n", "unknown"),
        ("", "empty"),
        ("\n  \n", "empty"),
    ],
)
def test_matrix_malformed(tmp_path, text, what):
    p = tmp_path / "bad.txt"
    p.write_text(text)
    with pytest.raises(InputError) as exc:
        load_map(p)
    msg = str(exc.value)
    assert str(p) in msg and what in msg.lower(), msg


def test_binary_garbage_is_input_error(tmp_path):
    p = tmp_path / "garbage.txt"
    p.write_bytes(b"\xff\xfe\x00\x81\x90")
    with pytest.raises(InputError, match=re.escape(str(p))):
        load_map(p)


# ---------------------------------------------------------------------------------- npy and PNG
@pytest.mark.parametrize("dtype", [bool, np.uint8, np.int64, np.float64])
def test_npy(tmp_path, dtype):
    p = tmp_path / "m.npy"
    np.save(p, MATRIX.astype(dtype))
    g = load_map(p)
    assert np.array_equal(g.blocked, MATRIX)


@pytest.mark.parametrize("arr", [np.zeros(4), np.zeros((2, 2, 2)), np.zeros((0, 3))])
def test_npy_bad_shape(tmp_path, arr):
    p = tmp_path / "bad.npy"
    np.save(p, arr)
    with pytest.raises(InputError, match=re.escape(str(p))):
        load_map(p)


def test_npy_not_an_array(tmp_path):
    p = tmp_path / "bad.npy"
    p.write_bytes(b"not numpy")
    with pytest.raises(InputError, match=re.escape(str(p))):
        load_map(p)


@pytest.mark.parametrize("mode", ["1", "L", "RGB"])
def test_png_black_is_obstacle(tmp_path, mode):
    from PIL import Image

    img = np.where(MATRIX, 0, 255).astype(np.uint8)  # black = obstacle, white = free
    p = tmp_path / "m.png"
    Image.fromarray(img, "L").convert(mode).save(p)
    g = load_map(p)
    assert (g.width, g.height) == (3, 2)
    assert np.array_equal(g.blocked, MATRIX)


def test_png_unreadable(tmp_path):
    p = tmp_path / "bad.png"
    p.write_bytes(b"\x89PNG but not really")
    with pytest.raises(InputError, match=re.escape(str(p))):
        load_map(p)


# ---------------------------------------------------------------------------------- scen
def test_read_scen(tmp_path):
    p = tmp_path / "s.scen"
    p.write_text(
        "version 1.0\n"
        "0\tm.map\t4\t3\t0\t0\t2\t0\t2.00000000\n"
        "1\tm.map\t4\t3\t0\t2\t3\t0\t4.41421356\n"
    )
    rows = read_scen(p)
    assert len(rows) == 2
    r = rows[1]
    assert (r.row, r.bucket, r.map_name, r.map_width, r.map_height) == (1, 1, "m.map", 4, 3)
    assert r.start == (0, 2) and r.goal == (3, 0)
    assert r.optimal_length == pytest.approx(2 + 2**0.5 * 1 + 1, abs=1e-7)


@pytest.mark.parametrize(
    "text",
    [
        "0\tm.map\t4\t3\t0\t0\t2\t0\t2\n",  # no version line
        "version 1\n0\tm.map\t4\t3\t0\t0\t2\n",  # too few fields
        "version 1\n0\tm.map\tfour\t3\t0\t0\t2\t0\t2\n",  # not a number
        "",
    ],
)
def test_read_scen_malformed(tmp_path, text):
    p = tmp_path / "bad.scen"
    p.write_text(text)
    with pytest.raises(InputError, match=re.escape(str(p))):
        read_scen(p)


# ---------------------------------------------------------------------------------- shipped maps
PAPER_START, PAPER_GOAL = (0, 1), (18, 19)  # paper (1,19) and (19,1), SPEC 1.1
CLASSIC_START, CLASSIC_GOAL = (0, 0), (19, 19)  # cells 1 and 400


def _readme_table():
    """Parse the optimum table of grid20/README.md: name -> (paper no-cc, cc, classic no-cc, cc)."""
    text = require_shared("grid20", "README.md").read_text()
    table = {}
    for line in text.splitlines():
        m = re.match(r"\|\s*([a-z0-9_]+)\s*\|" + r"\s*([0-9.]+)\s*\|" * 4, line)
        if m:
            table[m.group(1)] = tuple(float(v) for v in m.groups()[1:])
    return table


def test_builtin_maps_equal_shared_files():
    grid20 = require_shared("grid20")
    maps = api.builtin_maps()
    shared = {p.name.removesuffix("_20x20.txt"): p for p in grid20.glob("*_20x20.txt")}
    assert set(maps) == set(shared) and len(maps) == 6
    for name, path in maps.items():
        expected = read_01_matrix(shared[name])
        assert expected.shape == (20, 20)
        assert np.array_equal(read_01_matrix(path), expected), name
        assert np.array_equal(api.builtin_map(name).blocked, expected), name


def test_builtin_map_unknown():
    with pytest.raises(InputError, match="nosuchmap"):
        api.builtin_map("nosuchmap")


def test_classic_map_obstacle_count():
    assert int(api.builtin_map("classic").blocked.sum()) == 118  # grid20/README.md


def test_builtin_optima_match_readme_table():
    table = _readme_table()
    assert len(table) == 6, table
    for name, (p_nocc, p_cc, c_nocc, c_cc) in table.items():
        g = api.builtin_map(name)
        blocked = np.asarray(g.blocked)
        assert g.from_paper(*api.PAPER_START) == PAPER_START
        assert g.from_paper(*api.PAPER_GOAL) == PAPER_GOAL
        for (s, t), expected, cc in [
            ((PAPER_START, PAPER_GOAL), p_nocc, False),
            ((PAPER_START, PAPER_GOAL), p_cc, True),
            ((CLASSIC_START, CLASSIC_GOAL), c_nocc, False),
            ((CLASSIC_START, CLASSIC_GOAL), c_cc, True),
        ]:
            got = shortest(blocked, s, t, 8, cc)
            assert got == pytest.approx(expected, abs=6e-5), (name, s, t, cc)


def test_classic_four_connected_optimum():
    # REFERENCE_NUMBERS.md: 42 when 4-connected (classic start/goal 1 -> 400)
    blocked = np.asarray(api.builtin_map("classic").blocked)
    assert shortest(blocked, CLASSIC_START, CLASSIC_GOAL, 4) == pytest.approx(42.0)
