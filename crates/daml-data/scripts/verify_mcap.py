#!/usr/bin/env python3
"""Decode every message of DAML demo files with the official MCAP readers.

Usage: verify_mcap.py FILE_OR_DATASET_DIR [...]

For each .mcap file (a directory is searched recursively): reads the `daml.demo`
metadata record, decodes every message (foxglove.RawImage with the protobuf decoder
built from the schema embedded in the file, JSON channels with json), and checks that
every image has the width, height, encoding and byte size the metadata declares, that
every channel has one message per frame, and that the metadata checksum matches.
Exit code 1 on any problem.

Needs: pip install mcap mcap-protobuf-support
"""

import hashlib
import json
import sys
from pathlib import Path

from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory as ProtobufDecoderFactory


def check_file(path: Path) -> tuple[list[str], int]:
    problems = []
    decoders = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[ProtobufDecoderFactory()])
        metas = [m for m in reader.iter_metadata() if m.name == "daml.demo"]
        if len(metas) != 1:
            return [f"{path}: {len(metas)} daml.demo metadata records"], 0
        meta = metas[0].metadata
        body = "".join(f"{k}={v}\n" for k, v in sorted(meta.items()) if k != "checksum")
        if hashlib.sha256(body.encode()).hexdigest() != meta.get("checksum"):
            problems.append(f"{path}: metadata checksum mismatch")
        frames, width, height = int(meta["frames"]), int(meta["width"]), int(meta["height"])
        counts: dict[str, int] = {}
        f.seek(0)
        reader = make_reader(f, decoder_factories=[ProtobufDecoderFactory()])
        for schema, channel, message in reader.iter_messages():
            topic = channel.topic
            counts[topic] = counts.get(topic, 0) + 1
            if channel.message_encoding == "protobuf":
                if channel.id not in decoders:
                    decoders[channel.id] = ProtobufDecoderFactory().decoder_for(channel.message_encoding, schema)
                img = decoders[channel.id](message.data)
                bpp = {"rgb8": 3, "32FC1": 4}.get(img.encoding)
                if bpp is None:
                    problems.append(f"{path}: {topic} #{message.sequence}: encoding {img.encoding}")
                    continue
                if (img.width, img.height) != (width, height):
                    problems.append(f"{path}: {topic} #{message.sequence}: {img.width}x{img.height}, metadata says {width}x{height}")
                if img.step < width * bpp or len(img.data) < img.step * (height - 1) + width * bpp:
                    problems.append(f"{path}: {topic} #{message.sequence}: {len(img.data)} bytes, step {img.step}")
            elif channel.message_encoding == "json":
                value = json.loads(message.data)
                if topic in ("/robot/state", "/robot/action"):
                    dim = int(meta["state_dim" if topic == "/robot/state" else "action_dim"])
                    if len(value["values"]) != dim:
                        problems.append(f"{path}: {topic} #{message.sequence}: {len(value['values'])} values, expected {dim}")
                elif topic == "/robot/gripper":
                    float(value["close"])
            else:
                problems.append(f"{path}: {topic}: unexpected encoding {channel.message_encoding}")
        expected = ["/camera/rgb"]
        if meta["depth"] == "true":
            expected.append("/camera/depth")
        if meta["demo_type"] == "robot":
            expected += ["/robot/state", "/robot/action"]
            if meta["gripper"] == "true":
                expected.append("/robot/gripper")
        for topic in expected:
            if counts.get(topic, 0) != frames:
                problems.append(f"{path}: {topic} has {counts.get(topic, 0)} messages, metadata says {frames} frames")
        messages = sum(counts.values())
    return problems, messages


def main() -> int:
    files = []
    for arg in sys.argv[1:]:
        p = Path(arg)
        files += sorted(p.rglob("*.mcap")) if p.is_dir() else [p]
    if not files:
        print("no .mcap files given", file=sys.stderr)
        return 1
    all_problems, total = [], 0
    for path in files:
        try:
            problems, messages = check_file(path)
        except Exception as e:  # a reader error is a failed file, not a crash of the check
            problems, messages = [f"{path}: {type(e).__name__}: {e}"], 0
        all_problems += problems
        total += messages
    for p in all_problems:
        print(p, file=sys.stderr)
    print(f"{len(files)} files, {total} messages decoded, {len(all_problems)} problems")
    return 1 if all_problems else 0


if __name__ == "__main__":
    sys.exit(main())
