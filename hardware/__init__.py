"""Device protocols, interface LeafSystems and emulators (serial and CAN boards).

So far the protocol codecs: ``smp`` (Schunk Motion Protocol for the PG 70, on CAN and RS232) and
``framing`` (the COBS + CRC framed protocol of safegrip's own boards, see PROTOCOL.md). The
interface systems, emulators and hardware stations arrive with the rest of the hardware issue.
"""
