"""vcable_plot draws a recorded bag as a PNG, and a missing bag is a usage error."""

from support.package_files import ROOT
from vcable_ros.cli import plot


def test_plot_writes_png(tmp_path):
    out = tmp_path / 'fig.png'
    assert plot.main([str(ROOT / 'bags' / 'paper_eq20'), '-o', str(out)]) == 0
    assert out.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    assert plot.main([str(tmp_path / 'nowhere'), '-o', str(out)]) == 2
