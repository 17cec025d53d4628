#!/usr/bin/env python3
"""deploy/security/roles.txt against the code (issue 19's table of who writes what): every topic
it names is one of services/dds/topics.h (or the octcal/* of a reading role), every octcal
topic has exactly the one publishing role the issue gives it, every role the services and the
command line take is in it, and every service's own topics are in its role's lines.

    python3 tests/security_roles_test.py
"""
import re
import sys
from pathlib import Path

root = Path(__file__).resolve().parent.parent
problems = []
topics = set(re.findall(r'TopicSpec k\w+\{"(octcal/[a-z_/]+)"', (root / "services/dds/topics.h").read_text()))
if len(topics) != 14:
    problems.append(f"topics.h: found {len(topics)} topics, expected 14")

rules = {}  # (role, kind) -> topics
for n, line in enumerate((root / "deploy/security/roles.txt").read_text().splitlines(), 1):
    words = line.split()
    if not words or words[0].startswith("#"):
        continue
    role, kind, named = words[0], words[1], words[2:]
    if kind not in ("publish", "subscribe"):
        problems.append(f"roles.txt:{n}: {kind} is neither publish nor subscribe")
    for t in named:
        if t not in topics and not (kind == "subscribe" and t == "octcal/*"):
            problems.append(f"roles.txt:{n}: {t} is not an octcal topic")
    rules.setdefault((role, kind), set()).update(named)
roles = {r for r, _ in rules}

# The table: the one role that writes each topic.
writer = {
    "octcal/robot/state": "robot", "octcal/robot/run": "robot", "octcal/acquisition/request": "robot", "octcal/sim/robot_motion": "robot",
    "octcal/oct/volume": "acquisition", "octcal/oct/slide": "acquisition", "octcal/acquisition/status": "acquisition",
    "octcal/tip/raw": "tip-detection",
    "octcal/tip/corrected": "distortion", "octcal/oct/distortion": "distortion",
    "octcal/calibration/result": "estimation", "octcal/calibration/progress": "estimation",
    "octcal/calibration/health": "estimation",
    "octcal/calibration/control": "operator",
}
for t in sorted(topics):
    publishers = sorted(r for (r, k), ts in rules.items() if k == "publish" and t in ts)
    if publishers != [writer.get(t)]:
        problems.append(f"{t}: published by {publishers}, the issue says {writer.get(t)} alone")
for r in ("bridge", "navigation", "recorder"):
    if (r, "publish") in rules:
        problems.append(f"{r} reads only, roles.txt lets it publish {sorted(rules[(r, 'publish')])}")

# The roles the code takes, and each service's endpoints within its role.
specs = dict(re.findall(r'TopicSpec (k\w+)\{"(octcal/[a-z_/]+)"', (root / "services/dds/topics.h").read_text()))
for folder in (root / "services").iterdir():
    code = "".join(p.read_text() for p in folder.glob("*.[ch]*") if not p.name.endswith("_test.cc"))
    for role in re.findall(r'NamedNode\(options\.node, "[^"]*", "([a-z-]+)"\)', code):
        if role not in roles:
            problems.append(f"services/{folder.name} takes role {role}, which roles.txt does not have")
            continue
        reads = rules.get((role, "subscribe"), set())
        for kind, pattern in (("publish", r"Writer<[^>]*>[^;]*?\(node_, dds::(k\w+)\)|writer_\(node_, dds::(k\w+)"),
                              ("subscribe", r"reader_\(node_, dds::(k\w+)|Reader\(node_, dds::(k\w+)")):
            for match in re.findall(pattern, code):
                topic = specs[next(m for m in match if m)]
                allowed = rules.get((role, kind), set())
                if topic not in allowed and not (kind == "subscribe" and "octcal/*" in reads):
                    problems.append(f"services/{folder.name} ({role}) {'writes' if kind == 'publish' else 'reads'} {topic}, "
                                    "roles.txt does not let it")
if "operator" not in roles or "navigation" not in roles:
    problems.append("roles.txt lacks the command line's roles (operator, navigation)")

for p in problems:
    print("security_roles_test:", p, file=sys.stderr)
print(f"security_roles_test: {len(roles)} roles, {len(topics)} topics, {len(problems)} problems")
sys.exit(1 if problems else 0)
