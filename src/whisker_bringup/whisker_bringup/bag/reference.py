"""Record the reference bag: a few seconds of the G1 rig whisking against an object.

Starts ``whisker_sim sim`` (G1 rig, the given object, seeded), ``whisker_sim whisk_generator``
and the ``recorder`` (sim time, every topic) as separate processes, found as ``ros2 run``
finds them, records ``duration_s`` of simulated time, stops them cleanly and validates the bag
with :func:`whisker_bringup.bag.open_bag`. The bag's custom data holds the seed, the object
and the code version (``git describe``), so the committed file can be traced.

Usage: ``python -m whisker_bringup.bag.reference bags/reference/g1_hemicylinder_50 [--duration 4]``
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from whisker_bringup.bag.reader import open_bag
from whisker_common.package_files import package_executable

MAX_REFERENCE_BYTES = 2 * 1024 * 1024


def code_version() -> str:
    try:
        out = subprocess.run(
            ['git', 'describe', '--always', '--dirty'],
            capture_output=True,
            text=True,
            cwd=Path(__file__).resolve().parent,
            timeout=10,
        )
        return out.stdout.strip() or 'unknown'
    except (OSError, subprocess.SubprocessError):
        return 'unknown'


def yaml_string(text: str) -> str:
    """Quote ``text`` as a YAML string for a ``-p name:=value`` override (JSON would parse as a map)."""
    return "'" + text.replace("'", "''") + "'"


def _start(cmd: list[str], log_dir: Path, name: str) -> subprocess.Popen:
    log = (log_dir / f'{name}.log').open('wb')
    return subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc: subprocess.Popen, timeout: float = 15.0) -> int:
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
        if proc.poll() is not None:
            break
        os.killpg(proc.pid, sig)
        try:
            proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            continue
    return proc.returncode


def _wait_sim_time(
    duration_s: float, procs: list[tuple[subprocess.Popen, str]], log_dir: Path, *, timeout_s: float
) -> None:
    """Return once ``/clock`` has advanced ``duration_s`` past its first tick (processes must stay up)."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rosgraph_msgs.msg import Clock

    from whisker_common.qos import CLOCK

    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('reference_bag_timer', context=context)
    first: list[int] = []
    latest = [0]

    def on_clock(msg: Clock) -> None:
        stamp = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if not first:
            first.append(stamp)
        latest[0] = stamp

    node.create_subscription(Clock, '/clock', on_clock, CLOCK)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    deadline = time.monotonic() + timeout_s
    try:
        while not first or latest[0] - first[0] < duration_s * 1e9:
            executor.spin_once(timeout_sec=0.1)
            for proc, name in procs:
                if proc.poll() is not None:
                    raise RuntimeError(f'{name} exited with {proc.returncode}; see {log_dir}/{name}.log')
            if time.monotonic() > deadline:
                raise RuntimeError(f'/clock did not advance {duration_s} s in {timeout_s:.0f} s; see {log_dir}')
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def _recorder_command(output: Path, *, exclude_regex: str, custom: str) -> list[str]:
    """The recorder's command line: every topic but ``exclude_regex`` to ``output`` on sim time,
    with ``custom`` (JSON) as the bag's custom data."""
    return [
        str(package_executable('whisker_bringup', 'recorder')),
        str(output),
        '--ros-args',
        '-p',
        'use_sim_time:=true',
        '-p',
        f'exclude_regex:={yaml_string(exclude_regex)}',
        '-p',
        f'custom_data:={yaml_string(custom)}',
        '-p',
        'discovery_period_s:=0.1',
    ]


def _sim_command(*, object_name: str, seed: int) -> list[str]:
    """The simulator's command line: the G1 rig with ``object_name``, seeded, at real time."""
    return [
        str(package_executable('whisker_sim', 'sim')),
        '--ros-args',
        '-p',
        'rig:=g1',
        '-p',
        f'object:={object_name}',
        '-p',
        f'seed:={seed}',
        '-p',
        'real_time_factor:=1.0',
    ]


def _report_bag(output: Path) -> None:
    """Print the recorded bag's message count, duration, size and topics; warn on stderr when it
    is larger than MAX_REFERENCE_BYTES (too large to commit)."""
    bag = open_bag(output)
    size = sum(f.stat().st_size for f in output.iterdir())
    print(
        f'{output}: {bag.metadata.message_count} messages, {bag.metadata.duration_ns / 1e9:.2f} s, '
        f'{size / 1024:.0f} KiB; topics: {sorted(bag.topics)}'
    )
    if size > MAX_REFERENCE_BYTES:
        print(
            f'warning: {output} is larger than {MAX_REFERENCE_BYTES // 1024} KiB: shorten --duration or exclude topics',
            file=sys.stderr,
        )


def record_reference(
    output: str | os.PathLike[str],
    *,
    duration_s: float = 4.0,
    object_name: str = 'hemicylinder_50',
    seed: int = 1,
    exclude_regex: str = '^/(rosout|parameter_events)$',
) -> Path:
    """Record the reference bag to ``output`` (must not exist); returns its path.

    The recorder and the whisk generator are started, and given time to come up, before the
    simulator whose clock drives them; the simulator stops first and the recorder last.
    """
    output = Path(output)
    if output.exists():
        raise FileExistsError(f'{output} already exists; refusing to overwrite it')
    log_dir = Path(tempfile.mkdtemp(prefix='reference-bag-'))
    custom = json.dumps(
        {
            'seed': str(seed),
            'object': object_name,
            'rig': 'g1',
            'code_version': code_version(),
            'duration_s': str(duration_s),
        }
    )
    recorder = _start(_recorder_command(output, exclude_regex=exclude_regex, custom=custom), log_dir, 'recorder')
    time.sleep(2.0)
    generator = _start(
        [str(package_executable('whisker_sim', 'whisk_generator')), '--ros-args', '-p', 'use_sim_time:=true'],
        log_dir,
        'whisk_generator',
    )
    time.sleep(1.0)
    sim = _start(_sim_command(object_name=object_name, seed=seed), log_dir, 'sim')
    try:
        _wait_sim_time(
            duration_s,
            [(sim, 'sim'), (recorder, 'recorder'), (generator, 'whisk_generator')],
            log_dir,
            timeout_s=duration_s * 20 + 60.0,
        )
    finally:
        _stop(sim)
        _stop(generator)
        time.sleep(0.5)
        code = _stop(recorder)
    if code != 0:
        raise RuntimeError(f'recorder exited with {code}; see {log_dir}/recorder.log')
    _report_bag(output)
    return output


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m whisker_bringup.bag.reference', description=__doc__.split('\n')[0])
    parser.add_argument('output', help='bag directory to create, e.g. bags/reference/g1_hemicylinder_50')
    parser.add_argument('--duration', type=float, default=4.0, help='seconds of recording (real time factor 1)')
    parser.add_argument('--object', default='hemicylinder_50', help='object of the G1 scene')
    parser.add_argument('--seed', type=int, default=1)
    args = parser.parse_args(argv)
    try:
        record_reference(args.output, duration_s=args.duration, object_name=args.object, seed=args.seed)
    except (FileExistsError, FileNotFoundError, RuntimeError) as exc:
        print(f'reference: {exc}', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    sys.exit(main())
