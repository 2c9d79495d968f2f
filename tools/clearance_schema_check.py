#!/usr/bin/env python3
"""Validates a clearance session's `/clearance/step` messages against the JSON schema the
session itself carries for the channel (as a Foxglove user's tooling would), with the
`jsonschema` package, and checks the steps' story: increasing step numbers, each decision
naming its reason, and the run's logged verdicts matching the decisions.

Usage: tools/clearance_schema_check.py SESSION.mcap
"""
import json
import sys

import jsonschema
from mcap.reader import make_reader


def main(path):
    steps, verdicts, schema = [], [], None
    with open(path, "rb") as f:
        for sch, ch, msg in make_reader(f).iter_messages():
            if ch.topic == "/clearance/step":
                if schema is None:
                    assert sch.encoding == "jsonschema", sch.encoding
                    schema = json.loads(sch.data)
                    jsonschema.validators.validator_for(schema).check_schema(schema)
                d = json.loads(msg.data)
                jsonschema.validate(d, schema)
                steps.append(d)
            elif ch.topic == "/controller/events":
                d = json.loads(msg.data)
                if "clearance_verdict" in d:
                    verdicts.append(d["clearance_verdict"])
    if not steps:
        sys.exit(f"{path}: no /clearance/step message")
    for i, s in enumerate(steps):
        assert s["step"] == i, f"step {i} numbered {s['step']}"
        assert s["decision"]["reason"], f"step {i}: empty reason"
    assert len(verdicts) == len(steps), f"{len(steps)} steps but {len(verdicts)} verdicts fed"
    for s, v in zip(steps, verdicts):
        assert v["step"] == s["step"] and v["verdict"] == s["decision"]["action"], (s, v)
    top = max(s["airspeed_mps"] for s in steps)
    print(f"{path}: {len(steps)} clearance steps valid against their schema; highest "
          f"{top:.2f} m/s; last decision {steps[-1]['decision']['action']}")


if __name__ == "__main__":
    main(sys.argv[1])
