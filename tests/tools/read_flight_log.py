"""An independent reader of hexad's flight log: the `mcap` package (PyPI) reads the file,
`mcap-ros2-support` decodes every message from its ros2msg schema text alone, as
Foxglove's and PlotJuggler's ROS 2 decoders do. Nothing here knows hexad's frame layouts.

Prints one JSON object: per topic the message count, whether the sequences of the file
order are strictly increasing, how many decoded messages do NOT re-encode to the bytes
of the message (each field packed little-endian at CDR alignment, in the order and with
the types the schema text gives), the first and last sequence and flight time; the FNV-1a
digest of every navigation output's r, v, q (the report's nav_digest); the events as
(seq, kind); the summary's statistics; and whether the report.json attachment is the
given file byte for byte.

usage: read_flight_log.py FLIGHT.mcap REPORT.json
"""

import json
import struct
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

PACK = {"uint8": "B", "uint32": "I", "uint64": "Q", "int64": "q", "float64": "d"}
FNV_OFFSET = 0xCBF29CE484222325
FNV_PRIME = 0x100000001B3
MASK = (1 << 64) - 1


def schema_fields(text):
    """(name, type, length or None) of each field line of a ros2msg text."""
    out = []
    for line in text.splitlines():
        line = line.strip()
        if not line or line.startswith("#"):
            continue
        ty, name = line.split()
        if "[" in ty:
            base, n = ty[:-1].split("[")
            out.append((name, base, int(n)))
        else:
            out.append((name, ty, None))
    return out


def packer(fields):
    """One struct for a schema's fields packed as XCDR1 little-endian (alignment from the
    data's start, the padding zero), and which fields are arrays."""
    fmt, offset = "<", 0
    for _, ty, n in fields:
        size = struct.calcsize(PACK[ty])
        pad = -offset % size
        fmt += "%dx" % pad if pad else ""
        fmt += PACK[ty] if n is None else "%d%s" % (n, PACK[ty])
        offset += pad + size * (1 if n is None else n)
    return struct.Struct(fmt), [(name, n is not None) for name, _, n in fields]


def reencode(packing, msg):
    """The decoded message's fields packed again by its schema's struct."""
    st, names = packing
    values = []
    for name, is_array in names:
        value = getattr(msg, name)
        if is_array:
            values.extend(value)
        else:
            values.append(value)
    return st.pack(*values)


def fnv(h, data):
    for b in data:
        h = ((h ^ b) * FNV_PRIME) & MASK
    return h


def main():
    path, report_path = sys.argv[1], sys.argv[2]
    topics = {}
    digest = FNV_OFFSET
    events = []
    fields_of = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            t = topics.setdefault(
                channel.topic,
                {"count": 0, "in_order": True, "mismatches": 0, "first_seq": None, "last_seq": None,
                 "first_ns": None, "last_ns": None, "schema": schema.name, "encoding": channel.message_encoding},
            )
            if schema.id not in fields_of:
                fields_of[schema.id] = packer(schema_fields(schema.data.decode()))
            if t["last_seq"] is not None and message.sequence <= t["last_seq"]:
                t["in_order"] = False
            t["count"] += 1
            if t["first_seq"] is None:
                t["first_seq"], t["first_ns"] = message.sequence, message.log_time
            t["last_seq"], t["last_ns"] = message.sequence, message.log_time
            if message.publish_time != message.log_time:
                t["mismatches"] += 1
            if reencode(fields_of[schema.id], decoded) != message.data[4:] or message.data[:4] != b"\x00\x01\x00\x00":
                t["mismatches"] += 1
            if channel.topic == "/hexad/nav":
                digest = fnv(digest, struct.pack("<10d", *decoded.r_eci_m, *decoded.v_eci_mps, *decoded.q_body_to_eci))
            elif channel.topic == "/hexad/events":
                events.append([decoded.seq, decoded.kind])
        stats = summary.statistics
        attachment_equal = None
        with open(report_path, "rb") as r:
            report_bytes = r.read()
        for a in reader.iter_attachments():
            if a.name == "report.json":
                attachment_equal = a.data == report_bytes
        metadata = {m.name: dict(m.metadata) for m in reader.iter_metadata()}
    print(json.dumps({
        "topics": topics,
        "nav_digest": "%016x" % digest,
        "events": events,
        "statistics": {"messages": stats.message_count, "channels": stats.channel_count,
                       "chunks": stats.chunk_count, "per_channel": {str(k): v for k, v in stats.channel_message_counts.items()}},
        "chunk_compression": sorted({c.compression for c in summary.chunk_indexes}),
        # A chunk that holds messages (the first holds only the schema and channel records)
        # without message indexes: Foxglove's reader rejects such a file.
        "chunks_unindexed": sum(1 for c in summary.chunk_indexes if c.message_end_time > 0 and not c.message_index_offsets),
        "report_attachment_equal": attachment_equal,
        "metadata": metadata,
    }))


if __name__ == "__main__":
    main()
