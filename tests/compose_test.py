#!/usr/bin/env python3
"""docker/compose.yaml and tests/or_topology.sh describe the same operating room (issue 19): the
same hosts with the same services, each service with the same identity, shared memory where
volumes are handed over in memory and nowhere else, and the addresses of
deploy/or/fastdds_profiles.xml. No Docker engine runs here, so this is what keeps the compose
file from drifting away from the topology that the namespace test runs.

    python3 tests/compose_test.py   (exit 0 when they agree; each disagreement on stderr)
"""
import re
import shlex
import sys
from pathlib import Path

import yaml

root = Path(__file__).resolve().parent.parent
problems = []


def check(ok, what):
    if not ok:
        problems.append(what)


# The namespace test: its HOSTS table and its `on`/`run HOST NAME COMMAND...` processes.
script = (root / "tests/or_topology.sh").read_text()
table = re.search(r'^HOSTS="(.*?)"$', script, re.S | re.M).group(1)
hosts = {}  # host -> (address, identities)
for line in table.splitlines():
    host, address, identities = line.split()
    hosts[host] = (address, set(identities.split(",")))
processes = {}  # name -> (host, role, argv after the binary)
for line in script.splitlines():
    m = re.match(r'\s*(?:if ! )?(on|run) ([a-z-]+) ([a-z-]+) "\$(bin/octcal-[a-z-]+|octcal)" ?(.*?)(?:; then)?$', line)
    if not m:
        continue
    _, host, name, binary, rest = m.groups()
    args = shlex.split(rest.replace('"$', '"'))
    if binary == "octcal":
        role = args[args.index("--security-role") + 1] if "--security-role" in args else "operator"
        service = "octcal"
    else:
        service = binary.split("octcal-")[1]
        role = None  # the service's own, below
    processes[name] = (host, role, service, args)
check(len(processes) == 8, f"or_topology.sh: expected 8 processes, found {sorted(processes)}")

# Each service binary's own role: services/CMakeLists.txt names its folder, its NamedNode call
# there the role.
binary_role = {}
cmake = (root / "services/CMakeLists.txt").read_text()
for folder, binary in re.findall(r"octcal_service\((\w+) octcal-([a-z-]+)", cmake):
    for path in (root / "services" / folder).glob("*.cc"):
        for role in re.findall(r'NamedNode\(options\.node, "[^"]*", "([a-z-]+)"\)', path.read_text()):
            binary_role[binary] = role
for name, (host, role, service, _) in list(processes.items()):
    if service != "octcal":
        check(service in binary_role, f"{name}: no role found for octcal-{service} in services/")
        processes[name] = (host, binary_role.get(service, "?"), service, processes[name][3])

compose = yaml.safe_load((root / "docker/compose.yaml").read_text())
services = compose["services"]
check(set(services) == set(processes),
      f"services: compose has {sorted(services)}, or_topology.sh runs {sorted(processes)}")

# Roles that read or write volumes or slides (deploy/security/roles.txt).
volume_roles = set()
for line in (root / "deploy/security/roles.txt").read_text().splitlines():
    words = line.split()
    if words and not words[0].startswith("#") and {"octcal/oct/volume", "octcal/oct/slide"} & set(words[2:]):
        volume_roles.add(words[0])

for name, s in services.items():
    if name not in processes:
        continue
    host, role, service, args = processes[name]
    check(s.get("profiles") == [host], f"{name}: compose profiles {s.get('profiles')}, or_topology.sh host {host}")
    check(role in hosts[host][1], f"{name}: role {role} is not among {host}'s identities {sorted(hosts[host][1])}")
    check(s.get("network_mode") == "host", f"{name}: not on its host's network")
    env = s.get("environment", {})
    check(env.get("FASTRTPS_DEFAULT_PROFILES_FILE", "").endswith("deploy/or/fastdds_profiles.xml"),
          f"{name}: not on deploy/or/fastdds_profiles.xml")
    check(env.get("OCTCAL_SECURITY_DIR") == "/run/secrets/octcal", f"{name}: credentials not in /run/secrets/octcal")
    # Its identity and the shared files, nothing of another role.
    targets = sorted(x["target"] for x in s.get("secrets", []))
    want = sorted(["/run/secrets/octcal/identity_ca.pem", "/run/secrets/octcal/permissions_ca.pem",
                   "/run/secrets/octcal/governance.smime"] +
                  [f"/run/secrets/octcal/{role}/{f}" for f in ("cert.pem", "key.pem", "permissions.smime")])
    check(targets == want, f"{name}: secrets {targets}, want {want}")
    for x in s.get("secrets", []):
        source = compose["secrets"][x["source"]]["file"]
        check(source.endswith("/" + x["target"].split("/run/secrets/octcal/")[1]),
              f"{name}: secret {x['source']} is {source}, mounted as {x['target']}")
    # Shared memory exactly where two volume handlers share a host.
    sharing = role in volume_roles and sum(
        1 for h, r, _, _ in processes.values() if h == host and r in volume_roles) > 1
    check((s.get("ipc") == "host") == sharing, f"{name}: ipc {s.get('ipc')}, shares volumes in memory: {sharing}")
    command = s.get("command", [])
    check(command[:1] == [service], f"{name}: compose runs {command[:1]}, or_topology.sh {service}")
    flags = [a for a in args if a.startswith("--") and a not in ("--json", "--timeout", "--out", "--model-out",
                                                                   "--truth-out")]
    check(all(f in command for f in flags), f"{name}: or_topology.sh passes {flags}, compose {command}")
    if "--bind" in command:
        check(command[command.index("--bind") + 1] == hosts[host][0], f"{name}: binds another host's address")

# Each host holds the identities its services use, and the OR profile knows each host.
for host, (address, identities) in hosts.items():
    used = {processes[n][1] for n in processes if processes[n][0] == host}
    check(used == identities, f"{host}: or_topology.sh gives it {sorted(identities)}, its services use {sorted(used)}")
profile = (root / "deploy/or/fastdds_profiles.xml").read_text()
peers = set(re.findall(r"<initialPeersList>(.*?)</initialPeersList>", profile, re.S))
check(len(peers) == 1, "deploy/or/fastdds_profiles.xml: the participant profiles' initial peers differ")
for p in peers:
    check(set(re.findall(r"<address>([0-9.]+)</address>", p)) == {a for a, _ in hosts.values()},
          f"deploy/or/fastdds_profiles.xml: initial peers {p.split()} are not the hosts' addresses")

for p in problems:
    print("compose_test:", p, file=sys.stderr)
print(f"compose_test: {len(services)} services on {len(hosts)} hosts, {len(problems)} disagreements")
sys.exit(1 if problems else 0)
