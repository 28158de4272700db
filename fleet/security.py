"""Authorised commanding: Zenoh user/password authentication and access control for a fleet.

``fleet security init SCENARIO --out DIR`` (and ``fleet run --secure``) writes:

- ``DIR/credentials.txt``: the router's dictionary, one random password per identity (every
  vehicle, ``sim``, ``coordinator``, ``coordinator-standby``, ``recorder``, ``launcher``,
  ``mavlink``), mode 0600;
- ``DIR/router.json5``: the router's configuration: user/password authentication against that
  dictionary and an access-control list that denies by default and allows, on ingress,
  only what each identity's role needs: a vehicle puts only on ``fleet/<its id>/**`` and
  ``sim/<its id>/command`` and declares only its own liveliness token; only the coordinators
  put plans (``fleet/*/plan``) and their acks; only the simulator puts ``sim/**`` and
  ``ocean/**`` and declares queryables; everything may be delivered (egress) to anyone
  authenticated, and anyone may subscribe and query;
- ``DIR/<identity>.json5``: each component's client configuration with its credentials.

A peer without valid credentials cannot connect at all; a component that tries to put on a key
its role does not own is dropped by the router, so, for instance, a vehicle's credentials
cannot command another vehicle or forge a plan. On top, the agents accept plans only from a
coordinator's sender id and with a newer (epoch, sequence).
"""

from __future__ import annotations

import json
import os
import secrets
from pathlib import Path

from fleet.scenario.specs import Scenario

SERVICES = ("sim", "coordinator", "coordinator-standby", "recorder", "launcher", "mavlink")
ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                "liveliness_token", "liveliness_query", "declare_liveliness_subscriber"]
LISTEN = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query", "query"]


def identities(scenario: Scenario) -> list[str]:
    return [v.id for v in scenario.vehicles] + list(SERVICES)


def _rule(rid: str, messages: list[str], key_exprs: list[str], flows=("ingress",)) -> dict:
    return {"id": rid, "permission": "allow", "flows": list(flows), "messages": messages,
            "key_exprs": key_exprs}


def access_control(scenario: Scenario, coordinator_on: str | None = None) -> dict:
    """The router's ACL for the fleet of ``scenario`` (deny by default). The vehicle
    ``coordinator_on`` (whose agent runs the coordinator) gets the coordinator's rights too."""
    names = identities(scenario)
    rules = [_rule("deliver", ALL_MESSAGES, ["**"], ("egress",)),
             _rule("listen", LISTEN, ["**"])]
    subjects = [{"id": "everyone", "usernames": names}]
    policies = [{"rules": ["deliver", "listen"], "subjects": ["everyone"]}]

    def role(name: str, puts: list[str], token: str, extra: list[dict] = ()) -> None:
        rid = f"{name}-role"
        rules.append(_rule(rid + "-put", ["put", "delete"], puts))
        rules.append(_rule(rid + "-token", ["liveliness_token"], [token]))
        for e in extra:
            rules.append(e)
        subjects.append({"id": name, "usernames": [name]})
        policies.append({"rules": [rid + "-put", rid + "-token"] + [e["id"] for e in extra],
                         "subjects": [name]})

    for v in scenario.vehicles:
        puts = [f"fleet/{v.id}/**", f"sim/{v.id}/command", "fleet/events"]
        if v.id == coordinator_on:
            puts += ["fleet/*/plan", "sim/ack/coordinator", "fleet/coordinator/**"]
            role(v.id, puts, f"fleet/alive/{v.id}",
                 [_rule(f"{v.id}-coordinator-token", ["liveliness_token"],
                        ["fleet/alive/coordinator"])])
            continue
        role(v.id, puts, f"fleet/alive/{v.id}")
    for c in ("coordinator", "coordinator-standby"):
        role(c, ["fleet/*/plan", "fleet/events", f"sim/ack/{c}", "fleet/coordinator/**"],
             f"fleet/alive/{c}")
    role("sim", ["sim/**", "ocean/**"], "fleet/alive/sim",
         [_rule("sim-serves", ["declare_queryable", "reply"], ["ocean/**"])])
    role("recorder", ["fleet/recorder/**"], "fleet/alive/recorder")
    role("launcher", ["fleet/events"], "fleet/alive/launcher")
    role("mavlink", ["fleet/mavlink-bridge/**"], "fleet/alive/mavlink")
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def _write_private(path: Path, text: str) -> None:
    path.write_text(text)
    os.chmod(path, 0o600)


def init(scenario: Scenario, out: Path, coordinator_on: str | None = None) -> dict[str, Path]:
    """Write the credentials, the router's configuration and one client configuration per
    identity into ``out``; returns identity -> its configuration file (and ``router``)."""
    out.mkdir(parents=True, exist_ok=True)
    os.chmod(out, 0o700)
    passwords = {name: secrets.token_urlsafe(24) for name in identities(scenario) + ["router"]}
    dictionary = out / "credentials.txt"
    _write_private(dictionary, "".join(f"{n}:{p}\n" for n, p in passwords.items() if n != "router"))
    files: dict[str, Path] = {}
    router = {"transport": {"auth": {"usrpwd": {"user": "router", "password": passwords["router"],
                                                "dictionary_file": str(dictionary.resolve())}}},
              "access_control": access_control(scenario, coordinator_on)}
    files["router"] = out / "router.json5"
    _write_private(files["router"], json.dumps(router, indent=1))
    for name in identities(scenario):
        conf = {"transport": {"auth": {"usrpwd": {"user": name, "password": passwords[name]}}}}
        files[name] = out / f"{name}.json5"
        _write_private(files[name], json.dumps(conf, indent=1))
    return files
