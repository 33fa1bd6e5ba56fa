"""Read an xpdcs run log with independent readers (the `mcap` packages from PyPI).

Checks that the file is finished and that every channel has a schema. A protobuf log is
decoded by `mcap-protobuf-support` from the descriptors the file carries (every message must
parse, and each /joint_states array must hold one value per joint); every JSON message validates
against its channel's jsonschema; /robot_description, CDR in either encoding, is decoded by
`mcap-ros2-support` from its ros2msg schema and must hold the URDF. The message count of each
channel must equal what the run reported (`log_messages` of `xpdcs run --json`). In a log
with /net/messages, each /joint_states' `latency_s` is recomputed from the delivered messages
of the period that the sample ends (the longest per channel) and must be what the log says.

usage: python3 check_log.py RUN.mcap RUN.json
"""

import json
import sys

import jsonschema
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory
from mcap_ros2.decoder import DecoderFactory as Ros2DecoderFactory


def main(log_path: str, run_json: str) -> None:
    expected = json.load(open(run_json))["log_messages"]
    counts: dict[str, int] = {}
    encodings: set[str] = set()
    validators: dict[int, jsonschema.protocols.Validator] = {}
    with open(log_path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory(), Ros2DecoderFactory()])
        summary = reader.get_summary()
        assert summary is not None, "the file is not finished (no summary section)"
        for channel in summary.channels.values():
            assert channel.schema_id != 0, f"{channel.topic} has no schema"
            schema = summary.schemas[channel.schema_id]
            pair = (schema.encoding, channel.message_encoding)
            allowed = [("protobuf", "protobuf"), ("jsonschema", "json"), ("ros2msg", "cdr")]
            assert pair in allowed, f"{channel.topic}: {pair}"
            if channel.topic == "/robot_description":
                assert pair == ("ros2msg", "cdr") and schema.name == "std_msgs/msg/String", pair
        joints = None
        by_topic = {c.topic: c for c in summary.channels.values()}
        deliveries: list[tuple[int, str, float]] = []
        states: list[tuple[int, list]] = []
        protobuf = {c.topic for c in summary.channels.values() if c.message_encoding == "protobuf"}
        for schema, channel, message in reader.iter_messages():
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
            encodings.add(channel.message_encoding)
            if channel.message_encoding == "json":
                if channel.id not in validators:
                    validators[channel.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
                value = json.loads(message.data)
                validators[channel.id].validate(value)
                if channel.topic == "/net/messages":
                    deliveries.append((nanoseconds(value["delivered_s"]), value["channel"], value["emulated_s"]))
                elif channel.topic == "/joint_states":
                    states.append((nanoseconds(value["timestamp"]), value["latency_s"]))
        for schema, channel, message, decoded in reader.iter_decoded_messages(
            topics=[t for t in ("/joint_states", "/tf") if t in counts and t in protobuf] + ["/robot_description"]
        ):
            if channel.topic == "/robot_description":
                assert "<robot" in decoded.data and decoded.data.rstrip().endswith("</robot>"), decoded.data[:200]
            elif channel.topic == "/joint_states":
                joints = len(decoded.name)
                arrays = ("position", "velocity", "reference_position", "error", "applied_torque", "apply_delay_s")
                assert all(len(getattr(decoded, a)) == joints for a in arrays), decoded
            else:
                assert len(decoded.transforms) > 0, decoded
    assert counts == expected, f"counts differ: file {counts}, run {expected}"
    periods = 0
    if deliveries:
        labels = by_topic["/joint_states"].metadata["latency_channels"].split(",")
        periods = check_latencies(labels, deliveries, states)
    print(
        f"python mcap reader: {sum(counts.values())} messages on {len(counts)} channels "
        f"({', '.join(sorted(encodings))}), all decoded or schema-valid"
        + (f"; {joints} joints" if joints else "")
        + (f"; latency_s of {periods} periods recomputed from /net/messages" if periods else "")
    )


def nanoseconds(seconds: float) -> int:
    return round(seconds * 1e9)


def check_latencies(labels: list[str], deliveries: list, states: list) -> int:
    """Each sample's latency_s from the deliveries of the period it ends; the periods compared."""
    deliveries.sort()
    states.sort(key=lambda s: s[0])
    at = 0
    for k, (t, latency) in enumerate(states):
        assert len(latency) == len(labels), (labels, latency)
        longest = [None] * len(labels)
        while at < len(deliveries) and deliveries[at][0] < t:
            _, label, emulated = deliveries[at]
            i = labels.index(label)
            longest[i] = emulated if longest[i] is None else max(longest[i], emulated)
            at += 1
        if k == 0:
            longest = [None] * len(labels)  # the first sample ends no period
        assert latency == longest, f"sample {k} at {t} ns: latency_s {latency}, from /net/messages {longest}"
    return len(states) - 1


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
