"""A map's pictures: the verdict's classes where the cells are, the boundary on their edges, the layers, the extra."""

import math
import subprocess
import sys
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from tdpc_net.maps import picture
from tdpc_net.maps.axes import Axis, parse_axis
from tdpc_net.maps.picture import MissingExtra
from tdpc_net.maps.summary import GOOD, NOT_PASSIVE, UNSTABLE
from tdpc_net.runtime.child import command

pytest.importorskip("matplotlib")

X = Axis("round_trip_s", (0.0, 0.5, 1.0, 1.5))
Y = Axis("environment.K", (1.0, 10.0, 100.0), log=True)
#: the synthetic map's classes, (y, x): G stable and passive, N stable only, U unstable
LAYOUT = ("GGGN",      # K = 1
          "GGNU",      # K = 10
          "GNUU")      # K = 100
CODE = {"G": GOOD, "N": NOT_PASSIVE, "U": UNSTABLE}
X_EDGES = [-0.25, 0.25, 0.75, 1.25, 1.75]
Y_EDGES = [10 ** -0.5, 10 ** 0.5, 10 ** 1.5, 10 ** 2.5]


def row(i: int, j: int, kind: str, *, controller="ptdpc-anchored", profile="constant", seed=None, track=None):
    return {"controller": controller, "profile": profile, "seed": seed, X.key: X.values[i], Y.key: Y.values[j],
            "stable": kind != "U", "passive": kind == "G", "dt_s": 0.01, "duration_s": 5.0,
            "rms_track_mps": 0.01 * (i + 1) * (j + 1) if track is None else track,
            "min_E_cont_J": -0.001 * (i + 1), "E_in_m_J": 0.1}


def rows(**kw):
    return [row(i, j, kind, **kw) for j, line in enumerate(LAYOUT) for i, kind in enumerate(line)]


def the_figure(table, layer="tracking"):
    [grid] = picture.grids(table, x=X, y=Y, layer=picture.LAYERS[layer])
    fig = picture.figure(grid, x=X, y=Y, layer=picture.LAYERS[layer], title=picture.title_of(grid, table))
    fig.canvas.draw()                               # the layout, as saving it makes it
    return fig


def test_the_pictures_are_png_and_svg_per_controller_and_profile(tmp_path):
    table = rows() + rows(controller="tdpn")
    paths = picture.draw_maps(table, x=X, y=Y, out=tmp_path)
    folder = tmp_path / "maps"
    assert paths == [folder / "ptdpc-anchored-constant.png", folder / "ptdpc-anchored-constant.svg",
                     folder / "tdpn-constant.png", folder / "tdpn-constant.svg"]
    for p in paths[::2]:
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    for p in paths[1::2]:
        assert ET.parse(p).getroot().tag == "{http://www.w3.org/2000/svg}svg"
    before = [p.read_bytes() for p in paths]
    picture.draw_maps(table, x=X, y=Y, out=tmp_path)
    assert [p.read_bytes() for p in paths] == before                 # the same map, the same files


def test_each_cell_has_its_class_colour_where_it_is_drawn(tmp_path):
    import matplotlib.image
    from matplotlib.colors import to_rgb

    table = rows()
    [png, _] = picture.draw_maps(table, x=X, y=Y, out=tmp_path)
    image = matplotlib.image.imread(png)[..., :3]
    verdict = the_figure(table).axes[0]
    height = image.shape[0]
    for j, line in enumerate(LAYOUT):
        for i, kind in enumerate(line):
            px, py = verdict.transData.transform((X.values[i], Y.values[j]))
            colour = image[int(round(height - py)), int(round(px))]
            assert np.allclose(colour, to_rgb(picture.COLOURS[CODE[kind]]), atol=2 / 255), (i, j, kind, colour)


