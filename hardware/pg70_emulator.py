"""Emulated Schunk PG 70 on a python-can bus (issue 6, device 4; SMP codecs in ``hardware/smp.py``).

``Pg70CanEmulator(channel, module_id=12)`` opens ``can.Bus(interface="virtual", channel=...)`` (or
any python-can interface given) and runs the module's SMP state machine on a thread: it
reassembles master frames (CAN id 0x500 + id), answers on 0x700 + id, and integrates the jaws at
the loop rate (about 1 kHz, host monotonic clock). Position = opening width [mm], 0 = closed.

State machine (hardware.md "Schunk Motion Protocol (SMP), PG 70"):

* power-up: not referenced, at ``initial_position_mm``; MOVE_POS / MOVE_VEL / MOVE_CUR are refused
  with ``[02, cmd, NOT_REFERENCED]`` (decoded as ``CommandFailed``);
* CMD_REFERENCE: OK, moves to 0 at ``reference_velocity_mm_s``, then sets REFERENCED;
* MOVE_POS ``pos[, vel, acc, cur, jerk]``: position outside ``PG70_LIMITS.position_mm`` refused
  with INFO_VALUE_LIMIT_MAX; vel / acc clamped to the limits (default: the limits); replies the
  estimated time; trapezoidal motion, POS_REACHED at the end;
* MOVE_VEL ``vel[, cur]``: velocity clamped, accel-limited; MOVE_BLOCKED at a stroke end;
* MOVE_CUR ``cur`` [A]: force model: the jaws move in the direction of the current's sign at
  ``|cur| / max_current_a * v_max`` (viscous drive); when closing onto ``set_object(width_mm)``
  or at a stroke end they stop, keep the current and send MOVE_BLOCKED (once per contact);
* GET_STATE ``period, mode``: replies at once; period > 0 repeats it every period (0 stops);
* CMD_STOP: stops at once (OK); FAST_STOP: stops, sets ERROR_EMERGENCY_STOP (ERROR 0x88 sent);
  while in error moves are refused with the error code; CMD_ACK clears it;
* unknown commands: ``[02, cmd, INFO_UNKNOWN_COMMAND]``.

Fault injection (thread-safe): ``stop_answering()`` / ``resume_answering()`` (module silent; it
still obeys commands), ``inject_garbage(n)`` (frames with a non-SMP id and with D-Len 0),
``corrupt_fragments(n)`` (the next n fragmented replies get a wrong "remaining" byte).
``received`` lists the commands obtained (``Message``), ``sent`` counts frames sent.
"""

from __future__ import annotations

import math
import struct
import threading
import time
from dataclasses import dataclass

import can

from safegrip.hardware.smp import (
    PG70_LIMITS,
    CanFrame,
    CanReassembler,
    Command,
    ErrorCode,
    Group,
    Message,
    Pg70Limits,
    StateMode,
    Status,
    encode_can,
    error_message,
    failed_reply,
    move_blocked,
    ok_reply,
    pos_reached,
    state_reply,
    time_reply,
)

_MOVES = (Command.MOVE_POS, Command.MOVE_VEL, Command.MOVE_CUR)


@dataclass
class EmulatorParams:
    """Emulated PG 70 parameters (mm, s, A: the module's unit system)."""

    initial_position_mm: float = 20.0  # power-up opening (unknown to the host until referenced)
    reference_velocity_mm_s: float = 83.0  # reference run speed (assumed: v max)
    max_current_a: float = 2.0  # assumed current at which MOVE_CUR reaches v max / full force
    moving_current_a: float = 0.5  # reported |current| while position / velocity moves run
    loop_period_s: float = 0.001  # emulator control loop


