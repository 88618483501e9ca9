"""A client of the Foxglove WebSocket protocol (``foxglove.sdk.v1``), for the tests: it
subscribes to every channel a server advertises and decodes what it receives: JSON held to
the JSON Schema the server advertised, protobuf with the schema it advertised (a
FileDescriptorSet)."""

from __future__ import annotations

import asyncio
import base64
import json
import re
import socket
import struct
import time

import jsonschema
import websockets
from google.protobuf import descriptor_pb2
from google.protobuf import descriptor_pool
from google.protobuf import message_factory

SUBPROTOCOL = 'foxglove.sdk.v1'
MESSAGE_DATA = 0x01


def free_port() -> int:
    """A TCP port of 127.0.0.1 free now."""
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


def _not_json(constant: str):
    raise ValueError(f'{constant} is not JSON')


BAG_SERIES = re.compile(r'/episode/status\.values\[:\]\{key=="(\w+)"\}\.value')
"""A layout's plot series of a bag opened as a file: the sim's status, by key."""


def bag_series(layout: dict) -> list[str]:
    """The status keys that a layout's plots read from a bag opened as a file."""
    return [m[1] for panel in layout['configById'].values() for path in panel.get('paths', ())
            if (m := BAG_SERIES.fullmatch(path['value']))]


def decoder(channel: dict):
    """The decoder of one advertised channel's messages."""
    if channel['encoding'] == 'json':
        # A client takes the fields from the schema: a channel without one shows nothing in
        # a panel that reads it by its fields (Lichtblick's raw messages).
        assert channel['schemaEncoding'] == 'jsonschema' and channel['schema'], channel
        schema = json.loads(channel['schema'])
        jsonschema.Draft202012Validator.check_schema(schema)
        validator = jsonschema.Draft202012Validator(schema)

        def decode(data: bytes):
            value = json.loads(data, parse_constant=_not_json)  # a browser's JSON.parse fails
            validator.validate(value)
            return value

        return decode
    files = descriptor_pb2.FileDescriptorSet.FromString(base64.b64decode(channel['schema']))
    pool = descriptor_pool.DescriptorPool()
    for file in files.file:
        pool.Add(file)
    return message_factory.GetMessageClass(
        pool.FindMessageTypeByName(channel['schemaName'])).FromString


async def connect(port: int, timeout: float):
    """A connection, retried until the server answers or ``timeout`` passes."""
    end = time.monotonic() + timeout
    while True:
        try:
            return await websockets.connect(f'ws://127.0.0.1:{port}',
                                            subprotocols=[SUBPROTOCOL], open_timeout=5)
        except (OSError, websockets.InvalidHandshake, asyncio.TimeoutError):
            if time.monotonic() > end:
                raise
            await asyncio.sleep(0.2)


async def collect(ws, until, timeout: float, subscribed=None) -> dict[str, list]:
    """Subscribe to every channel advertised and decode messages, by topic, until
    ``until(messages)`` holds, the server closes or ``timeout`` passes; ``subscribed()`` is
    called after each subscription sent."""
    channels, subscriptions, messages = {}, {}, {}
    end = time.monotonic() + timeout
    while time.monotonic() < end and not until(messages):
        try:
            frame = await asyncio.wait_for(ws.recv(), timeout=0.5)
        except asyncio.TimeoutError:
            continue
        except websockets.ConnectionClosed:
            break
        if isinstance(frame, str):
            op = json.loads(frame)
            if op['op'] == 'advertise':
                new = []
                for channel in op['channels']:
                    channels[channel['id']] = channel
                    sid = len(subscriptions) + 1
                    subscriptions[sid] = (channel['topic'], decoder(channel))
                    new.append({'id': sid, 'channelId': channel['id']})
                await ws.send(json.dumps({'op': 'subscribe', 'subscriptions': new}))
                if subscribed is not None:
                    subscribed()
        elif frame[0] == MESSAGE_DATA:
            sid, log_time = struct.unpack_from('<IQ', frame, 1)
            topic, decode = subscriptions[sid]
            messages.setdefault(topic, []).append((log_time, decode(frame[13:])))
    return messages
