"""Reading configuration files; the configurations shipped."""

from __future__ import annotations

from functools import cache
from importlib.resources import files
from pathlib import Path

from dpfdi.configs import EXAMPLES
from dpfdi.configuration.plant import PlantConfig
from dpfdi.errors import ConfigError

__all__ = ["EXAMPLES", "default_config", "example_config", "example_text", "load_config"]



def load_config(path: str | Path) -> PlantConfig:
    """Read and check a configuration file (TOML).

    Raises
    ------
    ConfigError
        ``FILE: FIELD: problem`` for the first problem in the file, or why it
        cannot be read.
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{path}: file not found") from None
    except UnicodeDecodeError:
        raise ConfigError(f"{path}: not a text file (expected UTF-8 TOML)") from None
    except OSError as error:
        raise ConfigError(f"{path}: cannot read: {error.strerror or error}") from None
    return PlantConfig.from_toml_text(text, str(path))


def example_text(name: str) -> str:
    """The text of a shipped configuration, comments included.

    >>> example_text("pump").splitlines()[0].startswith("#")
    True
    """
    if name not in EXAMPLES:
        raise ConfigError(f"unknown example {name!r}; expected one of {', '.join(EXAMPLES)}")
    return (files("dpfdi") / "configs" / f"{name}.toml").read_text(encoding="utf-8")


@cache
def example_config(name: str) -> PlantConfig:
    """A shipped configuration, parsed and checked (once: a configuration is immutable).

    >>> [group.name for group in example_config("pump").groups]
    ['P_el', 'P_hyd1', 'P_hyd2']
    """
    return PlantConfig.from_toml_text(example_text(name), f"dpfdi/configs/{name}.toml")


def default_config() -> PlantConfig:
    """The DP thruster of the paper (``configs/thruster.toml``)."""
    return example_config("thruster")
