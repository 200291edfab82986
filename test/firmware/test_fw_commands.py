"""The firmware's command parser on simavr: bad commands get $ERR, good ones $ACK, and the stream never breaks."""

from __future__ import annotations

import time

import serial

from snake_hw.bridge.protocol import LineSplitter, Reply, Sample, format_command, parse_message


def test_bad_commands_are_refused_and_lines_keep_coming(simboard) -> None:
    board = simboard(pre=["q 1 0 0 0"], speed=4.0)
    port = serial.Serial(str(board.path), 115200, timeout=0.05)
    splitter = LineSplitter()
    got: list[Sample | Reply] = []

    def exchange(raw: bytes, tags: tuple[str, ...] = ("ACK", "ERR")) -> list[Reply]:
        """Send one command line, return the replies with ``tags`` that came within 3 s."""
        start = len(got)
        port.write(raw)
        deadline = time.monotonic() + 3.0
        while time.monotonic() < deadline:
            for line in splitter.feed(port.read(4096)):
                if not got and not line.startswith(b"$"):
                    got.append(Reply("CUT", ()))  # opening the port flushed this line's start
                    continue
                got.append(parse_message(line))  # every line the board sends must parse: a LineError fails here
            replies = [m for m in got[start:] if isinstance(m, Reply) and m.tag in tags]
            if replies:
                return replies
        return []

    try:
        cases = [
            (b"$RATE,0\r\n", "ERR", "RATE wants 1..50 Hz"),
            (b"$RATE,51\r\n", "ERR", "RATE wants 1..50 Hz"),
            (b"$RATE,abc\r\n", "ERR", "RATE wants 1..50 Hz"),
            (b"$RATE,99999999\r\n", "ERR", "RATE wants 1..50 Hz"),
            (b"$CAL,21\r\n", "ERR", "CAL wants FSR 1..20, or 0 to end"),
            (b"$CAL,3*00\r\n", "ERR", "checksum"),
            (b"RATE,30\r\n", "ERR", "command must start with $"),
            (b"$JUMP\r\n", "ERR", "unknown command"),
            (b"$" + b"X" * 60 + b"\r\n", "ERR", "command too long"),
            (format_command("RATE", 40), "ACK", "RATE,40"),
            (b"$CAL,5\n", "ACK", "CAL,5"),  # no checksum, LF only: a terminal user's line
            (format_command("CAL", 0), "ACK", "CAL,0"),
        ]
        for raw, tag, text in cases:
            replies = exchange(raw)
            assert replies, f"no reply to {raw!r}"
            assert (replies[0].tag, ",".join(replies[0].fields)) == (tag, text), raw
        info = exchange(format_command("INFO"), ("INF",))
        assert any(r.tag == "INF" and r.info().get("rate") == "40" for r in info), info
    finally:
        port.close()
    samples = [m for m in got if isinstance(m, Sample)]
    assert len(samples) > 20
    seqs = [s.sequence for s in samples]
    assert seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert any(s.status & 0x100 for s in samples), "no line in calibration mode after $CAL,5"
