"""MQTT plumbing (paho-mqtt 2): broker addresses, topics, connected clients.

Topics follow VDA 5050 6.3: ``uagv/v2/<manufacturer>/<serialNumber>/<topic>``.
"""

from __future__ import annotations

import threading
from typing import Any
from urllib.parse import urlparse

from agvplan.errors import InputError

__all__ = ["INTERFACE", "parse_broker", "topic", "connect_client"]

INTERFACE = "uagv/v2"


def parse_broker(url: str) -> tuple[str, int]:
    """``mqtt://HOST:PORT`` -> ``(host, port)`` (port 1883 when left out)."""
    u = urlparse(url)
    if u.scheme != "mqtt" or not u.hostname:
        raise InputError(f"broker must be mqtt://HOST:PORT, got {url!r}")
    try:
        port = u.port or 1883
    except ValueError:
        raise InputError(f"broker {url!r}: bad port") from None
    return u.hostname, port


def topic(manufacturer: str, serial: str, name: str) -> str:
    return f"{INTERFACE}/{manufacturer}/{serial}/{name}"


def connect_client(client_id: str, host: str, port: int, *, will: tuple[str, str] | None = None,
                   timeout: float = 5.0) -> Any:
    """A connected paho client with its network loop running; :class:`InputError` if the
    broker cannot be reached."""
    import paho.mqtt.client as mqtt

    client = mqtt.Client(mqtt.CallbackAPIVersion.VERSION2, client_id=client_id, protocol=mqtt.MQTTv311)
    if will is not None:
        client.will_set(will[0], will[1], qos=1, retain=True)
    up = threading.Event()
    client.on_connect = lambda c, u, f, rc, p=None: up.set() if not rc.is_failure else None
    try:
        client.connect(host, port, keepalive=5)
    except (OSError, ValueError) as exc:
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InputError(f"cannot reach the MQTT broker at mqtt://{host}:{port}: {reason}") from None
    client.loop_start()
    if not up.wait(timeout):
        client.loop_stop()
        raise InputError(f"the MQTT broker at mqtt://{host}:{port} did not accept the connection")
    return client
