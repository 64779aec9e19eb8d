"""Write constraints/known-good.txt: every package of this environment, pinned.

Run it in the environment the test suite just passed in (a fresh venv after
``pip install ".[test]" && python -m pytest``):

    python tools/freeze_constraints.py            (write)
    python tools/freeze_constraints.py --check    (exit 1 if the file differs)

Studios then install exactly that environment with
``pip install -c constraints/known-good.txt ".[test]"`` (or ``.``).
Every installed distribution is listed as ``name==version`` except outlinebake
itself and the installer and build tools (pip, setuptools, wheel: pyproject's
``[build-system]`` governs those, and a pin here would fight it where
``PIP_CONSTRAINT`` reaches pip's isolated build); names are normalized (PEP 503)
and sorted. The header says on which Python and platform the pins were taken:
wheels of the geometry libraries are per platform, so the file is for that
Python minor version.
``tests/test_install.py`` checks that the pins satisfy pyproject.toml.
"""

from __future__ import annotations

import argparse
import platform
import re
import sys
from importlib import metadata
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "constraints" / "known-good.txt"
#: not pinned: the project itself, the installer and the build tools
SKIP = {"outlinebake", "pip", "setuptools", "wheel"}


def normalize(name: str) -> str:
    return re.sub(r"[-_.]+", "-", name).lower()


def pins() -> dict[str, str]:
    out: dict[str, str] = {}
    for dist in metadata.distributions():
        name = dist.metadata["Name"]
        if not name or normalize(name) in SKIP:
            continue
        out.setdefault(normalize(name), dist.version)
    return dict(sorted(out.items()))


def render(p: dict[str, str]) -> str:
    py = ".".join(map(str, sys.version_info[:2]))
    head = [
        "# The environment the test suite last passed in, every package pinned.",
        f"# Python {py} ({platform.python_implementation()}), {sys.platform} {platform.machine()}.",
        '# Install:      pip install -c constraints/known-good.txt ".[test]"',
        "# Regenerate:   python tools/freeze_constraints.py   (in that environment)",
        "",
    ]
    return "\n".join(head + [f"{name}=={version}" for name, version in p.items()]) + "\n"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="exit 1 if the file is not current")
    ap.add_argument("-o", "--output", type=Path, default=OUT)
    args = ap.parse_args(argv)
    text = render(pins())
    if args.check:
        current = args.output.read_text(encoding="utf-8") if args.output.is_file() else ""
        # the header's platform line may differ between machines; compare the pins
        strip = lambda t: [ln for ln in t.splitlines() if ln and not ln.startswith("#")]  # noqa: E731
        if strip(current) != strip(text):
            print(
                f"{args.output} is not this environment's; run python tools/freeze_constraints.py",
                file=sys.stderr,
            )
            return 1
        return 0
    args.output.parent.mkdir(parents=True, exist_ok=True)
    args.output.write_text(text, encoding="utf-8")
    print(f"wrote {args.output}: {len(text.splitlines()) - 5} pins")
    return 0


if __name__ == "__main__":
    sys.exit(main())
