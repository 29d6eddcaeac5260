"""Binding the labelling page's socket (pbrl.feedback.human.server), without the server's dependencies: a low module, so
that pbrl.config.validate can check teacher.host and teacher.port before any compute."""

from __future__ import annotations

import errno
import socket


class BindError(OSError):
    """The configured host/port cannot be bound; the message names the config key."""


def bind(host: str, port: int, host_key: str = "teacher.host", port_key: str = "teacher.port") -> socket.socket:
    """A listening TCP socket on (host, port); port 0 picks a free one."""
    try:
        infos = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)
    except (socket.gaierror, UnicodeError, OverflowError) as err:
        raise BindError(f"{host_key}={host!r} cannot be bound: {err}") from err
    family, _, _, _, address = infos[0]
    sock = socket.socket(family, socket.SOCK_STREAM)
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    try:
        sock.bind(address)
    except OSError as err:
        sock.close()
        in_use = err.errno == errno.EADDRINUSE or (err.errno == errno.EACCES and port != 0)
        key, value = (port_key, port) if in_use else (host_key, host)
        raise BindError(f"{key}={value!r} cannot be bound on {host}: {err.strerror or err}") from err
    sock.listen(64)
    sock.setblocking(False)
    return sock


def check(host: str, port: int, host_key: str = "teacher.host", port_key: str = "teacher.port") -> None:
    """BindError naming the key unless (host, port) can be bound now (the socket is closed again)."""
    bind(host, port, host_key, port_key).close()
