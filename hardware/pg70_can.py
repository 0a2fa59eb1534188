"""Interface LeafSystem of the Schunk PG 70 on CAN (issue 6, device 4; SMP: ``hardware/smp.py``).

``CanPg70`` opens a python-can bus (``interface="virtual"`` for the emulator of
``hardware/pg70_emulator.py``, e.g. ``"socketcan"`` on the robot), requests periodic GET_STATE
(position, velocity, current) every ``state_period`` [s], references the module (CMD_REFERENCE,
waits for the REFERENCED status bit) unless ``reference=False``, and reads on a background thread
that keeps the newest state under a lock. The same thread runs the host watchdog: no state for
``watchdog_limit`` (50 ms) -> one CMD_STOP per outage and ``fault`` = 1.

Output ports (sample-and-hold state outputs, refreshed every ``update_period`` [s] and at
initialisation from the host's monotonic clock, as in ``hardware/fsr_board.py``):

  ``opening``          (1) [m]   jaw opening, the PG 70 position [mm] / 1000 (0 = closed)
  ``opening_velocity`` (1) [m/s] its rate, the PG 70 velocity [mm/s] / 1000
  ``current``          (1) [A]   motor current
  ``status``           (1) [-]   the SMP status byte (``Status`` bits; REFERENCED = 0x01, ...)
  ``stale``            (1) [s]   age of the newest GET_STATE reply
  ``errors``           (1) [-]   CAN decode errors + refused commands + ERROR/WARNING messages
  ``fault``            (1) [-]   1: stale > watchdog_limit, status has ERROR, or the bus failed

Input port ``force_command`` (1) [N], grip force (> 0 squeezes, i.e. closes the jaws), read by a
periodic publish event every ``command_period`` [s] and sent as MOVE_CUR with
``current = -force / force_constant`` when it changed. ``force_constant`` = 100 N/A is an
ASSUMPTION (the PG 70's 200 N maximum grip force at an assumed 2 A maximum current), not a
datasheet value. NaN, infinite or |force| > ``max_force`` (200 N) commands are never sent (counted
in ``rejected_commands``); nothing is sent while ``fault`` is set. An unconnected input sends
nothing. Connection problems raise ``Pg70CanError`` naming the channel.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from dataclasses import dataclass

import can
import numpy as np
from pydrake.systems.framework import Context, DiscreteValues, LeafSystem

from safegrip.hardware.serial_link import ClosedOnExit
from safegrip.hardware.smp import (
    CanFrame,
    CanMessage,
    CanReassembler,
    CommandFailed,
    DecodeError,
    ErrorReport,
    Group,
    Message,
    MoveBlocked,
    PositionReached,
    State,
    StateMode,
    Status,
    decode_reply,
    encode_can,
    get_state,
    move_cur,
    reference,
    stop,
)

WATCHDOG_LIMIT = 0.05  # [s] host watchdog: no GET_STATE reply this long -> CMD_STOP + fault
PG70_MAX_FORCE = 200.0  # [N] PG 70 maximum grip force (Schunk catalogue)
FORCE_CONSTANT = 100.0  # [N/A] ASSUMED: 200 N at an assumed 2 A maximum current


class Pg70CanError(ConnectionError):
    """The PG 70 could not be used: bus not available, no answer, reference failed."""


@dataclass(frozen=True)
class Pg70Reading:
    """A snapshot of the module as the next refresh would publish it (module units)."""

    position_mm: float
    velocity_mm_s: float
    current_a: float
    status: Status
    error: int
    stale: float  # [s]
    errors: int
    fault: bool
    watchdog_trips: int


class CanPg70(ClosedOnExit, LeafSystem):
    """The PG 70 over CAN; see the module docstring. Context manager; ``close()`` idempotent."""

    def __init__(
        self,
        channel: str,
        interface: str = "virtual",
        module_id: int = 12,
        reference: bool = True,
        reference_timeout: float = 5.0,
        state_period: float = 0.01,
        update_period: float = 0.01,
        command_period: float = 0.01,
        watchdog_limit: float = WATCHDOG_LIMIT,
        force_constant: float = FORCE_CONSTANT,
        max_force: float = PG70_MAX_FORCE,
    ) -> None:
        super().__init__()
        for name, value in (
            ("reference_timeout", reference_timeout),
            ("state_period", state_period),
            ("update_period", update_period),
            ("command_period", command_period),
            ("watchdog_limit", watchdog_limit),
            ("force_constant", force_constant),
            ("max_force", max_force),
        ):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"CanPg70: {name} must be finite and > 0, got {value!r}")
        if not 0 <= module_id <= 0xFF:
            raise ValueError(f"CanPg70: module_id {module_id} not in 0..255")
        self.channel, self.module_id = str(channel), int(module_id)
        self.watchdog_limit = float(watchdog_limit)
        self.force_constant, self.max_force = float(force_constant), float(max_force)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._rx = CanReassembler(module_ids=frozenset({self.module_id}))
        self._state: State | None = None
        self._last_state = time.monotonic()
        self._errors = 0
        self._connected = True
        self._tripped = False
        self.watchdog_trips = 0
        self.rejected_commands = 0
        self._events: deque[PositionReached | MoveBlocked | ErrorReport | CommandFailed] = deque(
            maxlen=256
        )
        self.last_error = ""
        self._last_sent: float | None = None
        self._thread: threading.Thread | None = None
        try:
            self._bus = can.Bus(interface=interface, channel=self.channel)
        except Exception as e:  # noqa: BLE001 -- python-can raises many kinds here
            raise Pg70CanError(
                f"PG 70 (module {module_id}) on CAN channel {self.channel!r} "
                f"(interface {interface!r}): cannot open the bus: {e}"
            ) from None
        self._thread = threading.Thread(target=self._read_loop, name="CanPg70", daemon=True)
        self._thread.start()
        try:
            self._start(reference, float(reference_timeout), float(state_period))
        except BaseException:
            self.close()
            raise

        self._idx = {
            name: self.DeclareDiscreteState(np.zeros(1))
            for name in ("opening", "opening_velocity", "current", "status", "stale", "errors")
        }
        self._idx["fault"] = self.DeclareDiscreteState(np.zeros(1))
        self.DeclarePeriodicDiscreteUpdateEvent(update_period, 0.0, self._refresh)
        self.DeclareInitializationDiscreteUpdateEvent(self._refresh)
        for name, index in self._idx.items():
            self.DeclareStateOutputPort(name, index)
        self._force_port = self.DeclareVectorInputPort("force_command", 1)
        self.DeclarePeriodicPublishEvent(command_period, 0.0, self._send_command)

    # ------------------------------------------------------------------ connection
    def send(self, msg: Message) -> None:
        """Send one SMP message to the module (fragmented as needed)."""
        try:
            for f in encode_can(msg, self.module_id, Group.MASTER):
                self._bus.send(
                    can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=False)
                )
        except (can.CanError, OSError) as e:
            with self._lock:
                self._connected, self.last_error = False, f"send failed: {e}"

    def _start(self, do_reference: bool, timeout: float, state_period: float) -> None:
        where = f"PG 70 (module {self.module_id}) on CAN channel {self.channel!r}"
        t0 = time.monotonic()
        self.send(get_state(state_period, StateMode.ALL))
        if not self._wait(lambda s: True, min(timeout, 0.5)):
            raise Pg70CanError(f"{where}: no GET_STATE reply within {min(timeout, 0.5):g} s")
        if not do_reference:
            return
        self.send(reference())
        if not self._wait(
            lambda s: bool(s.status & Status.REFERENCED), timeout - (time.monotonic() - t0)
        ):
            raise Pg70CanError(f"{where}: not referenced within {timeout:g} s ({self.last_error})")

    def _wait(self, cond, timeout: float) -> bool:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            with self._lock:
                s = self._state
            if s is not None and cond(s):
                return True
            time.sleep(0.002)
        return False

    # ------------------------------------------------------------------ reader thread
    def _read_loop(self) -> None:
        while not self._stop.is_set():
            try:
                m = self._bus.recv(timeout=0.002)
            except (can.CanError, OSError, ValueError) as e:
                with self._lock:
                    self._connected, self.last_error = False, f"receive failed: {e}"
                return
            now = time.monotonic()
            if m is not None:
                items = self._rx.feed(CanFrame(m.arbitration_id, bytes(m.data), m.is_extended_id))
                with self._lock:
                    for item in items:
                        self._handle(item, now)
            with self._lock:
                trip = not self._tripped and now - self._last_state > self.watchdog_limit
                if trip:
                    self._tripped = True
                    self.watchdog_trips += 1
            if trip:
                self.send(stop())

    def _handle(self, item: CanMessage | DecodeError, now: float) -> None:
        """Called with the lock held."""
        if isinstance(item, DecodeError):
            self._errors += 1
            self.last_error = item.reason
            return
        if item.group == Group.MASTER:
            return  # another master's command
        reply = decode_reply(item.message, StateMode.ALL)
        if isinstance(reply, State):
            self._state, self._last_state, self._tripped = reply, now, False
        elif isinstance(reply, PositionReached | MoveBlocked | ErrorReport | CommandFailed):
            self._events.append(reply)
            if isinstance(reply, ErrorReport | CommandFailed):
                self._errors += 1
                self.last_error = str(reply)

    def events(self) -> list[PositionReached | MoveBlocked | ErrorReport | CommandFailed]:
        """The newest (at most 256) impulse and error messages, oldest first."""
        with self._lock:
            return list(self._events)

    # ------------------------------------------------------------------ Drake
    def reading(self) -> Pg70Reading:
        now = time.monotonic()
        with self._lock:
            s, stale = self._state, now - self._last_state
            errors, connected, trips = (
                self._errors + self._rx.errors,
                self._connected,
                self.watchdog_trips,
            )
        status = s.status if s is not None else Status(0)
        fault = stale > self.watchdog_limit or not connected or bool(status & Status.ERROR)
        return Pg70Reading(
            s.position if s is not None and s.position is not None else 0.0,
            s.velocity if s is not None and s.velocity is not None else 0.0,
            s.current if s is not None and s.current is not None else 0.0,
            status,
            s.error if s is not None else 0,
            stale,
            errors,
            fault,
            trips,
        )

    def _refresh(self, context: Context, discrete_state: DiscreteValues) -> None:
        r = self.reading()
        values = {
            "opening": r.position_mm / 1000.0,
            "opening_velocity": r.velocity_mm_s / 1000.0,
            "current": r.current_a,
            "status": float(int(r.status)),
            "stale": r.stale,
            "errors": float(r.errors),
            "fault": float(r.fault),
        }
        for name, value in values.items():
            discrete_state.get_mutable_vector(self._idx[name]).SetAtIndex(0, value)

    def _send_command(self, context: Context) -> None:
        if not self._force_port.HasValue(context):
            return
        force = float(self._force_port.Eval(context)[0])
        if not (math.isfinite(force) and abs(force) <= self.max_force):
            self.rejected_commands += 1
            return
        if self.reading().fault:
            self._last_sent = None  # resend once the module is back
            return
        current = -force / self.force_constant
        if self._last_sent is None or abs(current - self._last_sent) > 1e-9:
            self.send(move_cur(current))
            self._last_sent = current

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Stop the reader thread and shut the bus down (idempotent)."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if getattr(self, "_bus", None) is not None:
            self._bus.shutdown()
            self._bus = None

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()
