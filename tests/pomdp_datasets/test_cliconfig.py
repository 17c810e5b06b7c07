"""The run-config -> flags generator: one field, one option, its help, default and choices from the field."""

from dataclasses import dataclass, field
from typing import ClassVar

import pytest

from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import OneLineParser
from pomdp_datasets.errors import BadInputError


@dataclass(frozen=True)
class Run:
    """A toy run config.

    Attributes:
        name: What it is called (documented in the class docstring).
    """

    CHOICES: ClassVar[dict] = {"mode": ("fast", "slow"), "parts": ("a", "b", "c")}

    name: str
    mode: str = "fast"
    """How it runs."""
    steps: int = 10
    """Steps to take."""
    rate: float | None = None
    """A rate; None: the preset."""
    loud: bool = False
    """Print more."""
    anneal: bool = True
    """Decay the rate."""
    levels: tuple[float, ...] = (1.0, 0.5)
    """One value per round."""
    parts: tuple[str, ...] = ("a", "b")
    """Parts to run."""
    overrides: dict = field(default_factory=dict)
    """Extra fields."""

    def __post_init__(self) -> None:
        if self.steps < 1:
            raise BadInputError(f"bad steps {self.steps!r}; it must be a whole number >= 1")


def parser() -> OneLineParser:
    p = OneLineParser(prog="run")
    add_config_arguments(
        p, Run, flags={"overrides": "--set", "steps": "--n"}, parsers={"parts": (str, "PART", "+")}
    )
    return p


def test_each_field_is_an_option_with_its_docs_default_and_choices():
    text = parser().format_help()
    for piece in (
        "--name NAME", "What it is called (documented in the class docstring) (required)",
        "--mode {fast,slow}", "one of fast, slow; default fast",
        "--n N", "Steps to take (default 10)", "--loud", "--anneal, --no-anneal",
        "--levels A,B,...", "(default 1.0,0.5)", "--parts PART [PART ...]", "--set KEY=VALUE", "(repeatable)",
    ):  # fmt: skip
        assert piece in " ".join(text.split()), piece


def test_the_parsed_options_build_the_config():
    argv = ["--name", "x", "--mode", "slow", "--n", "3", "--rate", "0.5", "--loud", "--no-anneal"]
    argv += ["--levels", "0.3,0", "--parts", "b", "c", "--set", "k=1", "--set", "s=text"]
    run = config_from_args(Run, parser().parse_args(argv))
    assert run == Run("x", "slow", 3, 0.5, True, False, (0.3, 0.0), ("b", "c"), {"k": 1, "s": "text"})
    assert config_from_args(Run, parser().parse_args(["--name", "y"])) == Run("y")
    assert config_from_args(Run, parser().parse_args(["--name", "y"]), steps=7).steps == 7


def test_bad_values_fail_in_parsing_or_when_the_config_is_built(capsys):
    for argv in (["--mode", "medium", "--name", "x"], ["--n", "ten", "--name", "x"], ["--parts", "d"], []):
        with pytest.raises(SystemExit) as done:
            parser().parse_args(argv)
        assert done.value.code == 2
    with pytest.raises(BadInputError, match="bad steps 0"):
        config_from_args(Run, parser().parse_args(["--name", "x", "--n", "0"]))
