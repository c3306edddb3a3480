"""whisker_interfaces: every message, service and action type survives rclpy serialization."""

from __future__ import annotations

import importlib
import math
from pathlib import Path

import pytest

from whisker_common.package_files import installed_share

PACKAGE = 'whisker_interfaces'


def interface_share() -> Path:
    return installed_share(PACKAGE)


def interface_types() -> list[tuple[str, str]]:
    """(kind, name) of every .msg/.srv/.action the package defines, from its source tree."""
    src = Path(__file__).resolve().parents[1] / 'src' / PACKAGE
    found = []
    for kind in ('msg', 'srv', 'action'):
        for path in sorted((src / kind).glob(f'*.{kind}')):
            found.append((kind, path.stem))
    return found


def concrete_classes(kind: str, name: str) -> list[type]:
    module = importlib.import_module(f'{PACKAGE}.{kind}')
    cls = getattr(module, name)
    if kind == 'msg':
        return [cls]
    if kind == 'srv':
        return [cls.Request, cls.Response]
    return [cls.Goal, cls.Result, cls.Feedback]


def fill(msg, depth: int = 0, salt: int = 1):
    """Set every field of ``msg`` to a non-default value derived from ``salt``."""
    for index, (field, ftype) in enumerate(msg.get_fields_and_field_types().items()):
        k = salt + index
        current = getattr(msg, field)
        if ftype.startswith('sequence<') or ftype.endswith(']'):
            inner = ftype[len('sequence<') : -1] if ftype.startswith('sequence<') else ftype.split('[')[0]
            inner = inner.split(',')[0]
            setattr(msg, field, [scalar(inner, k + j) for j in range(3)] if '/' not in inner else [])
        elif '/' in ftype:
            fill(current, depth + 1, k * 7)
        else:
            setattr(msg, field, scalar(ftype, k))
    return msg


def scalar(ftype: str, k: int):
    if ftype == 'boolean':
        return k % 2 == 1
    if ftype.startswith('string'):
        return f'value-{k}'
    if ftype in ('float', 'double'):
        return 0.25 * k + 0.5
    if ftype in ('octet', 'uint8', 'char'):
        return (k % 200) + 1
    if ftype.startswith('int') or ftype.startswith('uint'):
        return k + 3
    raise AssertionError(f'unhandled field type {ftype}')


def assert_equal(a, b, path: str = '') -> None:
    fields = getattr(a, 'get_fields_and_field_types', None)
    if fields is None:
        if isinstance(a, float):
            assert math.isclose(a, b, rel_tol=1e-6), path
        elif hasattr(a, '__len__') and not isinstance(a, str):
            assert len(a) == len(b), path
            for i, (x, y) in enumerate(zip(a, b)):
                assert_equal(x, y, f'{path}[{i}]')
        else:
            assert a == b, path
        return
    for field in fields():
        assert_equal(getattr(a, field), getattr(b, field), f'{path}.{field}')


TYPES = interface_types()


def test_interface_package_is_built_and_defines_every_type():
    share = interface_share()
    assert (share / 'package.xml').is_file()
    kinds = {kind for kind, _ in TYPES}
    assert kinds == {'msg', 'srv', 'action'}
    for kind, name in TYPES:
        assert (share / kind / f'{name}.{kind}').is_file(), f'{kind}/{name} not installed'
        assert (share / kind / f'{name}.json').is_file(), f'{kind}/{name} has no type description'


@pytest.mark.parametrize(('kind', 'name'), TYPES, ids=[f'{k}/{n}' for k, n in TYPES])
def test_round_trip_with_non_default_values(kind, name):
    from rclpy.serialization import deserialize_message, serialize_message

    for cls in concrete_classes(kind, name):
        default = cls()
        msg = fill(cls())
        data = serialize_message(msg)
        back = deserialize_message(data, cls)
        assert_equal(msg, back, cls.__name__)
        if msg.get_fields_and_field_types():
            assert serialize_message(default) != data, f'{cls.__name__}: fill() changed nothing'


def test_deflection_message_carries_several_samples_of_several_whiskers():
    import numpy as np
    from rclpy.serialization import deserialize_message, serialize_message

    from whisker_interfaces.msg import WhiskerDeflection

    names = ['r0w0', 'r0w1', 'r0w2', 'r0w3']
    hall = np.arange(5 * 4 * 2, dtype=np.float32).reshape(5, 4, 2) * 0.001 + 2.5
    msg = WhiskerDeflection(whisker_names=names, sample_period=0.001, num_samples=5, first_sample_index=1000)
    msg.hall_x = hall[:, :, 0].ravel()
    msg.hall_y = hall[:, :, 1].ravel()
    back = deserialize_message(serialize_message(msg), WhiskerDeflection)
    got = np.stack([np.asarray(back.hall_x), np.asarray(back.hall_y)], axis=-1).reshape(5, 4, 2)
    np.testing.assert_array_equal(got, hall)
    assert back.first_sample_index == 1000 and back.num_samples == 5
