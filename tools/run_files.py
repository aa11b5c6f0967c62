"""Readers shared by the plotting tools: JSON files of a run, its TOML config, and
`section.key=value` override strings as the sweep records them."""
import json

try:
    import tomllib
except ImportError:  # pragma: no cover
    tomllib = None


def read_json(path):
    try:
        with open(path, encoding="utf-8") as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def typed(v):
    if isinstance(v, str):
        try:
            return float(v)
        except ValueError:
            return v.strip("\"'")
    return v


def load_config(path):
    if not path or tomllib is None:
        return {}
    try:
        with open(path, "rb") as f:
            return tomllib.load(f)
    except (OSError, ValueError):
        return {}


def overrides_dict(overrides):
    """["shaking.gamma=1.5", ...] -> {"shaking.gamma": 1.5, ...}"""
    over = {}
    for o in overrides or []:
        k, _, v = o.partition("=")
        over[k.strip()] = typed(v)
    return over
