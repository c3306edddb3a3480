"""The demo's --rows option: 1..6 rows of 4 whiskers, anything else one line and exit code 2."""

from __future__ import annotations

import pytest

from whisker_bringup import demo


def test_rows_in_range_pass_and_unset_is_the_graphs():
    assert demo.parse_rows(None) is None
    assert [demo.parse_rows(str(n)) for n in range(1, 7)] == list(range(1, 7))


@pytest.mark.parametrize('value', ['0', '7', '-1', '2.5', 'six', ''])
def test_rows_out_of_range_stop_with_one_line(value, capsys):
    assert demo.main(['--rows', value, '--no-video']) == 2
    captured = capsys.readouterr()
    assert captured.out == ''
    assert (
        captured.err
        == f'demo: --rows must be an integer in [1, 6] (rows of 4 whiskers on the G1 head), got {value!r}\n'
    )


def test_rows_launch_argument_defaults_to_the_graphs_value():
    from whisker_bringup.graph import load_graph
    from whisker_bringup.launch_support import ParameterArgument, argument_default

    graph = load_graph('demo')
    rows = ParameterArgument('rows', 'sim', 'rows', int, 'G1 rows of 4 whiskers')
    assert argument_default(graph, rows) == 1  # whisker_sim's default: demo.yaml sets none
    with pytest.raises(ValueError, match="no node 'nobody'"):
        argument_default(graph, ParameterArgument('x', 'nobody', 'x', int, ''))