def test_the_boundary_runs_along_the_edges_where_stable_and_passive_ends():
    fig = the_figure(rows())
    verdict, metric = fig.axes[:2]
    expected = [[(0.25, Y_EDGES[2]), (0.25, Y_EDGES[3])],          # vertical: x = 0.25 beside K = 100
                [(0.75, Y_EDGES[1]), (0.75, Y_EDGES[2])],
                [(1.25, Y_EDGES[0]), (1.25, Y_EDGES[1])],
                [(0.75, Y_EDGES[1]), (1.25, Y_EDGES[1])],          # horizontal: above (1.0, K = 1)
                [(0.25, Y_EDGES[2]), (0.75, Y_EDGES[2])]]
    for ax in (verdict, metric):                                    # drawn on both panels
        [line] = [c for c in ax.collections if c.get_gid() == "boundary"]
        assert np.allclose(np.array(line.get_segments()), np.array(expected))


def test_the_boundary_joins_the_edges_along_one_line():
    good = np.array([[1, 0], [1, 0], [1, 1], [np.nan, 0]], dtype=float)      # (y, x)
    segments = picture.boundary(good, np.array([0.0, 1.0, 2.0]), np.array([0.0, 1.0, 2.0, 3.0, 4.0]))
    # the two rows that differ side by side make one edge; beside the missing cell there is none
    assert segments == [((1.0, 0.0), (1.0, 2.0)), ((1.0, 2.0), (2.0, 2.0)), ((1.0, 3.0), (2.0, 3.0))]


def test_a_log_spaced_axis_is_drawn_on_a_log_scale_with_geometric_edges():
    verdict, metric = the_figure(rows()).axes[:2]
    assert verdict.get_yscale() == metric.get_yscale() == "log"
    assert verdict.get_xscale() == "linear"
    assert np.allclose(verdict.get_ylim(), (Y_EDGES[0], Y_EDGES[-1]))
    assert np.allclose(verdict.get_xlim(), (X_EDGES[0], X_EDGES[-1]))
    assert picture.is_log(parse_axis("environment.K=1,10,100"))              # a list evenly spaced in the log
    assert not picture.is_log(parse_axis("environment.K=1,2,3"))
    assert not picture.is_log(parse_axis("environment.K=1,10,50"))
    assert np.allclose(picture.edges((1.0, 100.0), log=True), (0.1, 10.0, 1000.0))
    assert np.allclose(picture.edges((0.0, 1.0, 3.0), log=False), (-0.5, 0.5, 2.0, 4.0))


def test_the_labels_carry_the_units_and_the_title_the_run():
    fig = the_figure(rows(profile="jitter", seed=0) + rows(profile="jitter", seed=1))
    verdict, metric, colorbar = fig.axes
    assert verdict.get_xlabel() == "round trip [s]" and verdict.get_ylabel() == "K [N/m]"
    assert colorbar.get_ylabel() == picture.LAYERS["tracking"].label and "[m/s]" in colorbar.get_ylabel()
    assert fig.get_suptitle() == "ptdpc-anchored, profile jitter, ΔT = 10 ms, 5 s, worst of 2 seeds"
    [grid] = picture.grids(rows(), x=X, y=Y, layer=picture.LAYERS["tracking"])
    assert picture.title_of(grid, rows(), "K sweep") == "ptdpc-anchored, constant delays, ΔT = 10 ms, 5 s — K sweep"
    stopped = [{**r, "duration_s": 2.0, "stopped_s": 2.0} if r["stable"] is False else r for r in rows()]
    assert picture.title_of(grid, stopped) == "ptdpc-anchored, constant delays, ΔT = 10 ms, 5 s"  # its own duration
    assert [picture.axis_label(k) for k in ("tb_s", "timing.dt_s", "slave.mass_kg", "operator.B_h",
                                             "controller.loop_gain_max", "no.such")] == [
        "backward delay T_b [s]", "dt [s]", "slave mass [kg]", "B_h [N·s/m]", "loop_gain_max", "no.such"]


