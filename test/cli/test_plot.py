"""vcable_plot draws a recorded bag as a PNG, and a missing bag is a usage error."""

from support.package_files import ROOT
from vcable_ros.cli import plot


def test_plot_writes_png(tmp_path):
    out = tmp_path / 'fig.png'
    assert plot.main([str(ROOT / 'bags' / 'paper_eq20'), '-o', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert plot.main([str(tmp_path / 'nowhere'), '-o', str(out)]) == 2


def test_plot_with_tensions(tmp_path, capsys):
    out = tmp_path / 'tensions.png'
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(out), '--tensions',
                      '--gravity=0,-9.81']) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    plain = tmp_path / 'plain.png'
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(plain)]) == 0
    assert out.stat().st_size > plain.stat().st_size     # the fourth row
    capsys.readouterr()
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(out), '--mass', '2']) == 2
    assert plot.main([str(ROOT / 'bags' / 'default'), '-o', str(out), '--tensions',
                      '--tension-min', '-1']) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == ['vcable_plot: error: --mass need --tensions',
                   'vcable_plot: error: tension_min must be in [0.0, 1000000.0], got -1.0']
