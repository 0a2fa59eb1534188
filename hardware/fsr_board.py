"""Interface LeafSystem of the FSR board (paper 000, sections 2.5 and 2.7; hardware/PROTOCOL.md).

One Arduino per PG70 gripper reads two FSR 402 dividers with its 10-bit ADC at 100 Hz and sends
FSR_SAMPLE frames (two counts, V = count * 5 / 1024) over USB serial. ``SerialFsrBoard`` opens the
port with pyserial, performs the HELLO/VERSION handshake (PROTOCOL.md, "Handshake": 0x00 + HELLO,
repeated every 100 ms, at most 5 times, 500 ms in all), then reads on a background thread that keeps
the newest in-order sample under a lock (late, reordered frames are counted, not used) and sends a
HEARTBEAT every 20 ms.

Output ports (sample-and-hold state outputs, refreshed by a periodic discrete update every
``update_period`` [s], default 0.01 = the board's rate, and at initialisation; each refresh copies
the reader's newest sample and computes the ages from the host's monotonic wall clock, not from the
context time, so the outputs are deterministic functions of the context between refreshes):

  ``fsr_voltage`` (2) [V]  the two divider voltages, count * adc_reference / 2^adc_bits (the same
                           name, size and meaning as ``Fsr402Sensor.fsr_voltage``)
  ``stale``       (1) [s]  age of the last good frame (VERSION counts: right after the handshake
                           the age runs from it)
  ``errors``      (1) [-]  decoder error total (``ErrorCounts.total()``: cobs, length, crc, version,
                           unknown_type, payload, lost, late, duplicate, restart)
  ``fault``       (1) [-]  1 when stale > ``watchdog_limit`` (50 ms, PROTOCOL.md "Watchdogs"), the
                           port was lost, or the board sent FAULT in the last 250 ms; else 0

With ``stop_on_fault=True`` a refresh that sees a fault raises ``FsrBoardFault`` (out of
``Simulator.AdvanceTo``) with a message naming the port and the age of the last good frame.
Before the first refresh the voltages are the unloaded divider's (1023 counts), so a detector
never reads NaN. ``reading()`` gives the same data without
Drake. Connection problems raise ``FsrBoardError`` naming the port.
"""

from __future__ import annotations

import threading
import time
from dataclasses import dataclass, replace

import numpy as np
import serial
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from safegrip.hardware.framing import (
    DeviceKind,
    ErrorCounts,
    Fault,
    Frame,
    FrameEncoder,
    FsrSample,
    Heartbeat,
    StreamDecoder,
    Version,
)
from safegrip.hardware.serial_link import (
    DEVICE_FAULT_HOLD,
    HEARTBEAT_PERIOD,
    HELLO_ATTEMPTS,
    HELLO_INTERVAL,
    ClosedOnExit,  # noqa: F401 (re-exported)
    handshake,
    open_port,
)
from safegrip.systems.fsr_sensor import Fsr402Params

WATCHDOG_LIMIT = 0.05  # [s] host watchdog for the FSR board (PROTOCOL.md, "Watchdogs")


class FsrBoardError(ConnectionError):
    """The FSR board could not be used: missing port, permission, wrong device, no answer."""


class FsrBoardFault(RuntimeError):
    """Raised from the refresh event (``stop_on_fault=True``): watchdog, lost port, device FAULT."""


@dataclass(frozen=True)
class FsrReading:
    """A snapshot of the board: newest sample, its age and the error counts."""

    voltage: np.ndarray  # (2,) [V]
    counts: tuple[int, int] | None  # ADC counts of the newest sample (None before the first)
    seq: int | None  # its sequence number
    device_time_us: int | None  # its device timestamp [us]
    stale: float  # [s] age of the last good frame
    errors: ErrorCounts
    fault: bool
    connected: bool  # False once the reader lost the port
    device_fault: int | None  # code of the last FAULT frame, if any


