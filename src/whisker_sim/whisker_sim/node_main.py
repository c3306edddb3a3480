"""The ``main()`` of every node of the stack, written once.

The ros2/examples pattern: initialise rclpy, build the node, spin it (on the given executor),
treat Ctrl-C and an external shutdown as a normal end, and always destroy the node and shut
rclpy down.
"""

from __future__ import annotations

from collections.abc import Callable

import rclpy
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.node import Node

from whisker_sim.launcher_link import end_with_launcher


def run_node(
    make_node: Callable[[], Node],
    *,
    args: list[str] | None = None,
    executor: Callable[[], Executor] | None = None,
) -> None:
    """Create the node with ``make_node`` and spin it until shutdown."""
    end_with_launcher()
    rclpy.init(args=args)
    node = None
    try:
        node = make_node()
        if executor is None:
            rclpy.spin(node)
        else:
            spinner = executor()
            spinner.add_node(node)
            spinner.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
