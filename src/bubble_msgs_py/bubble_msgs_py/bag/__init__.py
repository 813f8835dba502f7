"""rosbag2 bags (version 9, MCAP storage) on `rosbags`: writing, reading and salvage."""

from bubble_msgs_py.bag.errors import BagError
from bubble_msgs_py.bag.reader import BagMessage, BagReader, TopicInfo
from bubble_msgs_py.bag.writer import BagWriter

__all__ = ['BagError', 'BagMessage', 'BagReader', 'BagWriter', 'TopicInfo']
