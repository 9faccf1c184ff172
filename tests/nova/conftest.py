"""Fixtures for the Nova TCP tests: a fresh emulated controller on free loopback ports, a driver for it, and a
byte server that sends a crafted stream (for framing tests) over a real socket."""

from __future__ import annotations

import socket
import threading

import pytest

from drivers.dobot import NovaConfig, NovaDriver
from sim.nova_controller import ControllerConfig, NovaController
from stack.description import arm_spec

LOOPBACK = "127.0.0.1"


@pytest.fixture
def controller():
    with NovaController(ControllerConfig(dashboard_port=0, feedback_port=0, enable_s=0.05, power_on_s=0.2)) as c:
        yield c


@pytest.fixture
def nova_config(controller):
    def make(**changes) -> NovaConfig:
        # 0.5 s before feedback counts as stalled (default 0.1): other engineers' tests share these 2 cores and can
        # starve the in-process emulator that long. Tests of the stall itself set their own timeout.
        settings = dict(host=LOOPBACK, dashboard_port=controller.dashboard_port,
                        feedback_port=controller.feedback_port, enable_timeout_s=3.0, feedback_timeout_s=0.5)
        return NovaConfig(**{**settings, **changes})

    return make


@pytest.fixture
def make_driver(controller, nova_config):
    drivers = []

    def make(**changes) -> NovaDriver:
        driver = NovaDriver(arm_spec(controller.config.arm), nova_config(**changes))
        drivers.append(driver)
        return driver

    yield make
    for driver in drivers:
        driver.close()


class ByteServer:
    """Accepts one client on a free loopback port and sends it `chunks`, one sendall per chunk, then closes."""

    def __init__(self, chunks: list[bytes], close_after: bool = True):
        self.chunks, self.close_after = chunks, close_after
        self.server = socket.create_server((LOOPBACK, 0))
        self.port = self.server.getsockname()[1]
        self.received = bytearray()
        self.done = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def _serve(self) -> None:
        sock, _ = self.server.accept()
        sock.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        for chunk in self.chunks:
            sock.sendall(chunk)
        self.done.set()
        if self.close_after:
            sock.shutdown(socket.SHUT_WR)
        sock.settimeout(2.0)
        try:
            while data := sock.recv(4096):
                self.received += data
        except OSError:
            pass
        sock.close()

    def close(self) -> None:
        self.server.close()
        self._thread.join(timeout=2.0)


@pytest.fixture
def byte_server():
    servers = []

    def make(chunks: list[bytes], close_after: bool = True) -> ByteServer:
        server = ByteServer(chunks, close_after)
        servers.append(server)
        return server

    yield make
    for server in servers:
        server.close()
