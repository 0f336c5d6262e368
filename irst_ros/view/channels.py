"""Foxglove channels of ROS 2 topics: CDR messages with their ``ros2msg`` schemas.

The schema of each channel is the message definition rosbag2 writes into a bag
(:func:`irst_ros.bag.msgdefs.full_definition`), so a live view and a bag show the
same types; Foxglove decodes the CDR with it, as it does for foxglove_bridge.
"""

from __future__ import annotations

from typing import Any

import foxglove

from irst_ros.bag.errors import BagError
from irst_ros.bag.msgdefs import full_definition

MESSAGE_ENCODING = 'cdr'
SCHEMA_ENCODING = 'ros2msg'


class ChannelTable:
    """One Foxglove channel per topic, created on first sight of the topic."""

    def __init__(self, context: foxglove.Context) -> None:
        self._context = context
        self.channels: dict[str, Any] = {}
        self.types: dict[str, str] = {}

    def add(self, topic: str, msgtype: str) -> Any:
        """Return the channel of ``topic`` (type ``pkg/msg/Type``), creating it.

        Raises
        ------
        BagError
            If the type's definition is not installed (the topic cannot be described).
        """
        if topic in self.channels:
            return self.channels[topic]
        schema = foxglove.Schema(name=msgtype, encoding=SCHEMA_ENCODING,
                                 data=full_definition(msgtype).encode())
        channel = foxglove.Channel(topic, schema=schema, message_encoding=MESSAGE_ENCODING,
                                   context=self._context)
        self.channels[topic] = channel
        self.types[topic] = msgtype
        return channel

    def close(self) -> None:
        for channel in self.channels.values():
            channel.close()
        self.channels.clear()


__all__ = ['BagError', 'ChannelTable', 'MESSAGE_ENCODING', 'SCHEMA_ENCODING']
