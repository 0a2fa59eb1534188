"""Emulated FSR board (paper 000, sections 2.5 and 2.7) on a pseudo-terminal (hardware/PROTOCOL.md).

The Arduino of paper 000 reads two FSR 402 voltage dividers with its 10-bit ADC at 100 Hz. This
emulator speaks protocol v1 on the controller side of a pty (``os.openpty``, the device side set
raw with ``tty.setraw``); ``.port`` is the device path (``/dev/pts/N``) a host opens with pyserial.

Physics (``systems/fsr_sensor.py``): sample k at device time t = k * period has the forces
``force(t)`` (a callable t -> (F0, F1) or the value given to ``set_force``), the hysteresis play,
``fsr_voltage`` + ``fsr_noise(seed, k)`` and ``adc_quantize`` -> the two counts of FSR_SAMPLE,
stamped with the device clock ``t_us`` (microseconds since the emulator started).

Firmware behaviour (PROTOCOL.md, "Handshake"): silent until a HELLO; on HELLO it stops streaming,
resets its sequence counters, replies VERSION and streams; a HELLO with another protocol version
gets VERSION + FAULT VERSION_MISMATCH and silence. Sensor boards need no heartbeat (they are
counted in ``heartbeats``).

Fault injection (thread-safe, any time): ``stop_sending``/``resume_sending``, ``stall(ms)``,
``inject_garbage(n)``, ``corrupt_crc(n)``, ``drop(n)`` (sequence numbers skipped, frames never
sent), ``reorder()`` (the next two frames swap places), ``disconnect()`` (closes the pty).
"""

from __future__ import annotations

import os
import select
import struct
import threading
import time
import tty
from collections.abc import Callable, Sequence

import numpy as np

from safegrip.hardware.framing import (
    HEADER,
    PROTOCOL_VERSION,
    DeviceKind,
    Fault,
    FaultCode,
    FsrSample,
    Hello,
    Message,
    MsgType,
    StreamDecoder,
    Version,
    build_frame,
    cobs_encode,
    crc16,
)
from safegrip.systems.fsr_sensor import (
    Fsr402Params,
    adc_quantize,
    fsr_noise,
    fsr_voltage,
    hysteresis_play,
)

ForceProfile = Callable[[float], Sequence[float]]


