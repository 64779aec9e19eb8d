"""Configuration: ``[tool.outlinebake]`` in ``pyproject.toml`` or ``outlinebake.toml``.

The file is found upwards from the working directory (the first
``outlinebake.toml``, or the first ``pyproject.toml`` that has a
``[tool.outlinebake]`` table). Keys are the options dataclasses' fields with
dashes; unknown keys are errors that name the key::

    [tool.outlinebake]
    fail-on = "error"              # check exits 1 at or above this severity
    baseline = "outlinebake-baseline.json"

    [tool.outlinebake.check]       # CheckOptions
    self-intersections = true

    [tool.outlinebake.repair]      # RepairOptions
    max-deviation = 0.005

    [tool.outlinebake.rules]       # severities by code or name: off, info, warning, error
    OB012 = "off"

    [[tool.outlinebake.overrides]] # later entries win
    paths = ["rooms/**"]
    class = "room"

    [[tool.outlinebake.overrides]]
    paths = ["decals/**", "terrain/*.glb"]
    class = "open"
    rules = { OB006 = "off" }

Override ``paths`` are globs relative to the folder of the config file
(``**`` spans folders, ``*`` does not).
"""

from __future__ import annotations

import dataclasses
import os
import re
import sys
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .core.check import RULES, CheckOptions, Severity, rule_for, with_severities
from .core.mesh import MESH_CLASSES
from .core.options import from_mapping
from .errors import ConfigError

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib


def _load_sections() -> dict[str, type]:
    """All option sections (:data:`outlinebake.sections.SECTIONS`), imported on first use:
    ``check`` needs no renderer."""
    from .sections import SECTIONS

    return SECTIONS


TOP_KEYS = {"fail-on", "baseline", "rules", "overrides"}  # plus one table per options section
OVERRIDE_KEYS = {"paths", "class", "rules", "check"}


@dataclass(frozen=True)
class Override:
    """Settings for the files matching some globs."""

    patterns: tuple[str, ...]
    mesh_class: str | None = None
    rules: Mapping[str, Severity] = field(default_factory=dict)
    check: Mapping[str, Any] = field(default_factory=dict)
    _regex: Any = None

    def matches(self, rel_path: str) -> bool:
        return bool(self._regex.match(rel_path))


def glob_to_regex(patterns: tuple[str, ...]) -> re.Pattern[str]:
    """One regex for several path globs: ``**`` any folders, ``*`` within a name, ``?`` one char."""
    parts = []
    for pat in patterns:
        pat = pat.replace("\\", "/")
        pat = pat[2:] if pat.startswith("./") else pat
        rx, i = "", 0
        while i < len(pat):
            c = pat[i]
            if pat.startswith("**/", i):
                rx += "(?:.*/)?"
                i += 3
            elif pat.startswith("**", i):
                rx += ".*"
                i += 2
            elif c == "*":
                rx += "[^/]*"
                i += 1
            elif c == "?":
                rx += "[^/]"
                i += 1
            else:
                rx += re.escape(c)
                i += 1
        parts.append(rx)
    return re.compile("^(?:" + "|".join(parts) + ")$")


@dataclass(frozen=True)
class Config:
    """Settings for one run, from a config file (or the defaults)."""

    path: Path | None = None
    root: Path = field(default_factory=Path.cwd)
    fail_on: Severity = Severity.ERROR
    baseline: Path | None = None
    rules: Mapping[str, Severity] = field(default_factory=dict)
    sections: Mapping[str, Any] = field(default_factory=dict)
    overrides: tuple[Override, ...] = ()

    def options(self, section: str, cls: type | None = None) -> Any:
        """The options dataclass of ``section`` with this config's values."""
        cls = cls or _load_sections()[section]
        base = self.sections.get(section)
        return (
            base
            if isinstance(base, cls)
            else from_mapping(cls, dict(base or {}), self._where(section))
        )

    def _where(self, section: str) -> str:
        return f"{self.path or 'options'} [{section}]"

    def relative(self, file: str | os.PathLike) -> str:
        """``file`` relative to the config's folder (as override globs match it), or
        absolute when it lies elsewhere; a symlink loop is taken as it is."""
        try:
            p = Path(file).resolve()
        except (OSError, RuntimeError):  # a symlink loop (RuntimeError before Python 3.13)
            p = Path(os.path.abspath(file))
        try:
            return p.relative_to(self.root.resolve()).as_posix()
        except ValueError:
            return p.as_posix()

    def check_options_for(
        self, file: str | os.PathLike, base: CheckOptions | None = None
    ) -> CheckOptions:
        """Check options for one file: the config's, then every matching override."""
        opts = base or self.options("check")
        opts = with_severities(opts, self.rules)
        rel = self.relative(file)
        for ov in self.overrides:
            if not ov.matches(rel):
                continue
            if ov.check:
                opts = from_mapping(CheckOptions, dict(ov.check), f"{self.path} [overrides]", opts)
            if ov.rules:
                opts = with_severities(opts, ov.rules)
            if ov.mesh_class:
                opts = dataclasses.replace(opts, mesh_class=ov.mesh_class)
        return opts

    def mesh_class_for(self, file: str | os.PathLike) -> str | None:
        """The class forced on a file by the overrides, if any."""
        cls = None
        rel = self.relative(file)
        for ov in self.overrides:
            if ov.mesh_class and ov.matches(rel):
                cls = ov.mesh_class
        return cls


