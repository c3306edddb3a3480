"""Read speed of the bag library (rosbags underneath) against the mcap library on the same bags.

``Bag.messages`` (what the player, the video renderer and the reference-bag check iterate)
reads each ``.mcap`` file with rosbags' reader and merges the files in log-time order; until
it moved to rosbags it read them with the ``mcap`` library's ``iter_messages``. Both are
timed here on the same bags, alternating, so the machine's load falls on both alike; the
result is messages per second and the ratio (rosbags / mcap), written to
``bench/results/bag_reader.json`` and ``.md``.

    python bench/bench_bag_reader.py [--repeats 5] [--messages 20000]

Bags: the committed reference bag (every topic of a short G1 run) and a bag of ``--messages``
WhiskerDeflection messages (4 whiskers x 10 samples, as the simulator batches them).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
from mcap.reader import make_reader

from whisker_bringup.bag import Bag, BagWriter, open_bag
from whisker_common.typestore import typestore
from whisker_perception.bagio import deflection_msg

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / 'bags' / 'reference' / 'g1_hemicylinder_50'
DEFLECTION = 'whisker_interfaces/msg/WhiskerDeflection'


def deflection_bag(path: Path, n: int) -> Path:
    """A bag of ``n`` WhiskerDeflection messages of 10 samples x 4 whiskers, 10 ms apart."""
    rng = np.random.default_rng(0)
    names = [f'r0w{i}' for i in range(4)]
    store = typestore()
    with BagWriter(path) as writer:
        topic = writer.add_topic('/whiskers/deflection', DEFLECTION)
        for i in range(n):
            msg = deflection_msg(i * 10_000_000, names, 0.001, rng.normal(size=(10, 4, 2)), 10 * i)
            writer.write(topic, i * 10_000_000, store.serialize_cdr(msg, DEFLECTION))
    return path


def with_bag_library(bag: Bag) -> int:
    """Bytes of every message, read with ``Bag.messages`` (rosbags)."""
    return sum(len(m.data) for m in bag.messages())


def with_mcap_library(bag: Bag) -> int:
    """Bytes of every message, read with the mcap library, file by file in log-time order."""
    total = 0
    for path in bag.files:
        with path.open('rb') as stream:
            for _, _, message in make_reader(stream).iter_messages(log_time_order=True):
                total += len(message.data)
    return total


def timed(read: Callable[[Bag], int], bag: Bag) -> tuple[float, int]:
    start = time.perf_counter()
    size = read(bag)
    return time.perf_counter() - start, size


def compare(bag: Bag, repeats: int) -> dict[str, object]:
    """Both readers on ``bag``, alternating (ABBA), ``repeats`` times each."""
    messages = sum(t.message_count for t in bag.metadata.topics)
    seconds: dict[str, list[float]] = {'rosbags': [], 'mcap': []}
    for i in range(repeats):
        order = [('rosbags', with_bag_library), ('mcap', with_mcap_library)]
        sizes = {}
        for name, read in order if i % 2 == 0 else order[::-1]:
            elapsed, sizes[name] = timed(read, bag)
            seconds[name].append(elapsed)
        if sizes['rosbags'] != sizes['mcap']:
            raise SystemExit(f'{bag.path}: the readers disagree ({sizes})')
    median = {name: statistics.median(s) for name, s in seconds.items()}
    return {
        'bag': str(bag.path.relative_to(ROOT) if bag.path.is_relative_to(ROOT) else bag.path.name),
        'messages': messages,
        'rosbags_msgs_per_s': round(messages / median['rosbags']),
        'mcap_msgs_per_s': round(messages / median['mcap']),
        'rosbags_over_mcap_time': round(median['rosbags'] / median['mcap'], 3),
        'seconds': {name: [round(x, 4) for x in s] for name, s in seconds.items()},
    }


def markdown(result: dict) -> str:
    lines = [
        '# Bag reading: the bag library (rosbags) against the mcap library',
        '',
        f'{result["repeats"]} alternating reads of each bag (every message, bytes summed); '
        f'{result["machine"]["cpus"]} CPUs, load {result["load_average"][0]:.2f} -> {result["load_average"][1]:.2f}.',
        '',
        '| bag | messages | rosbags [msg/s] | mcap [msg/s] | time, rosbags / mcap |',
        '|---|---|---|---|---|',
    ]
    for row in result['bags']:
        lines.append(
            f'| {row["bag"]} | {row["messages"]} | {row["rosbags_msgs_per_s"]} | {row["mcap_msgs_per_s"]} '
            f'| {row["rosbags_over_mcap_time"]:.2f} |'
        )
    return '\n'.join(lines) + '\n'


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--repeats', type=int, default=5)
    parser.add_argument('--messages', type=int, default=20_000)
    args = parser.parse_args()
    load_before = os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix='bench-bag-reader-') as tmp:
        bags = [open_bag(REFERENCE), open_bag(deflection_bag(Path(tmp) / 'deflection', args.messages))]
        rows = [compare(bag, args.repeats) for bag in bags]
    result = {
        'benchmark': 'bag_reader',
        'repeats': args.repeats,
        'bags': rows,
        'load_average': [load_before, os.getloadavg()[0]],
        'machine': {'cpus': os.cpu_count(), 'python': platform.python_version()},
    }
    out = ROOT / 'bench' / 'results'
    out.mkdir(parents=True, exist_ok=True)
    (out / 'bag_reader.json').write_text(json.dumps(result, indent=2) + '\n')
    (out / 'bag_reader.md').write_text(markdown(result))
    print(markdown(result))


if __name__ == '__main__':
    main()
