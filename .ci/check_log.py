"""Read an xpdcs run log with an independent reader (the `mcap` package from PyPI).

Checks that the file is finished, that every channel has a jsonschema, that every JSON
message validates against its channel's schema, and that the message count of each
channel equals what the run reported (`log_messages` of `xpdcs run --json`).

usage: python3 check_log.py RUN.mcap RUN.json
"""

import json
import sys

import jsonschema
from mcap.reader import make_reader


def main(log_path: str, run_json: str) -> None:
    expected = json.load(open(run_json))["log_messages"]
    counts: dict[str, int] = {}
    validators: dict[int, jsonschema.protocols.Validator] = {}
    with open(log_path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None, "the file is not finished (no summary section)"
        for channel in summary.channels.values():
            assert channel.schema_id != 0, f"{channel.topic} has no schema"
            schema = summary.schemas[channel.schema_id]
            assert schema.encoding == "jsonschema", f"{channel.topic}: schema encoding {schema.encoding}"
            assert channel.message_encoding == "json", f"{channel.topic}: {channel.message_encoding}"
        for schema, channel, message in reader.iter_messages():
            if channel.id not in validators:
                validators[channel.id] = jsonschema.Draft202012Validator(json.loads(schema.data))
            validators[channel.id].validate(json.loads(message.data))
            counts[channel.topic] = counts.get(channel.topic, 0) + 1
    assert counts == expected, f"counts differ: file {counts}, run {expected}"
    print(f"python mcap reader: {sum(counts.values())} messages on {len(counts)} channels, all schema-valid")


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
