"""rosbag2-compatible MCAP bags for RRRobot runs: one file, or a directory of pieces split
by size or duration; written by :class:`BagWriter`, read through the MCAP index by
:class:`BagReader`, which recovers what a damaged file still holds.

Only the tools that record, play and inspect runs import this package; the nodes do not.
"""

from rrrobot_bags.errors import BagError
from rrrobot_bags.reader import BagInfo, BagMessage, BagReader, TopicInfo
from rrrobot_bags.writer import BagWriter

__all__ = ["BagError", "BagInfo", "BagMessage", "BagReader", "BagWriter", "TopicInfo"]
