"""rosbag2 (Jazzy) MCAP bags without rosbag2: write, read, validate and reindex them.

ROS-free (needs only rosbags, ``mcap``, ``zstandard`` and PyYAML), so training and evaluation
code can read the bags a user records without a ROS installation. Files are written with the
``mcap`` library (time-based flushing, splitting) and read with rosbags' reader. The recorder
and player nodes of this package are thin wrappers around it.
"""

from whisker_bringup.bag.metadata import BagError, BagMetadata, FileInformation, TopicMetadata
from whisker_bringup.bag.reader import Bag, BagMessage, open_bag, read_all, scan_mcap
from whisker_bringup.bag.writer import BagWriter

__all__ = [
    'Bag',
    'BagError',
    'BagMessage',
    'BagMetadata',
    'BagWriter',
    'FileInformation',
    'TopicMetadata',
    'open_bag',
    'read_all',
    'scan_mcap',
]
