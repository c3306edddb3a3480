"""Benchmark of the bag recorder and player (results: bench/results/bag.json).

* Recorder ceiling: a publisher (this process) sends WhiskerDeflection messages (4 whiskers x
  10 samples, as the simulator batches them) at a ladder of rates for a few seconds each; at each
  rate a fresh consumer of each kind in turn counts what it received (interleaved, so both
  kinds see the same machine load). The consumers are (a) a raw rclpy
  subscription that discards what it gets (the ceiling of any rclpy subscriber here) and (b) the
  ``recorder`` node. The sustained rate of each is the highest rate with zero messages lost.
* Writer: ``BagWriter.write`` of pre-serialized messages in-process (no DDS).
* Replay: the ``player`` at ``rate:=0`` (as fast as possible) on a bag of the same messages.

Usage: ``python bench/bench_bag.py [--quick]``
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve()
TOPIC = 'bench/deflection'


def discard_consumer() -> None:
    """Raw subscription that drops every message; prints the count when interrupted."""
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    from whisker_common.qos import SENSOR_STREAM
    from whisker_interfaces.msg import WhiskerDeflection

    rclpy.init()
    node = rclpy.create_node('discard_consumer')
    count = [0]

    def on_message(data: bytes) -> None:
        count[0] += 1

    node.create_subscription(WhiskerDeflection, TOPIC, on_message, SENSOR_STREAM, raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    print(f'received {count[0]}', flush=True)
    rclpy.try_shutdown()


def sample_message():
    from whisker_interfaces.msg import WhiskerDeflection

    return WhiskerDeflection(
        whisker_names=['r0w0', 'r0w1', 'r0w2', 'r0w3'],
        sample_period=0.001,
        num_samples=10,
        hall_x=[0.1] * 40,
        hall_y=[0.2] * 40,
    )


def run_level(node, pub, kind: str, rate: float, seconds: float, workdir: Path) -> dict:
    """Publish at ``rate`` for ``seconds`` to a fresh consumer of ``kind``; return sent/received."""
    from whisker_common.launcher_link import child_environment

    env = child_environment()  # the recorder ends with this process, also if it is killed
    log = (workdir / f'{kind}_{int(rate)}.log').open('w+b')
    if kind == 'discard':
        cmd = [sys.executable, str(HERE), '--consume']
    else:
        bag = workdir / f'bag_{int(rate)}'
        exe = ROOT / 'ros2_ws/install/whisker_bringup/lib/whisker_bringup/recorder'
        cmd = [str(exe), str(bag), '--ros-args', '-p', f'topics:=[{TOPIC}]', '-p', 'discovery_period_s:=0.2']
    proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=env, start_new_session=True)
    deadline = time.monotonic() + 60
    while pub.get_subscription_count() < 1:
        if time.monotonic() > deadline:
            raise RuntimeError(f'{kind} consumer never subscribed')
        time.sleep(0.05)
    time.sleep(1.0)
    msg = sample_message()
    n = int(rate * seconds)
    start = time.monotonic()
    for i in range(n):
        msg.first_sample_index = i * 10
        pub.publish(msg)
        wait = start + (i + 1) / rate - time.monotonic()
        if wait > 0:
            time.sleep(wait)
    achieved = n / (time.monotonic() - start)
    time.sleep(3.0)  # let the consumer drain its queue
    os.killpg(proc.pid, signal.SIGINT)
    proc.wait(timeout=60)
    log.seek(0)
    if kind == 'discard':
        match = re.search(rb'received (\d+)', log.read())
        received = int(match.group(1)) if match else -1
    else:
        from whisker_bringup.bag import open_bag

        received = open_bag(bag).metadata.message_count
    return {
        'rate_target': rate,
        'rate_achieved': round(achieved, 1),
        'sent': n,
        'received': received,
        'lost': n - received,
    }


def ladders(kinds: list[str], rates: list[float], seconds: float, workdir: Path) -> dict[str, dict]:
    """Climb the rate ladder with every consumer kind in turn at each rate (same load for all),
    dropping a kind after its first lossy level."""
    import rclpy

    from whisker_common.qos import SENSOR_STREAM
    from whisker_interfaces.msg import WhiskerDeflection

    rclpy.init()
    node = rclpy.create_node('bench_publisher')
    pub = node.create_publisher(WhiskerDeflection, TOPIC, SENSOR_STREAM)
    levels: dict[str, list[dict]] = {kind: [] for kind in kinds}
    try:
        for rate in rates:
            active = [k for k in kinds if not levels[k] or levels[k][-1]['lost'] == 0]
            if not active:
                break
            for kind in active:
                level = run_level(node, pub, kind, rate, seconds, workdir)
                levels[kind].append(level)
                print(f'{kind:8s} {level}', flush=True)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    result = {}
    for kind, runs in levels.items():
        lossless = [lv['rate_achieved'] for lv in runs if lv['lost'] == 0]
        result[kind] = {'levels': runs, 'sustained_msgs_per_s': max(lossless) if lossless else 0.0}
    return result


def writer_throughput(n: int, workdir: Path) -> float:
    from rclpy.serialization import serialize_message

    from whisker_bringup.bag import BagWriter

    data = serialize_message(sample_message())
    with BagWriter(workdir / 'writer') as writer:
        topic = writer.add_topic('/' + TOPIC, 'whisker_interfaces/msg/WhiskerDeflection')
        start = time.perf_counter()
        for i in range(n):
            writer.write(topic, 1_000_000 * i, data)
        elapsed = time.perf_counter() - start
    return n / elapsed


def replay_throughput(n: int, workdir: Path) -> dict:
    from rclpy.serialization import serialize_message

    from whisker_bringup.bag import BagWriter

    bag = workdir / 'replay'
    data = serialize_message(sample_message())
    with BagWriter(bag) as writer:
        topic = writer.add_topic('/' + TOPIC, 'whisker_interfaces/msg/WhiskerDeflection')
        for i in range(n):
            writer.write(topic, 1_000_000 * i, data)
    exe = ROOT / 'ros2_ws/install/whisker_bringup/lib/whisker_bringup/player'
    cmd = [str(exe), str(bag), '--ros-args', '-p', 'rate:=0.0', '-p', 'allow_other_clock:=true']
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=600)
    match = re.search(r'played (\d+) messages in ([\d.]+) s', out.stdout + out.stderr)
    if not match:
        raise RuntimeError(f'player output without a summary:\n{out.stdout}{out.stderr}')
    played, seconds = int(match.group(1)), float(match.group(2))
    return {
        'messages': played,
        'seconds': seconds,
        'msgs_per_s': round(played / seconds, 1),
        'note': 'rate:=0, /clock published before every message, no subscriber',
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--quick', action='store_true', help='fewer, shorter levels')
    parser.add_argument('--consume', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.consume:
        discard_consumer()
        return
    rates = (
        [1000.0, 2000.0, 4000.0, 6000.0]
        if args.quick
        else [1000.0, 2000.0, 3000.0, 4000.0, 5000.0, 6000.0, 7000.0, 8000.0, 10000.0]
    )
    seconds = 2.0 if args.quick else 4.0
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory(prefix='bench-bag-') as tmp:
        workdir = Path(tmp)
        results = ladders(['discard', 'recorder'], rates, seconds, workdir)
        discard, recorder = results['discard'], results['recorder']
        ceiling = discard['sustained_msgs_per_s']
        from rclpy.serialization import serialize_message

        size = len(serialize_message(sample_message()))
        result = {
            'machine': {
                'cpus': os.cpu_count(),
                'python': platform.python_version(),
                'rmw': os.environ.get('RMW_IMPLEMENTATION', ''),
            },
            'message': f'WhiskerDeflection, 4 whiskers x 10 samples ({size} bytes CDR)',
            'seconds_per_level': seconds,
            'raw_discard_subscription': discard,
            'recorder': recorder,
            'recorder_vs_ceiling': round(recorder['sustained_msgs_per_s'] / ceiling, 3) if ceiling else None,
            'bag_writer_msgs_per_s': round(writer_throughput(50_000, workdir), 1),
            'replay': replay_throughput(20_000, workdir),
        }
    out = ROOT / 'bench' / 'results' / 'bag.json'
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps(result, indent=2) + '\n')
    print(json.dumps(result, indent=2))


if __name__ == '__main__':
    main()
