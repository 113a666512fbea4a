"""campaign.yaml read by the guarded YAML loader and checked against its schema.

The schema (``workflow/schemas/campaign.schema.yaml``) is shared with the workflow's
``validate()``; here its errors are worded for the person editing campaign.yaml, one line
per problem, and the checks the schema cannot express (cross-key names, finite numbers) added.
"""

from __future__ import annotations

import copy
import difflib
import functools
import math
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import jsonschema

from calib.campaign.errors import CampaignError, _where
from calib.campaign.layout import CONFIG_FILE
from calib.messages import quote as _q
from calib.model import FileProblem, decode_utf8, parse_yaml, read_input_bytes
from calib.workflow_files import workflow_dir

#: the one schema of campaign.yaml, shared with the workflow's validate() (project layout)
# (calib.workflow_files: the repository's workflow/, or the copy inside an installed package)
SCHEMA_PATH = workflow_dir() / "workflow" / "schemas" / "campaign.schema.yaml"

#: Largest campaign.yaml read, in bytes (a real one is about 1 KB).
MAX_CONFIG_BYTES = 1_000_000


def _read_yaml(path: Path) -> Any:
    """campaign.yaml parsed by the guarded loader (calib.model.parse_yaml): no aliases, no
    deep nesting, no duplicate keys, at most MAX_CONFIG_BYTES, never a symbolic link."""
    try:
        return parse_yaml(decode_utf8(read_input_bytes(path, MAX_CONFIG_BYTES, follow_symlinks=False)), CONFIG_FILE)
    except FileProblem as exc:
        raise CampaignError(
            f"{_where(CONFIG_FILE, exc.line)}: {exc.problem}", file=CONFIG_FILE, line=exc.line
        ) from None


@functools.lru_cache(maxsize=1)
def _schema() -> dict:
    schema = parse_yaml(SCHEMA_PATH.read_text(encoding="utf-8"), "the campaign schema")
    jsonschema.Draft202012Validator.check_schema(schema)
    return schema


def _properties_with_defaults(validator, properties, instance, schema):
    # Same behaviour as snakemake's validate(set_default=True): fill a missing key from its
    # `default` before validating it, so nested defaults inside a defaulted mapping apply too.
    if validator.is_type(instance, "object"):
        for name, subschema in properties.items():
            if isinstance(subschema, dict) and "default" in subschema:
                instance.setdefault(name, copy.deepcopy(subschema["default"]))
    yield from jsonschema.Draft202012Validator.VALIDATORS["properties"](validator, properties, instance, schema)


_DefaultingValidator = jsonschema.validators.extend(
    jsonschema.Draft202012Validator, {"properties": _properties_with_defaults}
)

_TYPE_WORDS = {
    "object": "a mapping",
    "array": "a list",
    "string": "text",
    "number": "a number",
    "integer": "an integer",
    "boolean": "true or false",
}


def _key_path(path: Iterable[Any]) -> str:
    text = ""
    for part in path:
        text += f"[{part}]" if isinstance(part, int) else (f".{part}" if text else str(part))
    return text


def _describe_schema_error(error: jsonschema.ValidationError) -> list[str]:
    """Messages a person editing campaign.yaml can act on, one per problem."""
    path = _key_path(error.absolute_path)
    where = f"in {path}" if path else "at top level"
    # (jsonschema types these as possibly unset; an error from iter_errors has them all)
    value: Any = error.instance
    spec: Any = error.validator_value
    schema: Mapping[str, Any] = error.schema if isinstance(error.schema, Mapping) else {}
    kind = error.validator
    if kind == "additionalProperties":
        known = list(schema.get("properties", {}))
        out = []
        for key in (k for k in value if k not in known):
            close = difflib.get_close_matches(str(key), known, n=1)
            hint = f" (did you mean {_q(close[0])}?)" if close else f" (known keys: {', '.join(known)})"
            out.append(f"unknown key {_q(key)} {where}{hint}")
        return out
    if kind == "required":
        return [f"missing key {_q(key)} {where}" for key in spec if key not in value]
    label = path or "top level"
    if kind == "type":
        expected = spec
        words = " or ".join(_TYPE_WORDS.get(t, t) for t in ([expected] if isinstance(expected, str) else expected))
        hint = " (quote it to keep it as text)" if expected == "string" else ""
        return [f"{label}: expected {words}, got {_q(value)}{hint}"]
    if kind == "enum":
        return [f"{label}: {_q(value)} is not one of {', '.join(map(str, spec))}"]
    if kind in ("minItems", "maxItems"):
        lo, hi = schema.get("minItems"), schema.get("maxItems")
        count = f"exactly {lo}" if lo == hi else (f"at least {lo}" if kind == "minItems" else f"at most {hi}")
        return [f"{label}: expected {count} items, got {len(value)}"]
    if kind == "uniqueItems":
        return [f"{label}: lists a name more than once: {_q(value)}"]
    if kind == "minLength":
        return [f"{label}: must not be empty"]
    if kind == "maxLength":
        return [f"{label}: must be a single character, got {_q(value)}"]
    if kind == "pattern":
        return [f"{label}: {_q(value)} must be one word (no spaces)"]
    if kind == "exclusiveMinimum":
        return [f"{label}: must be > {spec}, got {_q(value)}"]
    if kind == "minimum":
        return [f"{label}: must be ≥ {spec}, got {_q(value)}"]
    if kind == "minProperties":
        keys = ", ".join(schema.get("properties", {}))
        return [f"{label}: must not be empty (keys: {keys})"]
    return [f"{label}: {error.message}"]


def _validate_config(data: Any) -> None:
    """Validate against the schema, filling defaults in place; raise with every problem."""
    errors = sorted(
        _DefaultingValidator(_schema()).iter_errors(data),
        key=lambda e: (_key_path(e.absolute_path), e.validator),
    )
    messages = list(dict.fromkeys(m for e in errors for m in _describe_schema_error(e)))
    if messages:
        raise CampaignError([f"{CONFIG_FILE}: {m}" for m in messages], file=CONFIG_FILE)


def _check_config_names(config: Mapping[str, Any]) -> list[str]:
    """Cross-key checks that the schema cannot express."""
    problems = []
    export = config["tracker_export"]
    if export["delimiter"] == export["decimal"]:
        problems.append(f"tracker_export: delimiter and decimal mark are both {_q(export['delimiter'])}")
    targets = config["targets"]
    owner = {targets[key]: f"targets.{key}" for key in ("origin", "base", "tool")}
    owner.update(dict.fromkeys(targets["world"], "targets.world"))
    # A nest fixed to two links (or also used as a world target) would make its shots ambiguous.
    for mechanism, links in config["nests"].items():
        for link, names in links.items():
            for name in names:
                here = f"nests.{mechanism}.{link}"
                if name in owner:
                    problems.append(f"{here}: nest {_q(name)} is already listed under {owner[name]}")
                else:
                    owner[name] = here
    return [f"{CONFIG_FILE}: {p}" for p in problems]


def _check_finite(config: Any, path: str = "") -> list[str]:
    """A number in campaign.yaml that is .nan or .inf (the schema's number type admits them)."""
    if isinstance(config, dict):
        return [p for key, value in config.items() for p in _check_finite(value, f"{path}.{key}" if path else str(key))]
    if isinstance(config, list):
        return [p for k, value in enumerate(config) for p in _check_finite(value, f"{path}[{k}]")]
    if isinstance(config, float) and not math.isfinite(config):
        return [f"{CONFIG_FILE}: {path}: must be a finite number, got {config}"]
    return []