def test_a_cell_over_seeds_is_the_worst_of_them_with_its_pass_fraction():
    table = rows(seed=0) + [{**r, "seed": 1} for r in rows(seed=1, track=0.5)]
    table[0]["stable"] = False                          # (0, K = 1) is unstable in seed 0 alone
    [grid] = picture.grids(table, x=X, y=Y, layer=picture.LAYERS["tracking"])
    assert grid.seeds == 2 and grid.classes[0, 0] == UNSTABLE and grid.pass_fraction[0, 0] == 0.5
    assert grid.pass_fraction[0, 1] == 1.0 and grid.values[0, 1] == 0.5          # the larger error
    [energy] = picture.grids(table, x=X, y=Y, layer=picture.LAYERS["energy"])
    assert energy.values[0, 3] == pytest.approx(-0.04)                           # the lower energy: min/E_in
    verdict = the_figure(table).axes[0]
    assert [t.get_text() for t in verdict.texts] == ["1/2"]
    assert verdict.get_title() == "verdict (k/2: seeds that passed)"


def test_a_layer_is_its_metric_and_a_missing_figure_is_no_value():
    energy = picture.LAYERS["energy"]
    assert (energy.key, energy.per) == ("min_E_cont_J", "E_in_m_J")
    assert energy.value({"min_E_cont_J": -0.02, "E_in_m_J": 0.1}) == pytest.approx(-0.2)
    assert math.isnan(energy.value({"min_E_cont_J": -0.02, "E_in_m_J": 0.0}))
    assert math.isnan(picture.LAYERS["tracking"].value({"rms_track_mps": None}))
    assert energy.worst([-0.1, -0.3]) == -0.3 and math.isnan(energy.worst([-0.1, math.nan]))


def test_the_unstable_cells_are_hatched_over_the_metric_and_left_unshaded():
    metric = the_figure(rows()).axes[1]
    [hatched] = [c for c in metric.collections if c.get_gid() == "unstable"]
    assert hatched.get_hatch() == "///" and len(hatched.get_paths()) == sum(line.count("U") for line in LAYOUT)
    shaded = metric.collections[0].get_array()
    assert shaded.mask[2, 3] and not shaded.mask[0, 0]


def test_an_unknown_layer_is_named(tmp_path):
    with pytest.raises(ValueError, match="no layer 'speed'; the layers are tracking, energy"):
        picture.draw_maps(rows(), x=X, y=Y, out=tmp_path, layer="speed")


def test_a_row_off_the_axes_is_named(tmp_path):
    with pytest.raises(ValueError, match="round_trip_s = 9.0, environment.K = 1.0 is not on the axes"):
        picture.draw_maps([row(0, 0, "G") | {X.key: 9.0}], x=X, y=Y, out=tmp_path)


def test_without_matplotlib_the_extra_is_named(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "matplotlib", None)
    with pytest.raises(MissingExtra, match=r"pip install 'tdpc-net\[plot\]'"):
        picture.draw_maps(rows(), x=X, y=Y, out=tmp_path)
    assert not (tmp_path / "maps").exists()


def test_the_map_command_draws_its_pictures_and_redraws_them_from_its_cache(tmp_path):
    out = tmp_path / "m"
    axes = ["round_trip_s=0,0.5", "environment.K=5,50", "--duration", "1", "--jobs", "1", "--out", str(out)]
    pictures = [out / "maps" / f"ptdpc-anchored-constant{s}" for s in (".png", ".svg")]
    first = subprocess.run([*command(), "map", *axes, "--no-pictures"], capture_output=True, text=True, timeout=300)
    assert first.returncode == 0, first.stderr
    assert (out / "cells.csv").is_file() and not (out / "maps").exists()
    blocked = ("import sys; sys.modules['matplotlib'] = None; from tdpc_net.runtime.cli import main; "
               f"sys.exit(main(['map', *{axes!r}]))")
    without = subprocess.run([sys.executable, "-P", "-c", blocked], capture_output=True, text=True, timeout=300)
    assert without.returncode == 0, without.stderr
    assert "no pictures: map pictures need matplotlib: pip install 'tdpc-net[plot]'" in without.stderr
    assert not (out / "maps").exists()
    again = subprocess.run([*command(), "map", *axes, "--layer", "energy"], capture_output=True, text=True,
                           timeout=300)
    assert again.returncode == 0, again.stderr
    assert "(4 from the cache)" in again.stderr                      # drawn again, nothing run
    assert pictures[0].read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and ET.parse(pictures[1]).getroot() is not None
