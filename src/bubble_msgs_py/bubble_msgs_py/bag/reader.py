"""A rosbag2 reader that streams typed messages by topic and time window.

A complete bag (metadata.yaml and an indexed MCAP file) is read through rosbags. A bag
whose recorder was killed has no metadata.yaml and no MCAP summary, and its last chunk may
be cut short: it is salvaged by scanning the MCAP records in order with the `mcap`
package, keeping every complete chunk (`recovered` is then True and `warnings` says what
was lost). Anything else fails with one `BagError` line that names the file.
"""

from dataclasses import dataclass, field
from pathlib import Path

from bubble_msgs_py.bag.errors import BagError
from bubble_msgs_py.contract import ContractError
from bubble_msgs_py.msg_types import message_class
from bubble_msgs_py.qos import from_bag
from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rclpy.serialization import deserialize_message
from rosbags.rosbag2 import Reader, ReaderError
from rosbags.rosbag2.metadata import parse_qos

MCAP_MAGIC = b'\x89MCAP0\r\n'


@dataclass
class TopicInfo:
    """A topic in a bag: its type, message count and the offered QoS (`QosSpec`s)."""

    msg_type: str
    count: int = 0
    offered_qos: list = field(default_factory=list)


@dataclass(frozen=True)
class BagMessage:
    """One message: its topic, type, receive time (ns) and the message or its bytes."""

    topic: str
    msg_type: str
    timestamp_ns: int
    data: object


def _mcap_files(path):
    if path.is_file():
        return [path]
    if not path.is_dir():
        raise BagError(f'{path}: no such bag')
    files = sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path}: no .mcap file in the bag directory')
    return files


