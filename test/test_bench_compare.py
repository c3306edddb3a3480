"""bench/compare_revisions.py: the numbers it collects from a result file and how it compares them."""

import importlib.util
from pathlib import Path

SPEC = importlib.util.spec_from_file_location(
    'compare_revisions', Path(__file__).resolve().parents[1] / 'bench' / 'compare_revisions.py'
)
compare_revisions = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(compare_revisions)


def test_every_number_by_its_path_booleans_and_text_left_out():
    doc = {'lepora': {'wall_s': 4.0, 'ok': True, 'run': 'x'}, 'results': [{'rtf': 2}, {'rtf': 3.5}], 'cpus': 2}
    assert compare_revisions.numbers(doc) == {
        'lepora.wall_s': 4.0,
        'results.0.rtf': 2.0,
        'results.1.rtf': 3.5,
        'cpus': 2.0,
    }


def test_medians_ranges_and_ratio_of_the_medians():
    base = [{'t': 2.0, 'only_base': 1.0}, {'t': 4.0, 'only_base': 1.0}, {'t': 3.0, 'only_base': 1.0}]
    new = [{'t': 1.5}, {'t': 9.0}, {'t': 1.0}]
    (row,) = compare_revisions.compare(base, new)  # a number missing on one side is left out
    assert row == {
        'value': 't',
        'base': 3.0,
        'this': 1.5,
        'ratio': 0.5,
        'base_range': [2.0, 4.0],
        'this_range': [1.0, 9.0],
    }
    assert compare_revisions.compare([{'z': 0.0}], [{'z': 1.0}])[0]['ratio'] is None