class Pg70CanEmulator:
    """The PG 70 module on a python-can bus; context manager, ``close()`` idempotent."""

    def __init__(
        self,
        channel: str,
        module_id: int = 12,
        interface: str = "virtual",
        params: EmulatorParams | None = None,
        limits: Pg70Limits = PG70_LIMITS,
    ) -> None:
        self.channel, self.module_id = str(channel), int(module_id)
        self.params = params if params is not None else EmulatorParams()
        self.limits = limits
        self._bus = can.Bus(interface=interface, channel=self.channel)
        self._rx = CanReassembler(module_ids=frozenset({self.module_id}))
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self.received: list[Message] = []
        self.sent = 0
        # physical / protocol state (guarded by _lock)
        self.position = float(self.params.initial_position_mm)
        self.velocity = 0.0
        self.current = 0.0
        self.referenced = False
        self.error = 0
        self._mode = "idle"  # idle | reference | pos | vel | cur | blocked
        self._target = 0.0
        self._vmax = limits.velocity_mm_s
        self._acc = limits.acceleration_mm_s2
        self._vcmd = 0.0
        self._status_extra = Status(0)
        self._object: float | None = None
        self._state_period = 0.0
        self._state_mode = int(StateMode.ALL)
        self._next_state = math.inf
        self._silent = False
        self._garbage = 0
        self._corrupt = 0
        self._thread = threading.Thread(target=self._loop, name="Pg70CanEmulator", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ fault injection / setup
    def set_object(self, width_mm: float | None) -> None:
        """An object between the jaws: closing stops at ``width_mm`` (None removes it)."""
        with self._lock:
            self._object = None if width_mm is None else float(width_mm)

    def stop_answering(self) -> None:
        with self._lock:
            self._silent = True

    def resume_answering(self) -> None:
        with self._lock:
            self._silent = False

    def inject_garbage(self, n: int = 1) -> None:
        with self._lock:
            self._garbage += int(n)

    def corrupt_fragments(self, n: int = 1) -> None:
        with self._lock:
            self._corrupt += int(n)

    def commands(self) -> list[int]:
        """Command codes received so far."""
        with self._lock:
            return [m.command for m in self.received]

    # ------------------------------------------------------------------ bus
    def _send(self, msg: Message, group: int = Group.MODULE) -> None:
        """Called with the lock held."""
        if self._silent:
            return
        frames = encode_can(msg, self.module_id, group)
        if len(frames) > 1 and self._corrupt > 0:
            self._corrupt -= 1
            f = frames[1]
            frames[1] = CanFrame(f.arbitration_id, bytes([(f.data[0] + 3) & 0xFF]) + f.data[1:])
        for f in frames:
            self._write(f)

    def _write(self, f: CanFrame) -> None:
        try:
            self._bus.send(
                can.Message(arbitration_id=f.arbitration_id, data=f.data, is_extended_id=False)
            )
            self.sent += 1
        except can.CanError:
            pass

    # ------------------------------------------------------------------ state machine
    def _status(self) -> int:
        s = self._status_extra
        if self.referenced:
            s |= Status.REFERENCED
        if self._mode in ("reference", "pos", "vel") or (self._mode == "cur" and self.velocity):
            s |= Status.MOVING
        if self.error:
            s |= Status.ERROR
        return int(s)

    def _state_msg(self) -> Message:
        m = self._state_mode
        return state_reply(
            self._status(),
            self.error,
            self.position if m & StateMode.POSITION else None,
            self.velocity if m & StateMode.VELOCITY else None,
            self.current if m & StateMode.CURRENT else None,
        )

    def _halt(self, mode: str = "idle") -> None:
        self.velocity, self._mode = 0.0, mode
        if mode == "idle":
            self.current = 0.0

    def _handle(self, msg: Message, now: float) -> None:
        self.received.append(msg)
        cmd, p = msg.command, msg.params
        nf = len(p) // 4
        f = struct.unpack(f"<{nf}f", p[: 4 * nf]) if nf else ()
        lim = self.limits
        if cmd in _MOVES and (not self.referenced or self.error):
            code = self.error if self.error else ErrorCode.NOT_REFERENCED
            self._send(failed_reply(cmd, code))
            return
        if cmd == Command.GET_STATE and len(p) == 5:
            self._state_period, self._state_mode = f[0], p[4] & 0x07
            self._send(self._state_msg())
            self._next_state = now + f[0] if f[0] > 0 else math.inf
        elif cmd == Command.CMD_REFERENCE:
            self._send(ok_reply(cmd))
            self.referenced, self._mode, self._target = False, "reference", 0.0
            self._vmax, self._acc = self.params.reference_velocity_mm_s, lim.acceleration_mm_s2
        elif cmd == Command.MOVE_POS and nf >= 1 and all(map(math.isfinite, f)):
            lo, hi = lim.position_mm
            if not lo <= f[0] <= hi:
                self._send(failed_reply(cmd, ErrorCode.INFO_VALUE_LIMIT_MAX))
                return
            self._target = f[0]
            self._vmax = min(abs(f[1]), lim.velocity_mm_s) if nf > 1 and f[1] else lim.velocity_mm_s
            a = abs(f[2]) if nf > 2 and f[2] else lim.acceleration_mm_s2
            self._acc = min(a, lim.acceleration_mm_s2)
            self._mode, self._status_extra, self.current = "pos", Status(0), 0.0
            dist = abs(self._target - self.position)
            self._send(time_reply(cmd, dist / self._vmax + self._vmax / self._acc))
        elif cmd == Command.MOVE_VEL and nf >= 1 and all(map(math.isfinite, f)):
            self._vcmd = max(-lim.velocity_mm_s, min(lim.velocity_mm_s, f[0]))
            self._acc, self._mode, self._status_extra = lim.acceleration_mm_s2, "vel", Status(0)
            self._send(ok_reply(cmd))
        elif cmd == Command.MOVE_CUR and nf == 1 and math.isfinite(f[0]):
            imax = self.params.max_current_a
            cur = max(-imax, min(imax, f[0]))
            blocked_same = self._mode == "blocked" and cur * self.current > 0
            self.current, self._status_extra = cur, Status(0)
            self._mode = "blocked" if blocked_same else "cur"
            self._send(ok_reply(cmd))
        elif cmd == Command.CMD_STOP:
            self._halt()
            self._send(ok_reply(cmd))
        elif cmd == Command.FAST_STOP:
            self._halt()
            self.error = ErrorCode.ERROR_EMERGENCY_STOP
            self._send(ok_reply(cmd))
            self._send(error_message(Command.ERROR, self.error))
        elif cmd == Command.CMD_ACK:
            self.error = 0
            self._send(ok_reply(cmd))
        elif cmd in _MOVES:
            self._send(failed_reply(cmd, ErrorCode.INFO_WRONG_PARAMETER))
        else:
            self._send(failed_reply(cmd, ErrorCode.INFO_UNKNOWN_COMMAND))

    def _step(self, dt: float) -> None:
        lim, mode = self.limits, self._mode
        lo, hi = lim.position_mm
        if mode in ("reference", "pos"):
            d = self._target - self.position
            v_des = math.copysign(min(self._vmax, math.sqrt(2.0 * self._acc * abs(d))), d)
            dv = max(-self._acc * dt, min(self._acc * dt, v_des - self.velocity))
            self.velocity += dv
            step = self.velocity * dt
            if abs(d) <= max(abs(step), 1e-4):
                self.position, self.velocity = self._target, 0.0
                self.current = 0.0
                if mode == "reference":
                    self.referenced, self._mode = True, "idle"
                else:
                    self._mode = "idle"
                    self._status_extra = Status.POSITION_REACHED | Status.MOVE_END
                    self._send(pos_reached(self.position))
                return
            self.position += step
            self.current = math.copysign(self.params.moving_current_a, self.velocity)
            return
        if mode == "vel":
            dv = max(-self._acc * dt, min(self._acc * dt, self._vcmd - self.velocity))
            self.velocity += dv
            self.current = math.copysign(self.params.moving_current_a, self.velocity)
        elif mode == "cur":
            v_des = self.current / self.params.max_current_a * lim.velocity_mm_s
            dv = max(
                -lim.acceleration_mm_s2 * dt,
                min(lim.acceleration_mm_s2 * dt, v_des - self.velocity),
            )
            self.velocity += dv
        else:
            return
        new = self.position + self.velocity * dt
        stop_at = None
        if self._object is not None and self.velocity < 0 and self.position >= self._object >= new:
            stop_at = self._object
        elif new <= lo or new >= hi:
            stop_at = min(hi, max(lo, new))
        if stop_at is None:
            self.position = new
            return
        self.position = stop_at
        self._halt("blocked" if mode == "cur" else "idle")
        self._status_extra = Status.MOVE_END
        self._send(move_blocked(self.position))

    def _loop(self) -> None:
        last = time.monotonic()
        while not self._stop.is_set():
            try:
                m = self._bus.recv(timeout=self.params.loop_period_s)
            except (can.CanError, OSError, ValueError):
                break
            now = time.monotonic()
            with self._lock:
                if m is not None:
                    frame = CanFrame(m.arbitration_id, bytes(m.data), m.is_extended_id)
                    for item in self._rx.feed(frame):
                        if getattr(item, "group", None) == Group.MASTER:
                            self._handle(item.message, now)
                self._step(min(now - last, 0.01))
                last = now
                if now >= self._next_state:
                    self._send(self._state_msg())
                    self._next_state += self._state_period
                    if self._next_state < now:
                        self._next_state = now + self._state_period
                while self._garbage > 0 and not self._silent:
                    self._garbage -= 1
                    self._write(CanFrame(0x123, b"\xde\xad\xbe\xef"))
                    self._write(CanFrame(0x700 + self.module_id, b"\x00\x95"))

    # ------------------------------------------------------------------ lifetime
    def close(self) -> None:
        """Stop the thread and shut the bus down (idempotent)."""
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join()
        if self._bus is not None:
            self._bus.shutdown()
            self._bus = None

    @property
    def running(self) -> bool:
        return self._thread.is_alive()

    def __enter__(self) -> Pg70CanEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