class FsrBoardEmulator:
    """The FSR board's firmware on a pty. Context manager; ``close()`` leaves no thread or fd.

    ``force``: a callable t [s] -> (F0, F1) [N] or a constant pair (``set_force`` replaces it).
    ``device_kind`` / ``protocol_version`` / ``answer_hello`` let tests play a wrong device.
    """

    def __init__(
        self,
        force: ForceProfile | Sequence[float] = (0.0, 0.0),
        params: Fsr402Params | None = None,
        seed: int = 0,
        device_kind: DeviceKind = DeviceKind.FSR_BOARD,
        protocol_version: int = PROTOCOL_VERSION,
        firmware: tuple[int, int, int] = (1, 0, 0),
        answer_hello: bool = True,
    ) -> None:
        self.params = params if params is not None else Fsr402Params()
        self.params.validate()
        self.seed = int(seed)
        self.device_kind = DeviceKind(device_kind)
        self.protocol_version = int(protocol_version)
        self.firmware = firmware
        self.answer_hello = answer_hello
        self.period = self.params.sample_period
        self._lock = threading.Lock()
        self._profile: ForceProfile = self._as_profile(force)
        self._felt = np.zeros(2)
        # Fault switches (guarded by _lock).
        self._silent = False
        self._stall_until = 0.0
        self._garbage = 0
        self._corrupt = 0
        self._drop = 0
        self._reorder = False
        self._held: bytes | None = None
        # Counters readable by tests.
        self.hellos = 0
        self.heartbeats = 0
        self.frames_sent = 0
        self.streaming = False
        self._seq: dict[int, int] = {}
        self._k = 0  # next sample index
        self._rng = np.random.default_rng([self.seed, 0xFA])
        self._decoder = StreamDecoder(sync_on_start=False)
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        os.set_blocking(self._master, False)
        self.port = os.ttyname(self._slave)
        self._t0 = time.monotonic()
        self._stop = threading.Event()
        self._closed = False
        self._thread = threading.Thread(target=self._run, name="FsrBoardEmulator", daemon=True)
        self._thread.start()

    # ------------------------------------------------------------------ control

    @staticmethod
    def _as_profile(force: ForceProfile | Sequence[float]) -> ForceProfile:
        if callable(force):
            return force
        value = tuple(float(f) for f in force)
        if len(value) != 2:
            raise ValueError(f"FsrBoardEmulator: force must be two values [N], got {force!r}")
        return lambda t: value

    def set_force(self, force: ForceProfile | Sequence[float]) -> None:
        """Replace the force profile: a pair (F0, F1) [N] or a callable t -> (F0, F1)."""
        profile = self._as_profile(force)
        with self._lock:
            self._profile = profile

    def device_time(self) -> float:
        """Seconds on the device clock (t_us / 1e6 of the frames)."""
        return time.monotonic() - self._t0

    def stop_sending(self) -> None:
        with self._lock:
            self._silent = True

    def resume_sending(self) -> None:
        with self._lock:
            self._silent = False

    def stall(self, ms: float) -> None:
        """Send nothing for ``ms`` milliseconds (samples of that time are never taken)."""
        with self._lock:
            self._stall_until = time.monotonic() + ms * 1e-3

    def inject_garbage(self, nbytes: int = 32) -> None:
        """Write ``nbytes`` random bytes (zeros included) before the next frame."""
        with self._lock:
            self._garbage += int(nbytes)

    def corrupt_crc(self, frames: int = 1) -> None:
        """Send the next ``frames`` samples with an inverted CRC."""
        with self._lock:
            self._corrupt += int(frames)

    def drop(self, frames: int = 1) -> None:
        """Skip the next ``frames`` samples: their sequence numbers are used but never sent."""
        with self._lock:
            self._drop += int(frames)

    def reorder(self) -> None:
        """Hold the next frame and send it after the one that follows it."""
        with self._lock:
            self._reorder = True

    def disconnect(self) -> None:
        """Unplug: stop the thread and close both ends of the pty."""
        self.close()

    @property
    def connected(self) -> bool:
        return not self._closed

    def close(self) -> None:
        if self._closed:
            return
        self._stop.set()
        if self._thread is not threading.current_thread():
            self._thread.join()
        self._closed = True
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> FsrBoardEmulator:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # ------------------------------------------------------------------ firmware loop

    def _write(self, data: bytes) -> None:
        try:
            os.write(self._master, data)
        except (BlockingIOError, OSError):
            pass  # host not reading (buffer full) or gone: a UART just drops the bytes

    def _frame(self, message: Message, t_us: int, corrupt: bool = False) -> bytes:
        seq = self._seq.get(message.TYPE, 0)
        self._seq[message.TYPE] = (seq + 1) % 65536
        if not corrupt:
            return build_frame(message, seq, t_us)
        body = HEADER.pack((PROTOCOL_VERSION << 5) | message.TYPE, seq, t_us % 2**32)
        body += message.encode()
        return cobs_encode(body + struct.pack("<H", crc16(body) ^ 0xFFFF)) + b"\x00"

    def _on_hello(self, hello: Hello) -> None:
        self.hellos += 1
        self.streaming = False
        self._seq.clear()
        if not self.answer_hello:
            return
        t_us = int(self.device_time() * 1e6)
        kind, ver = self.device_kind, self.protocol_version
        frames = b"\x00" + self._frame(Version(kind, ver, *self.firmware), t_us)  # resync first
        if hello.protocol_version != ver:
            self._write(frames + self._frame(Fault(FaultCode.VERSION_MISMATCH, ver), t_us))
            return
        self._write(frames)
        # Restart the sample clock so that the first sample follows the VERSION reply.
        self._k = int(self.device_time() / self.period) + 1
        self.streaming = True

    def _sample(self, k: int) -> bytes:
        t = k * self.period
        p = self.params
        with self._lock:
            profile = self._profile
        force = np.asarray(profile(t), dtype=float).reshape(2)
        self._felt = hysteresis_play(self._felt, force, p)
        v = fsr_voltage(self._felt, p)
        if p.noise_std > 0:
            v = v + fsr_noise(self.seed, k, 2, p)
        counts = adc_quantize(v, p)[0]
        msg = FsrSample(int(counts[0]), int(counts[1]))
        with self._lock:
            garbage, self._garbage = self._garbage, 0
            corrupt = self._corrupt > 0
            self._corrupt -= corrupt
            dropped = self._drop > 0
            self._drop -= dropped
            reorder, self._reorder = self._reorder, False
        out = self._rng.integers(0, 256, garbage, dtype=np.uint8).tobytes() if garbage else b""
        frame = self._frame(msg, int(t * 1e6), corrupt)
        if dropped:
            return out
        if reorder and self._held is None:
            self._held = frame
            return out
        if self._held is not None:
            frame, self._held = frame + self._held, None
        return out + frame

    def _run(self) -> None:
        while not self._stop.is_set():
            now = self.device_time()
            wait = (self._k * self.period - now) if self.streaming else 0.02
            try:
                ready, _, _ = select.select([self._master], [], [], min(max(wait, 0.0), 0.02))
            except (OSError, ValueError):
                return
            if ready:
                try:
                    data = os.read(self._master, 4096)
                except BlockingIOError:
                    data = b""
                except OSError:
                    data = b""  # EIO while no host has the device side open
                    time.sleep(0.005)
                for frame in self._decoder.feed(data):
                    if frame.message.TYPE == MsgType.HELLO:
                        self._on_hello(frame.message)
                    elif frame.message.TYPE == MsgType.HEARTBEAT:
                        self.heartbeats += 1
            if not self.streaming or self.device_time() < self._k * self.period:
                continue
            k = self._k
            self._k += 1
            with self._lock:
                quiet = self._silent or time.monotonic() < self._stall_until
            if quiet:
                continue
            data = self._sample(k)
            if data:
                self._write(data)
                self.frames_sent += 1
