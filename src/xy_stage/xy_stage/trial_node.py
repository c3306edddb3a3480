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

from whisker_common.node_parameters import declare_parameters
from whisker_common.runtime import EXIT_FAILURE, ConfigurationError, ManagedNode, run_node
from whisker_sim.config import load_robot_config
from xy_stage.limits import load_stage_limits
from xy_stage.trial import ControlSettings, StageGeometry, TrialGrid, TrialProtocol, save_records
from xy_stage.trial_ros import RosTrialRunner


class TrialRunnerNode(ManagedNode):
    """Runs the grid on a worker thread (its waits need the executor spinning) and ends the run."""

    def __init__(self) -> None:
        super().__init__('trial_runner')
        p = declare_parameters(self, 'xy_stage', 'trial_runner')
        try:
            self.grid = TrialGrid.from_ranges(
                p['radial_range'],
                p['radial_count'],
                p['speed_range'],
                p['speed_count'],
                directions=p['directions'],
                repeats=p['repeats'],
            )
        except ValueError as exc:
            raise ConfigurationError(f'trial_runner: {exc}') from None
        self.specs = self.grid.trials(seed=int(p['seed']), shuffle=bool(p['shuffle']))
        self.output = str(p['output'])
        config = load_robot_config()
        self.settings = ControlSettings.from_defaults()
        self.protocol = TrialProtocol(duration=float(p['duration']))
        self.runner = RosTrialRunner(
            self,
            limits=load_stage_limits(config),
            settings=self.settings,
            geometry=StageGeometry.from_robot_config(config),
            protocol=self.protocol,
            quantisation=config.stage_rig.hall.quantisation,
            timeout=float(p['timeout']),
        )
        self._worker = threading.Thread(target=self.run, name='trials', daemon=True)

    def on_start(self) -> None:
        self._worker.start()

    def run(self) -> None:
        try:
            log = self.get_logger()  # type: ignore[no-untyped-call]  # rclpy: Node.get_logger is unannotated
            log.info(f'running {len(self.specs)} trials')
            records = []
            for spec in self.specs:
                rec = self.runner.run_trial(spec)
                records.append(rec)
                log.info(
                    f'trial {spec.index + 1}/{len(self.specs)}: r {spec.radial_distance * 1e3:.0f} mm, '
                    f'v {spec.speed * 1e3:.0f} mm/s, dir {spec.direction:+d}: '
                    f'peak {rec.peak_magnitude:.3f} V'
                )
            metadata = {
                'grid': asdict(self.grid),
                'settings': asdict(self.settings),
                'protocol': asdict(self.protocol),
                'path': 'ros',
            }
            save_records(self.output, records, metadata=metadata)
            log.info(f'wrote {self.output}')
            self.request_exit()
        except Exception as exc:  # noqa: BLE001 - ends the run with exit code 1
            self.request_exit(EXIT_FAILURE, f'trial run failed: {type(exc).__name__}: {exc}')


def main(args: list[str] | None = None) -> int:
    return run_node(TrialRunnerNode, name='trial_runner', args=args)


if __name__ == '__main__':
    raise SystemExit(main())
