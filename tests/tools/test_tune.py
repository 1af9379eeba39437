"""sdfjoint tune: voxel sizes worth using for a character on a printer (issue 5)."""

import json

import pytest

from sdfjoint.cli import main
from sdfjoint.errors import SettingsError
from sdfjoint.synthetic import skinned_star
from sdfjoint.tools.tune import candidate_voxels, dot_mm, measure, parse_dpi, printer_dpi, tune


@pytest.fixture(scope="module")
def star(tmp_path_factory):
    return skinned_star(tmp_path_factory.mktemp("tune") / "star.glb")


def test_printer_dot_from_dpi():
    # §6: the Objet Connex 500 prints at 600 DPI in x and y, 1600 DPI in z
    assert dot_mm(600) == pytest.approx(25.4 / 600) == pytest.approx(0.04233, abs=1e-5)
    assert printer_dpi("objet-veroclear") == (600.0, 600.0, 1600.0)
    assert parse_dpi("600x600x1600") == (600.0, 600.0, 1600.0)
    assert parse_dpi("300") == (300.0, 300.0, 300.0)
    for bad in ("600x600", "fast", "0x600x600", "-1"):
        with pytest.raises(SettingsError, match="--dpi"):
            parse_dpi(bad)
    with pytest.raises(SettingsError, match="pass --dpi"):
        printer_dpi("fdm")


def test_candidates_span_half_d_to_the_printer_dot():
    c = candidate_voxels(0.3, dot_mm(600))
    assert c[0] == pytest.approx(0.15) and c[-1] == pytest.approx(dot_mm(600), abs=1e-5)
    assert all(a > b for a, b in zip(c, c[1:])) and all(v < 0.3 for v in c)


def test_measured_error_shrinks_with_the_voxel_and_is_a_fraction_of_it(star):
    from sdfjoint.io.load import load_skinned

    m = load_skinned(star, height=40.0)
    coarse, fine = measure(m.vertices, m.faces, 0.2), measure(m.vertices, m.faces, 0.1)
    # marching cubes of a smooth surface: error well under a voxel, smaller when finer
    assert fine.error_mean < coarse.error_mean < 0.1 * 0.2
    assert coarse.error_max < 0.2
    # the grid grows with the surface: about 4x the bricks at half the voxel
    assert 2.5 < fine.bricks / coarse.bricks < 5.5


def test_tune_table_and_estimates(star):
    r = tune(star, height=40.0, d=0.45, dpi=(600, 600, 1600), measure_voxels=[0.2, 0.15])
    meas = [o for o in r.options if o.measured]
    est = [o for o in r.options if not o.measured]
    assert [o.voxel for o in meas] == [0.2, 0.15]
    assert est and not {o.voxel for o in est} & {0.2, 0.15}
    assert max(o.voxel for o in r.options) == pytest.approx(0.45 / 2)  # d/2 is the coarsest worth using
    vs = [o.voxel for o in r.options]
    assert vs == sorted(vs, reverse=True)
    # finer voxels: more bricks, memory and time; every option resolves d (voxel < d)
    for a, b in zip(r.options, r.options[1:]):
        assert b.bricks >= a.bricks and b.memory_mb >= a.memory_mb and b.seconds >= a.seconds * 0.5
    assert all(o.resolves_clearance and o.gap_voxels > 1 for o in r.options)
    assert r.options[-1].voxel == pytest.approx(r.dot_xy, abs=1e-5)
    assert r.dot_z == pytest.approx(25.4 / 1600)
    assert r.recommended in vs and r.recommended <= 0.45 / 2


def test_cli_writes_plot_and_json(star, tmp_path, capsys):
    png, js = tmp_path / "t.png", tmp_path / "t.json"
    rc = main(["tune", str(star), "--height", "40", "-o", str(png), "--json", str(js),
               "--measure", "0.2", "0.15", "-d", "0.45"])
    assert rc == 0
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    data = json.loads(js.read_text())
    assert data["dpi"] == [600.0, 600.0, 1600.0] and len(data["measurements"]) == 2
    out = capsys.readouterr().out
    assert "suggested --voxel" in out and "measured" in out and "estimate" in out


def test_cli_dpi_instead_of_a_printer(star, tmp_path, capsys):
    png = tmp_path / "fdm.png"
    rc = main(["tune", str(star), "--height", "40", "-o", str(png), "--printer", "fdm",
               "--dpi", "254x254x508", "--measure", "0.2"])
    assert rc == 0 and png.exists()
    assert "dot 0.1000 mm in xy, 0.0500 mm in z" in capsys.readouterr().out


@pytest.mark.parametrize("args,needle", [
    (["--printer", "fdm"], "pass --dpi"),
    (["--dpi", "600x600"], "--dpi must be like"),
    (["--measure", "0.5"], "measured voxel sizes must lie in"),
    (["-o", "plot.jpg"], "--output must end in .png"),
])
def test_cli_bad_settings_one_line_error(star, tmp_path, capsys, args, needle):
    argv = ["tune", str(star), "-o", str(tmp_path / "p.png")] + args
    if "-o" in args:
        argv = ["tune", str(star)] + [a if a != "plot.jpg" else str(tmp_path / a) for a in args]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0]
    assert not (tmp_path / "p.png").exists()