class SerialFsrBoard(ClosedOnExit, LeafSystem):
    """The FSR board over USB serial; ports ``fsr_voltage`` (2) [V], ``stale``, ``errors``,
    ``fault`` (1 each). See the module docstring. Context manager; ``close()`` is idempotent."""

    def __init__(
        self,
        port: str,
        baudrate: int = 115200,
        params: Fsr402Params | None = None,
        watchdog_limit: float = WATCHDOG_LIMIT,
        update_period: float = 0.01,
        stop_on_fault: bool = False,
        hello_interval: float = HELLO_INTERVAL,
        hello_attempts: int = HELLO_ATTEMPTS,
    ) -> None:
        super().__init__()
        self._params = params if params is not None else Fsr402Params()
        self._params.validate()
        for name, value in (
            ("watchdog_limit", watchdog_limit),
            ("update_period", update_period),
            ("hello_interval", hello_interval),
        ):
            if not (np.isfinite(value) and value > 0):
                raise ValueError(f"SerialFsrBoard: {name} must be finite and > 0, got {value!r}")
        self.port_name = str(port)
        self.watchdog_limit = float(watchdog_limit)
        self._stop_on_fault = stop_on_fault
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._serial: serial.Serial | None = None
        self._encoder = FrameEncoder()
        self._decoder = StreamDecoder()
        self._counts: tuple[int, int] | None = None
        self._seq: int | None = None
        self._t_us: int | None = None
        self._last_good = 0.0
        self._connected = False
        self._device_fault: int | None = None
        self._device_fault_time = -np.inf
        self.version: Version | None = None
        self.disconnect_reason = ""

        self._serial = open_port(self.port_name, baudrate, "FSR board", FsrBoardError)
        try:
            self.version, leftover = handshake(
                self._serial, self._encoder, self._decoder, DeviceKind.FSR_BOARD, "FSR board",
                FsrBoardError, float(hello_interval), int(hello_attempts),
            )  # fmt: skip
            self._last_good = time.monotonic()
        except BaseException:
            self._serial.close()
            self._serial = None
            raise
        self._connected = True
        self._handle(leftover)
        self._thread = threading.Thread(target=self._read_loop, name="SerialFsrBoard", daemon=True)
        self._thread.start()

        v0 = self._params.adc_step * (2**self._params.adc_bits - 1)
        self._v_index = self.DeclareDiscreteState(np.full(2, v0))
        self._stale_index = self.DeclareDiscreteState(np.zeros(1))
        self._errors_index = self.DeclareDiscreteState(np.zeros(1))
        self._fault_index = self.DeclareDiscreteState(np.zeros(1))
        self.DeclarePeriodicDiscreteUpdateEvent(update_period, 0.0, self._refresh)
        self.DeclareInitializationDiscreteUpdateEvent(self._refresh)
        self.DeclareStateOutputPort("fsr_voltage", self._v_index)
        self.DeclareStateOutputPort("stale", self._stale_index)
        self.DeclareStateOutputPort("errors", self._errors_index)
        self.DeclareStateOutputPort("fault", self._fault_index)

    # ------------------------------------------------------------------ connection

    # ------------------------------------------------------------------ reader thread

    def _handle(self, frames: list[Frame]) -> None:
        now = time.monotonic()
        with self._lock:
            for frame in frames:
                self._last_good = now
                msg = frame.message
                if isinstance(msg, FsrSample) and not frame.late:
                    self._counts = (msg.adc0, msg.adc1)
                    self._seq, self._t_us = frame.seq, frame.timestamp_us
                elif isinstance(msg, Fault):
                    self._device_fault, self._device_fault_time = int(msg.code), now

    def _read_loop(self) -> None:
        ser = self._serial
        next_heartbeat = time.monotonic()
        try:
            while not self._stop.is_set():
                data = ser.read(max(1, ser.in_waiting))
                if data:
                    with self._lock:
                        frames = self._decoder.feed(data)
                    self._handle(frames)
                if time.monotonic() >= next_heartbeat:
                    next_heartbeat += HEARTBEAT_PERIOD
                    ser.write(self._encoder.encode(Heartbeat()))
        except (serial.SerialException, OSError) as e:
            with self._lock:
                self._connected = False
                self.disconnect_reason = str(e)

    # ------------------------------------------------------------------ outputs

    def reading(self) -> FsrReading:
        """The newest sample and the board's health, as the next refresh would publish them."""
        now = time.monotonic()
        with self._lock:
            counts = self._counts
            stale = now - self._last_good
            fault = (
                stale > self.watchdog_limit
                or not self._connected
                or now - self._device_fault_time < DEVICE_FAULT_HOLD
            )
            errors = replace(self._decoder.errors)
            snapshot = (self._seq, self._t_us, self._connected, self._device_fault)
        if counts is None:
            voltage = np.full(2, self._params.adc_step * (2**self._params.adc_bits - 1))
        else:
            voltage = np.asarray(counts, dtype=float) * self._params.adc_step
        seq, t_us, connected, device_fault = snapshot
        return FsrReading(voltage, counts, seq, t_us, stale, errors, fault, connected, device_fault)

    def fault_message(self, reading: FsrReading | None = None) -> str:
        r = reading if reading is not None else self.reading()
        if not r.connected:
            return f"FSR board on {self.port_name}: port lost ({self.disconnect_reason})"
        if r.stale > self.watchdog_limit:
            return (
                f"FSR board on {self.port_name}: no valid frame for {r.stale * 1e3:.0f} ms "
                f"(watchdog {self.watchdog_limit * 1e3:.0f} ms)"
            )
        if r.fault:
            return f"FSR board on {self.port_name}: device FAULT code {r.device_fault}"
        return ""

    def _refresh(self, context: Context, discrete_state: DiscreteValues) -> None:
        r = self.reading()
        discrete_state.get_mutable_vector(self._v_index).SetFromVector(r.voltage)
        discrete_state.get_mutable_vector(self._stale_index).SetAtIndex(0, r.stale)
        discrete_state.get_mutable_vector(self._errors_index).SetAtIndex(0, r.errors.total())
        discrete_state.get_mutable_vector(self._fault_index).SetAtIndex(0, float(r.fault))
        if r.fault and self._stop_on_fault:
            # Raised, not EventStatus.Failed(self, ...): that crashes pydrake 1.51 from Python.
            raise FsrBoardFault(self.fault_message(r))

    # ------------------------------------------------------------------ lifetime

    def close(self) -> None:
        """Stop the reader thread and close the port (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._serial is not None:
            self._serial.close()
            self._serial = None
        self._connected = False
