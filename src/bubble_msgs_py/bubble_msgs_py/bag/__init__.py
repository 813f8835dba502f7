"""rosbag2 bags on `rosbags`: writing (MCAP), reading (MCAP or sqlite3), salvage, cell bags."""

from bubble_msgs_py.bag.cell_bag import CellBag, CellBagSettings
from bubble_msgs_py.bag.errors import BagError
from bubble_msgs_py.bag.reader import BagMessage, BagReader, TopicInfo
from bubble_msgs_py.bag.writer import BagWriter

__all__ = ['BagError', 'BagMessage', 'BagReader', 'BagWriter', 'CellBag', 'CellBagSettings',
           'TopicInfo']