class BagReader:
    """Read a rosbag2 MCAP bag: a bag directory, or one .mcap file.

    Raises:
        BagError: the path is no bag, or holds no readable MCAP data.
    """

    def __init__(self, path):
        self.path = Path(path)
        self.recovered = False
        self.warnings = []
        self.topics = {}
        self.custom_data = {}
        self.time_span_ns = (0, 0)  # the first and last message's log time
        self._classes = {}
        self._reader = None
        try:
            self._open_indexed()
        except Exception as err:  # noqa: B902 - rosbags fails on damaged files in many ways
            self._reason = f'{type(err).__name__}: {err}' if str(err) else type(err).__name__
            self._reader = None
            self._open_salvaged()

    def _open_indexed(self):
        reader = Reader(self.path)
        reader.open()
        self._reader = reader
        self.custom_data = dict(getattr(reader.storage.metadata, 'custom', None) or {})
        if reader.message_count:
            self.time_span_ns = (reader.start_time, reader.end_time)
        for connection in reader.connections:
            info = self.topics.setdefault(connection.topic, TopicInfo(connection.msgtype))
            info.count += connection.msgcount
            info.offered_qos.extend(
                from_bag(q) for q in connection.ext.offered_qos_profiles)

    def _open_salvaged(self):
        self.recovered = True
        self._files = _mcap_files(self.path)
        counted, first, last = False, None, None
        for msg_topic, msg_type, stamp, _ in self._scan():
            counted = True
            self.topics.setdefault(msg_topic, TopicInfo(msg_type)).count += 1
            first = stamp if first is None else min(first, stamp)
            last = stamp if last is None else max(last, stamp)
        if counted:
            self.time_span_ns = (first, last)
        if not counted and not self.topics:
            raise BagError(f'{self.path}: not a readable rosbag2 MCAP bag ({self._reason})')

    def _scan(self):
        """Yield (topic, type, log time ns, bytes) from the MCAP records, in file order."""
        for mcap_path in self._files:
            with open(mcap_path, 'rb') as stream:
                if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
                    raise BagError(f'{mcap_path}: not an MCAP file (bad magic)')
                stream.seek(0)
                schemas, channels = {}, {}
                records = StreamReader(stream, validate_crcs=True,
                                       record_size_limit=1 << 30).records
                try:
                    for record in records:
                        if isinstance(record, Schema):
                            schemas[record.id] = record.name
                        elif isinstance(record, Channel):
                            channels[record.id] = record.topic
                            if record.topic not in self.topics:
                                self.topics[record.topic] = TopicInfo(
                                    schemas.get(record.schema_id, ''), 0,
                                    _offered_qos(record.metadata))
                        elif isinstance(record, Message) and record.channel_id in channels:
                            topic = channels[record.channel_id]
                            yield topic, self.topics[topic].msg_type, record.log_time, record.data
                except Exception as err:  # noqa: B902 - damaged data fails in many ways
                    # (McapError, EOFError, ZstdError, OverflowError, ...): keep what came
                    detail = f'{type(err).__name__}: {err}' if str(err) else type(err).__name__
                    note = (f'{mcap_path}: data ends early or is damaged ({detail}; the '
                            'recorder did not close the bag?); kept every complete chunk '
                            'before it')
                    if note not in self.warnings:
                        self.warnings.append(note)

    @property
    def message_count(self):
        """The number of messages in the bag."""
        return sum(info.count for info in self.topics.values())

    def messages(self, topics=None, start_ns=None, stop_ns=None, raw=False):
        """Stream messages in time order (file order for a salvaged bag).

        Args:
            topics: topic names to read; None reads every topic.
            start_ns: keep messages received at or after this time (ns), if given.
            stop_ns: keep messages received before this time (ns), if given.
            raw: yield the CDR bytes instead of deserialized messages.

        Yields:
            `BagMessage`; `data` is an rclpy message of the recorded type, or bytes.

        Raises:
            BagError: a message that does not deserialize as its recorded type.
        """
        wanted = None if topics is None else set(topics)
        unknown = set() if wanted is None else wanted - set(self.topics)
        if unknown:
            raise BagError(f'{self.path}: no topic(s) {sorted(unknown)} in the bag')
        for topic, msg_type, stamp, data in self._iter_raw(wanted, start_ns, stop_ns):
            yield BagMessage(topic, msg_type, stamp,
                             bytes(data) if raw else self._deserialize(topic, msg_type, data))

    def _iter_raw(self, wanted, start_ns, stop_ns):
        if self._reader is not None:
            connections = [c for c in self._reader.connections
                           if wanted is None or c.topic in wanted]
            try:
                for connection, stamp, data in self._reader.messages(
                        connections, start=start_ns, stop=stop_ns):
                    yield connection.topic, connection.msgtype, stamp, data
            except Exception as err:  # noqa: B902 - damaged chunks fail in many ways
                # (ReaderError, ZstdError, struct.error, ...): one line naming the file
                raise BagError(f'{self.path}: corrupt data: {type(err).__name__}: '
                               f'{err}') from None
            return
        for topic, msg_type, stamp, data in self._scan():
            if wanted is not None and topic not in wanted:
                continue
            if (start_ns is not None and stamp < start_ns) or (
                    stop_ns is not None and stamp >= stop_ns):
                continue
            yield topic, msg_type, stamp, data

    def decode(self, message):
        """Return the deserialized message of a `BagMessage` read with raw=True.

        Raises:
            BagError: the bytes are not a valid message of the recorded type.
        """
        return self._deserialize(message.topic, message.msg_type, message.data)

    def _deserialize(self, topic, msg_type, data):
        try:
            cls = self._classes.get(msg_type) or self._classes.setdefault(
                msg_type, message_class(msg_type))
        except ContractError as err:
            raise BagError(f'{self.path}: {err}') from None
        try:
            return deserialize_message(bytes(data), cls)
        except Exception as err:  # noqa: B902 - rclpy raises plain Exceptions here
            raise BagError(
                f'{self.path}: a message on {topic} is not a valid {msg_type}: {err}') from None

    def close(self):
        """Release the files."""
        if self._reader is not None and self._reader.is_open:
            self._reader.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _offered_qos(channel_metadata):
    try:
        return [from_bag(q) for q in parse_qos(channel_metadata.get('offered_qos_profiles', ''))]
    except (ValueError, KeyError, TypeError, ReaderError):
        return []
