#!/usr/bin/env python3
"""Summarise a baryon MCAP recording: profile, channels with their types, message
counts and time span, decoded with mcap-ros2-support.

usage: mcap_summary.py out/<run>/run.mcap
"""
import argparse
from collections import Counter

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory


def summary(path):
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        s = reader.get_summary()
        counts = Counter()
        for _schema, channel, _message, _decoded in reader.iter_decoded_messages():
            counts[channel.topic] += 1
    return header, s, counts


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("mcap", help="a run's recording, e.g. out/sb_galaxy/run.mcap")
    header, s, counts = summary(ap.parse_args().mcap)
    st = s.statistics
    print(f"profile {header.profile!r}, library {header.library!r}")
    print(f"{st.message_count} messages, {st.channel_count} channels, "
          f"{(st.message_end_time - st.message_start_time) * 1e-9:.3f} s at the clock scale")
    for cid, ch in sorted(s.channels.items()):
        schema = s.schemas[ch.schema_id]
        print(f"  {ch.topic:28s} {schema.name:32s} {counts[ch.topic]:6d} decoded")


if __name__ == "__main__":
    main()
