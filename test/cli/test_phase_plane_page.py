"""docs/model.md section 9, "The phase plane, per preset": every figure of its two tables is
what `vcable_phase_plane --json` prints, to the digits shown, so the page cannot go stale.
The tool runs in this process (main()), once per row of each table: eight runs, each under
a second but paper_text/tangent's (its search for the taut scale), a few seconds in all."""

import json
import re

import pytest

from support.package_files import ROOT
from vcable_ros.cli import phase_plane

SECTION = '## 9. The phase plane, per preset'
ROWS = [('paper_text', 'tangent'), ('paper_text', 'rod'), ('paper_eq20', 'tangent'),
        ('paper_eq20', 'rod')]
JERK_MAX = 5.0      # m/s³, given to the tool (its default, ik_node's, is .inf)
GRAVITY = {'gravity (0, 0)': '0,0', 'gravity (0, −9.81)': '0,-9.81'}


def tables():
    """The section's tables: each a list of rows of cells, its header first."""
    text = (ROOT / 'docs' / 'model.md').read_text(encoding='utf-8')
    section = text.split(f'\n{SECTION}\n', 1)[1].split('\n## ', 1)[0]
    found, current = [], None
    for line in section.splitlines():
        if not line.startswith('|'):
            current = None
            continue
        cells = [cell.strip() for cell in line.strip().strip('|').split('|')]
        if current is None:
            current = []
            found.append(current)
        if not set(''.join(cells)) <= set('-'):
            current.append(cells)
    return found


def printed(capsys, preset, orientation, gravity):
    """The JSON the tool prints for the row, at the default limits and JERK_MAX."""
    assert phase_plane.main(['--json', '--preset', preset, '--orientation', orientation,
                             f'--gravity={gravity}', f'--jerk-max={JERK_MAX:g}']) == 0
    return json.loads(capsys.readouterr().out)


def assert_shown(text, value, unit):
    """`text` is `value` rounded to the digits it shows (`none` for null), in `unit`."""
    if value is None:
        assert text == 'none', (text, value)
        return
    match = re.fullmatch(rf'(\d+\.(\d+))( {re.escape(unit)})?', text)
    assert match and bool(match.group(3)) == bool(unit), (text, unit)
    assert abs(float(match.group(1)) - value) <= 0.5 * 10.0 ** -len(match.group(2)) + 1e-12, (
        text, value)


def assert_taut(text, taut):
    feasible, empty_at, scale = text.split('; ')
    assert feasible == ('yes' if taut['feasible'] else 'no'), (text, taut)
    assert empty_at.startswith('empty_at ') and scale.startswith('scale_needed '), text
    assert_shown(empty_at.removeprefix('empty_at '), taut['empty_at'], 'rad')
    assert_shown(scale.removeprefix('scale_needed '), taut['scale_needed'], '')


def test_the_tables_are_the_rows_of_both_presets_and_orientations():
    cycle, taut = tables()
    for table in (cycle, taut):
        assert [tuple(row[0].split(' / ')) for row in table[1:]] == ROWS
    # The jerk-limited column is at the page's jerk_max, which the tool runs with.
    assert cycle[0][2] == f'jerk-limited, jerk_max {JERK_MAX:g} m/s³'
    assert taut[0][1:] == list(GRAVITY)


@pytest.mark.parametrize('row', range(len(ROWS)), ids=['/'.join(r) for r in ROWS])
def test_each_figure_is_what_the_tool_prints(row, capsys):
    (_, *cycle), (_, *taut) = (table[row + 1] for table in tables())
    for column, gravity in enumerate(GRAVITY.values()):
        out = printed(capsys, *ROWS[row], gravity)
        assert (out['preset'], out['orientation']) == ROWS[row]
        for text, value, unit in zip(cycle, (
                out['cycle_time']['second_order'], out['cycle_time']['jerk_limited'],
                out['stop_rate_min'], out['old_stop_rate']), ('s', 's', 'rad/s', 'rad/s')):
            assert_shown(text, value, unit)
        assert_taut(taut[column], out['taut'])
