"""Building ``diagnostic_msgs`` messages from plain values."""

from __future__ import annotations

from typing import Any, Mapping

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

OK = DiagnosticStatus.OK
WARN = DiagnosticStatus.WARN
ERROR = DiagnosticStatus.ERROR

HARDWARE_ID = 'irst_gimbal'


def _text(value: Any) -> str:
    if isinstance(value, float):
        return f'{value:.6g}'
    return str(value)


def status(name: str, level: bytes, message: str,
           values: Mapping[str, Any]) -> DiagnosticStatus:
    """Return a DiagnosticStatus (``level`` one of OK, WARN, ERROR) with ``values`` in order."""
    return DiagnosticStatus(
        level=level, name=name, message=message, hardware_id=HARDWARE_ID,
        values=[KeyValue(key=k, value=_text(v)) for k, v in values.items()])


def array(stamp: Time, *statuses: DiagnosticStatus) -> DiagnosticArray:
    """Return a DiagnosticArray stamped ``stamp`` holding ``statuses``."""
    msg = DiagnosticArray()
    msg.header.stamp = stamp
    msg.status = list(statuses)
    return msg
