"""What the perception nodes share: deflection-stream buffering, time stamps, the reference model.

Both nodes (``decision`` and ``template_classifier``) buffer ``whiskers/deflection`` by sample
time (:class:`DeflectionBuffer`). They run through :func:`whisker_common.runtime.run_node`.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol

from whisker_common.package_files import share_dir
from whisker_common.stamps import time_ns
from whisker_perception.segmentation import SampleBuffer, sample_times_ns, unpack_samples

#: The reference histogram model installed with the package (``share/whisker_perception/models``):
#: trained on the lepora2012 sweeps of the realistic robot (`train_tracking_model`).
REFERENCE_MODEL_NAME = 'lepora2012_model.npz'


def reference_model_path() -> Path:
    """The installed reference model: the decision node's model when ``model_path`` is ''."""
    return share_dir('whisker_perception') / 'models' / REFERENCE_MODEL_NAME


class Logger(Protocol):
    """What :meth:`DeflectionBuffer.append_or_drop` needs of a node's logger."""

    def error(self, message: str) -> Any: ...


class DeflectionBuffer(SampleBuffer):
    """A :class:`SampleBuffer` fed with ``WhiskerDeflection`` messages; remembers the sample period."""

    def __init__(self) -> None:
        super().__init__()
        self.period_ns = 1_000_000

    def append_message(self, msg: Any) -> None:
        """Append a message's samples at their sample times; ValueError (buffer unchanged) if malformed."""
        n = int(msg.num_samples)
        names = tuple(msg.whisker_names)
        times = sample_times_ns(time_ns(msg.header.stamp), float(msg.sample_period), n)
        self.append(names, times, unpack_samples(msg.hall_x, msg.hall_y, len(names), n))
        self.period_ns = round(float(msg.sample_period) * 1e9)

    def append_or_drop(self, msg: Any, logger: Logger) -> bool:
        """Append a message's samples (:meth:`append_message`); a malformed one is logged and dropped.

        Both nodes go on with the stream past a bad message rather than stop; returns whether the
        message was taken (and there is anything new to process).
        """
        try:
            self.append_message(msg)
        except ValueError as exc:
            logger.error(f'dropping a whiskers/deflection message: {exc}')
            return False
        return True
