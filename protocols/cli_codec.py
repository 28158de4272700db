"""A decoder for zenoh-cli: ``zenoh subscribe -k 'fleet/**' --decoder fleet`` prints every fleet
message as one line of JSON.

Registered through zenoh-cli's entry point group ``zenoh_cli.codecs.decoders`` (name
``fleet``, see pyproject.toml). MessagePack messages print as
:func:`protocols.messages.readable` (arrays as lists); MAVLink frames as their message type,
system id and fields; anything else as what was wrong with it.
"""

from __future__ import annotations

import json
import math

from protocols.messages import MessageRejected, readable


def _plain(value):
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    if isinstance(value, (bytes, bytearray)):
        return value.decode(errors="replace").rstrip("\x00")
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def decode(key: str, value: bytes) -> str:
    """One line of JSON for a sample (zenoh-cli's decoder signature).

    Parameters
    ----------
    key : str or zenoh.KeyExpr
        The sample's key (zenoh-cli passes a ``KeyExpr``).
    value : bytes
        Its payload.

    Returns
    -------
    str
        The message as JSON, a MAVLink frame's type and fields, or what was wrong with it.
    """
    key = str(key)
    value = bytes(value)
    if key.endswith("/mavlink"):
        from protocols.mavlink_codec import MavlinkReceiver
        frames = MavlinkReceiver().parse(value)
        if not frames:
            return json.dumps({"key": key, "mavlink": "unparsable", "bytes": len(value)})
        m = frames[0]
        fields = {k: _plain(v) for k, v in m.to_dict().items() if k != "mavpackettype"}
        return json.dumps({"key": key, "mavlink": m.get_type(), "system": m.get_srcSystem(),
                           "fields": fields})
    try:
        return json.dumps({"key": key, **readable(value)})
    except MessageRejected as exc:
        return json.dumps({"key": key, "invalid": exc.reason, "bytes": len(value)})
