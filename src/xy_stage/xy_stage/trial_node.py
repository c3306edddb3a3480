"""The ``trial_runner`` node: runs a trial grid over ROS topics and writes the records.

Drives the ``sim`` (stage rig), ``xy_stage`` and ``mi_controller`` nodes through
:class:`xy_stage.trial_ros.RosTrialRunner`, saves the records to ``output`` (.npz, see
:func:`xy_stage.trial.save_records`) and exits. The controller settings recorded with each
trial are read from this node's own view of the ``xy_stage`` / ``mi_controller`` defaults, so
start all three with the same parameters file.
"""

from __future__ import annotations

import threading
from dataclasses import asdict

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from whisker_sim.launcher_link import end_with_launcher
from whisker_sim.ros_params import declare_defaults
from xy_stage.limits import load_stage_limits
from xy_stage.trial import ControlSettings, StageGeometry, TrialGrid, TrialProtocol, save_records
from xy_stage.trial_ros import RosTrialRunner


class TrialRunnerNode(Node):
    def __init__(self) -> None:
        super().__init__('trial_runner')
        p = declare_defaults(self, 'xy_stage', 'trial_runner')
        self.grid = TrialGrid.from_ranges(p['radial_range'], p['radial_count'], p['speed_range'],
                                          p['speed_count'], directions=p['directions'], repeats=p['repeats'])
        self.specs = self.grid.trials(seed=int(p['seed']), shuffle=bool(p['shuffle']))
        self.output = str(p['output'])
        from whisker_sim.config import load_robot_config

        config = load_robot_config()
        self.settings = ControlSettings.from_defaults()
        self.protocol = TrialProtocol(duration=float(p['duration']))
        self.runner = RosTrialRunner(self, limits=load_stage_limits(config), settings=self.settings,
                                     geometry=StageGeometry.from_robot_config(config), protocol=self.protocol,
                                     quantisation=float(config['stage_rig']['hall']['quantisation']),
                                     timeout=float(p['timeout']))
        self.error: BaseException | None = None
        self.done = threading.Event()

    def run(self) -> None:
        try:
            self.get_logger().info(f'running {len(self.specs)} trials')
            records = []
            for spec in self.specs:
                rec = self.runner.run_trial(spec)
                records.append(rec)
                self.get_logger().info(
                    f'trial {spec.index + 1}/{len(self.specs)}: r {spec.radial_distance * 1e3:.0f} mm, '
                    f'v {spec.speed * 1e3:.0f} mm/s, dir {spec.direction:+d}: '
                    f'peak {rec.peak_magnitude:.3f} V')
            metadata = {'grid': asdict(self.grid), 'settings': asdict(self.settings),
                        'protocol': asdict(self.protocol), 'path': 'ros'}
            save_records(self.output, records, metadata=metadata)
            self.get_logger().info(f'wrote {self.output}')
        except BaseException as exc:  # noqa: BLE001 - reported by main()
            self.error = exc
        finally:
            self.done.set()


def main(args: list[str] | None = None) -> None:
    end_with_launcher()
    rclpy.init(args=args)
    node = None
    code = 0
    try:
        node = TrialRunnerNode()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        worker = threading.Thread(target=node.run, daemon=True)
        worker.start()
        while rclpy.ok() and not node.done.is_set():
            executor.spin_once(timeout_sec=0.1)
        if node.error is not None:
            node.get_logger().error(f'trial run failed: {node.error}')
            code = 1
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    raise SystemExit(code)


if __name__ == '__main__':
    main()