def _severity(value: Any, where: str) -> Severity:
    try:
        return Severity(value)
    except ValueError:
        raise ConfigError(
            f"{where}: severity must be one of off, info, warning, error; got {value!r}"
        ) from None


def _rules(table: Any, where: str) -> dict[str, Severity]:
    if not isinstance(table, dict):
        raise ConfigError(f"{where}: 'rules' must be a table of rule = severity")
    out = {}
    for key, value in table.items():
        try:
            code = rule_for(key).code
        except KeyError:
            raise ConfigError(
                f"{where}: unknown rule '{key}'; rules: "
                + ", ".join(f"{r.code} ({r.name})" for r in RULES.values())
            ) from None
        out[code] = _severity(value, f"{where} rules.{key}")
    return out


def parse_config(data: Mapping[str, Any], path: Path | None = None) -> Config:
    """Validate a ``[tool.outlinebake]`` table (already parsed TOML)."""
    where = str(path) if path else "configuration"
    sections_ = _load_sections()
    for key in data:
        if key not in TOP_KEYS and key not in sections_:
            raise ConfigError(
                f"{where}: unknown key '{key}'; known keys: "
                + ", ".join(sorted(TOP_KEYS | set(sections_)))
            )
    root = path.parent if path else Path.cwd()
    sections: dict[str, Any] = {}
    for name, cls in sections_.items():
        table = data.get(name, {})
        if not isinstance(table, dict):
            raise ConfigError(f"{where}: [{name}] must be a table")
        for k in ("mesh-class", "severities"):
            if k in table or k.replace("-", "_") in table:
                raise ConfigError(
                    f"{where} [{name}]: unknown key '{k}'; use 'rules' and "
                    "'overrides' with 'class' instead"
                )
        sections[name] = from_mapping(cls, table, f"{where} [{name}]")
    overrides = []
    for i, ov in enumerate(data.get("overrides", [])):
        w = f"{where} overrides[{i}]"
        if not isinstance(ov, dict):
            raise ConfigError(f"{w}: each override must be a table")
        for key in ov:
            if key not in OVERRIDE_KEYS:
                raise ConfigError(
                    f"{w}: unknown key '{key}'; known keys: " + ", ".join(sorted(OVERRIDE_KEYS))
                )
        pats = ov.get("paths")
        if isinstance(pats, str):
            pats = [pats]
        if not pats or not all(isinstance(p, str) for p in pats):
            raise ConfigError(f"{w}: 'paths' must be a glob or a list of globs")
        cls = ov.get("class")
        if cls is not None and cls not in MESH_CLASSES:
            raise ConfigError(f"{w}: 'class' must be one of {', '.join(MESH_CLASSES)}; got {cls!r}")
        check = ov.get("check", {})
        from_mapping(CheckOptions, dict(check), w)  # validate now, apply per file later
        overrides.append(
            Override(
                tuple(pats), cls, _rules(ov.get("rules", {}), w), check, glob_to_regex(tuple(pats))
            )
        )
    baseline = data.get("baseline")
    if baseline is not None and not isinstance(baseline, str):
        raise ConfigError(f"{where}: 'baseline' must be a file path")
    return Config(
        path=path,
        root=root,
        fail_on=_severity(data.get("fail-on", "error"), f"{where} fail-on"),
        baseline=(root / baseline) if baseline else None,
        rules=_rules(data.get("rules", {}), where),
        sections=sections,
        overrides=tuple(overrides),
    )


def find_config(start: str | os.PathLike | None = None) -> Path | None:
    """The nearest ``outlinebake.toml`` or ``pyproject.toml`` with ``[tool.outlinebake]``."""
    here = Path(start or Path.cwd()).resolve()
    for folder in (here, *here.parents):
        own = folder / "outlinebake.toml"
        if own.is_file():
            return own
        py = folder / "pyproject.toml"
        if py.is_file():
            try:
                if "outlinebake" in tomllib.loads(py.read_text(encoding="utf-8")).get("tool", {}):
                    return py
            except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
                raise ConfigError(f"{py}: not valid TOML: {exc}") from exc
    return None


def load_config(path: str | os.PathLike | None = None, *, search: bool = True) -> Config:
    """Load ``path``, or the config found upwards from the working directory, or defaults."""
    p = Path(path) if path else (find_config() if search else None)
    if p is None:
        return Config()
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{p}: no such config file") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: not valid TOML: {exc}") from exc
    if p.name == "pyproject.toml":
        data = data.get("tool", {}).get("outlinebake", {})
    return parse_config(data, p.resolve())
