"""A rosbag2 writer: version 9 metadata, MCAP storage, zstd-compressed chunks, QoS metadata.

Built on rosbags' Writer. Chunks are closed and flushed to the file at least every
`flush_period_s` (and whenever one reaches 1 MiB), so a recorder that is killed loses at
most the chunk it was filling; `BagReader` recovers everything flushed before the kill.
"""

from pathlib import Path
import time

from bubble_msgs_py.bag.errors import BagError
from bubble_msgs_py.bag.typestore import message_definition
from bubble_msgs_py.qos import to_bag
from rosbags.rosbag2 import StoragePlugin, Writer, WriterError
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

BAG_VERSION = 9


class BagWriter:
    """Write serialized ROS 2 messages into a new rosbag2 directory.

    Args:
        path: the bag directory to create (must not exist).
        compress: zstd-compress each MCAP chunk (the rosbag2 `zstd_fast` preset does too).
        flush_period_s: the longest time written messages stay in memory, seconds.
        clock: the monotonic clock used for the flush period (seconds).
    """

    def __init__(self, path, compress=True, flush_period_s=1.0, clock=time.monotonic):
        self.path = Path(path)
        self._connections = {}
        self._flush_period_s = float(flush_period_s)
        self._clock = clock
        try:
            self._writer = Writer(self.path, version=BAG_VERSION,
                                  storage_plugin=StoragePlugin.MCAP)
            if compress:
                self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
            self._writer.open()
        except (WriterError, OSError) as err:
            raise BagError(f'{self.path}: cannot create bag: {err}') from None
        self._last_flush = clock()
        self.message_count = 0

    @property
    def topics(self):
        """The names of the topics added so far."""
        return list(self._connections)

    def add_topic(self, topic, msg_type, offered_qos=()):
        """Register a topic before writing to it.

        Args:
            topic: topic name.
            msg_type: ROS 2 interface name, e.g. 'sensor_msgs/msg/Image'.
            offered_qos: the publishers' `QosSpec`s, stored as offered_qos_profiles.
        """
        if topic in self._connections:
            raise BagError(f'{self.path}: topic {topic} was already added')
        msgdef, rihs01 = message_definition(msg_type)
        self._connections[topic] = self._writer.add_connection(
            topic, msg_type, msgdef=msgdef, rihs01=rihs01,
            offered_qos_profiles=[to_bag(spec) for spec in offered_qos])

    def write(self, topic, timestamp_ns, data):
        """Append one CDR-serialized message (bytes) received at `timestamp_ns`."""
        try:
            connection = self._connections[topic]
        except KeyError:
            raise BagError(f'{self.path}: topic {topic} was not added') from None
        self._writer.write(connection, int(timestamp_ns), data)
        self.message_count += 1
        if self._clock() - self._last_flush >= self._flush_period_s:
            self.flush()

    def set_custom_data(self, key, value):
        """Store a string key/value pair in the bag's metadata (custom_data)."""
        self._writer.set_custom_data(key, str(value))

    def flush(self):
        """Close the chunk being filled and push it to the operating system."""
        # rosbags exposes no flush; its MCAP storage closes a chunk in close_chunk().
        storage = self._writer.storage
        if storage is not None and storage.chunk.bio.tell():
            storage.close_chunk()
            storage.bio.flush()
        self._last_flush = self._clock()

    def close(self):
        """Write the MCAP summary and metadata.yaml; the bag is complete afterwards."""
        if self._writer.storage is not None:
            self._writer.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
