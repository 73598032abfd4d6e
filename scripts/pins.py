"""The exact pins of every dependency: ``[tool.uv] constraint-dependencies`` in pyproject.toml.

    python scripts/pins.py write    pin every distribution installed in this interpreter's
                                    environment (phongref itself excepted) at its installed version
    python scripts/pins.py clear    empty the pins (``make upgrade`` re-resolves without them)
    python scripts/pins.py show     print the pins, one per line
    python scripts/pins.py diff OLD compare the pins with those of another pyproject.toml

Run it with the environment's own interpreter (``.venv/bin/python``). Only the standard library is
used, so that it runs before anything is installed. ``make upgrade`` (scripts/upgrade.sh) calls it.
"""

from __future__ import annotations

import re
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PYPROJECT = ROOT / "pyproject.toml"
#: The list after this key in [tool.uv] is the pins; the comment above it says who writes it.
BLOCK = re.compile(r"^constraint-dependencies = \[\n(?P<body>.*?)^\]\n", re.M | re.S)
SELF = "phongref"


def canonical(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def read(path: Path = PYPROJECT) -> dict[str, str]:
    m = BLOCK.search(path.read_text(encoding="utf-8"))
    if m is None:
        raise SystemExit(f"pins: {path.name} has no 'constraint-dependencies = [' block in [tool.uv]")
    out = {}
    for line in re.findall(r'"([^"]+)"', m.group("body")):
        name, _, version = line.partition("==")
        out[name] = version
    return out


def write(pins: dict[str, str], path: Path = PYPROJECT) -> None:
    text = path.read_text(encoding="utf-8")
    if BLOCK.search(text) is None:
        raise SystemExit(f"pins: {path.name} has no 'constraint-dependencies = [' block in [tool.uv]")
    body = "".join(f'    "{name}=={version}",\n' for name, version in sorted(pins.items(), key=lambda kv: canonical(kv[0])))
    path.write_text(BLOCK.sub(lambda _: "constraint-dependencies = [\n" + body + "]\n", text, count=1), encoding="utf-8")


def installed() -> dict[str, str]:
    out = {}
    for dist in metadata.distributions():
        name = dist.metadata["Name"]
        if name and canonical(name) != SELF:
            out[canonical(name)] = dist.version
    return out


def main(argv: list[str]) -> int:
    cmd = argv[0] if argv else "show"
    if cmd == "write":
        pins = installed()
        write(pins)
        print(f"pins: wrote {len(pins)} exact pins into {PYPROJECT.name}")
    elif cmd == "clear":
        write({})
        print(f"pins: cleared the pins in {PYPROJECT.name}")
    elif cmd == "show":
        for name, version in read().items():
            print(f"{name}=={version}")
    elif cmd == "diff":
        old, new = read(Path(argv[1])), read()
        moved = [(n, old.get(n), new.get(n)) for n in sorted(set(old) | set(new)) if old.get(n) != new.get(n)]
        for name, a, b in moved:
            print(f"  {name}: {a or '(new)'} -> {b or '(dropped)'}")
        print(f"pins: {len(moved)} of {len(new)} moved")
    else:
        print(__doc__, file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
