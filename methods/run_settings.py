"""A stopped run continues only with the settings it started with (``--resume`` of ``a2d`` and ``dagger``)."""

import json
from dataclasses import asdict
from pathlib import Path

from pomdp_datasets.errors import BadInputError


def check_same_settings(config, saved: dict, out: Path, may_change: tuple[str, ...] = ()) -> None:
    """Raises BadInputError naming every field of the run config ``config`` (a dataclass) that differs from
    ``saved`` (the run's ``config.json`` in ``out``), the fields in ``may_change`` aside."""
    now = json.loads(json.dumps(asdict(config)))  # tuples as the saved lists
    differ = [
        f"{key} {saved.get(key)!r} -> {value!r}"
        for key, value in now.items()
        if saved.get(key) != value and key not in may_change
    ]
    if differ:
        raise BadInputError(f"cannot resume {out} with other settings: {'; '.join(differ)}")
