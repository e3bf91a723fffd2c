#!/usr/bin/env python3
"""Writes the binary seed corpora of the fuzz targets (frame decoder, LCM log, readings CSV).

Run from anywhere: python3 tests/fuzz/make_seeds.py. The outputs are committed; rerun only when
a format changes. The LCM log seeds need the lcm-gen fingerprints, so they are cut from the
reference log in data/ instead of being built here; corpus/lcm_log_fuzzer/levitate_all_channels
is the first event of each channel of `magloc record --source sim --path levitate --duration
0.05 --rate 100 --localizer dipole` (currents, truth, estimates, tracker, raw frames).
"""
import os
import random
import struct

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def frame(counts):
    """One 107-byte frame: "START", 16 x (x, y, z) big-endian int16, "STOP\\n", NUL."""
    body = b"".join(struct.pack(">hhh", *c) for c in counts)
    return b"START" + body + b"STOP\n" + b"\0"


def crc16_ccitt(data):
    crc = 0xFFFF
    for b in data:
        crc ^= b << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x1021) & 0xFFFF if crc & 0x8000 else (crc << 1) & 0xFFFF
    return crc


def wide_frame(counts, sequence=0, end_us=0, window_us=1000, lsb_pT=5000, max_count=2000000,
               kind=1):
    """One 228-byte wide frame (firmware/MaglocCore/src/magloc_fw/frame.h)."""
    head = b"WIDE" + struct.pack(">BBBBIIIIi", 1, kind, 16, 0, sequence, end_us, window_us,
                                 lsb_pT, max_count)
    body = head + b"".join(struct.pack(">iii", *c) for c in counts)
    return body + struct.pack(">H", crc16_ccitt(body)) + b"STOP\n" + b"\0"


def write(sub, name, data):
    d = os.path.join(HERE, "corpus", sub)
    os.makedirs(d, exist_ok=True)
    with open(os.path.join(d, name), "wb") as f:
        f.write(data)


def decoder_seeds(rng):
    def rand_counts():
        return [[rng.randint(-2048, 2047) for _ in range(3)] for _ in range(16)]

    greeting = b"magloc-due 1.0 ready\r\n"
    write("frame_decoder_fuzzer", "greeting_three_frames",
          b"\x00" + greeting + b"".join(frame(rand_counts()) for _ in range(3)))
    overflow = rand_counts()
    overflow[3] = [-4096, -4096, -4096]
    overflow[7] = [2048, -2049, 32767]
    write("frame_decoder_fuzzer", "overflow_codes", b"\x10" + frame(overflow) + frame(rand_counts()))
    f1, f2 = frame(rand_counts()), frame(rand_counts())
    write("frame_decoder_fuzzer", "garbage_truncated_reset",
          b"\x41" + f1 + b"xxSTAR" + f1[:50] + f2 + b"START" + f2[5:100] + b"STOP\n\x01" + f1)

    def rand_wide():
        return [[rng.randint(-2000001, 2000000) for _ in range(3)] for _ in range(16)]

    w = [wide_frame(rand_wide(), sequence=k, end_us=(0xFFFFFC18 + 1000 * k) & 0xFFFFFFFF) for k in range(4)]
    write("frame_decoder_fuzzer", "wide_greeting_frames",
          b"\x02" + b"magloc sensor array: 16 wide-frame sensors (kind 1)\nready\n" + b"".join(w))
    over = rand_wide()
    over[2] = [-2000002, 2000001, -2147483648]
    write("frame_decoder_fuzzer", "wide_overflow_and_bad_header",
          b"\x20" + wide_frame(over) + wide_frame(rand_wide(), max_count=0) +
          wide_frame(rand_wide(), lsb_pT=0) + w[0])
    bad_crc = bytearray(w[1])
    bad_crc[60] ^= 0x40
    write("frame_decoder_fuzzer", "mixed_kinds_damaged",
          b"\x31" + f1 + w[0] + b"WID" + w[1][:100] + f2 + w[2] + bytes(bad_crc) + b"xxWIDE" +
          f1[:30] + w[3] + f2)


def csv_seeds(rng):
    cols = ["t"] + ["b%d%s" % (s, a) for s in range(16) for a in "xyz"]
    rows = []
    for k in range(3):
        vals = ["%.3f" % (0.01 * k)] + ["%.4f" % rng.uniform(-0.5, 0.5) for _ in range(48)]
        rows.append(",".join(vals))
    rows[1] = rows[1].replace(",", ",,", 1)  # one empty axis (missing)
    # First byte of a csv_fuzzer input: bit 0 chooses the rig (0: 16 sensors and 27 coils, the
    # default rig; 1: 2 sensors and 3 coils).
    write("csv_fuzzer", "header_three_rows", b"\x00" + (",".join(cols) + "\n" + "\n".join(rows) + "\n").encode())
    given = ["t"] + cols[1:] + ["gx", "gy", "gz"]
    grow = rows[0] + ",0,0,1"
    write("csv_fuzzer", "given_orientation", b"\x00" + (",".join(given) + "\n" + grow + "\n").encode())
    small = ["t"] + ["b%d%s" % (s, a) for s in range(2) for a in "xyz"] + ["i0", "i1", "i2", "gx", "gy", "gz"]
    srows = ["0.5,0.1,,0.3,-0.2,0.05,1e-3,0.5,-1.5,2,0,0,1", "0.6,x,0,0,0,0,0,1,2", "nan,0,0,0,0,0,0,0,0,0,0,0,1"]
    write("csv_fuzzer", "small_rig_currents", b"\x01" + (",".join(small) + "\n" + "\n".join(srows) + "\n").encode())
    write("csv_fuzzer", "no_header", b"\x00" + (rows[0] + "\n" + rows[2] + "\r\n").encode())


def lcm_seeds():
    """The first events of the reference log, whole, and a few events with a torn tail."""
    with open(os.path.join(ROOT, "data", "optotrak_errors5.lcmlog"), "rb") as f:
        log = f.read()
    events, pos = [], 0
    while pos + 28 <= len(log) and len(events) < 12:
        sync, _, _, clen, dlen = struct.unpack(">IqqiI", log[pos:pos + 28])
        assert sync == 0xEDA1DA01
        n = 28 + clen + dlen
        events.append(log[pos:pos + n])
        pos += n
    channels = {}
    for e in events:
        clen = struct.unpack(">i", e[20:24])[0]
        channels.setdefault(e[28:28 + clen], e)
    write("lcm_log_fuzzer", "first_events", b"".join(events[:6]))
    write("lcm_log_fuzzer", "one_of_each_channel", b"".join(channels.values()))
    write("lcm_log_fuzzer", "torn_tail", b"".join(events[:3]) + events[3][:40])


if __name__ == "__main__":
    rng = random.Random(13)
    decoder_seeds(rng)
    csv_seeds(rng)
    lcm_seeds()
