"""Load a ``save_pretrained`` policy folder of any registered type (the four encoders included), and read
the run description (``train_config.json``) beside it: the one place where every consumer (``pomdp eval``,
a2d, PPO, the studies, the plots) checks a policy folder, so a damaged one is one line, never a traceback.
"""

import contextlib
import io
import json
from pathlib import Path

from draccus.utils import DecodingError
from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import get_policy_class
from safetensors import SafetensorError, safe_open

from policies import register_policies
from policies.common.configuration_belief import BeliefTarget, targets_fingerprint
from policies.common.configuration_mission import vocabulary_fingerprint
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.refs import HUB_PREFIX

CONFIG_FILE = "config.json"
WEIGHTS_FILE = "model.safetensors"
RUN_FILE = "train_config.json"


def load_policy(path: str | Path, device: str | None = None):
    """Load a ``save_pretrained`` policy folder of any registered type (``policies`` included).

    Raises:
        BadInputError: A Hub reference (not supported yet), a missing folder, or one that holds no
            loadable policy: a ``config.json`` that is not JSON, names an unknown type or fields that type
            does not take (belief targets included), weights that are damaged or do not fit it, or a
            damaged ``train_config.json``.
    """
    text = str(path)
    if text.startswith(HUB_PREFIX):
        raise BadInputError(f"hub policy references ({text!r}) are not supported yet; give a local folder")
    folder = Path(path)
    if not folder.is_dir():
        raise BadInputError(f"no policy folder {text!r}")
    if not (folder / CONFIG_FILE).is_file():
        raise BadInputError(f"{text!r} holds no {CONFIG_FILE}: not a save_pretrained policy folder")
    register_policies()
    config = read_policy_config(folder)
    if (folder / RUN_FILE).is_file():  # read by eval (the training layouts), the plots and the studies
        _check_trained_targets(config, read_run_description(folder / RUN_FILE), folder)
    if device is not None:
        config.device = device
    _check_weights(folder / WEIGHTS_FILE)
    try:
        # from_pretrained prints "Loading weights from local directory" on stdout. Strict: a weight the
        # config has no place for, or one it lacks, is a damaged folder, not random initialization.
        with contextlib.redirect_stdout(io.StringIO()):
            return get_policy_class(config.type).from_pretrained(folder, config=config, strict=True)
    except (OSError, RuntimeError, SafetensorError) as err:
        raise BadInputError(
            f"the weights in {folder / WEIGHTS_FILE} do not fit its {CONFIG_FILE}: {_first_line(err)}"
        ) from err
    except (ValueError, KeyError, TypeError) as err:  # the policy refuses its config
        raise BadInputError(f"cannot load the policy in {text!r}: {_first_line(err)}") from err


def read_policy_config(folder: Path) -> PreTrainedConfig:
    """The policy config of ``folder/config.json``, checked field by field.

    Raises:
        BadInputError: Naming the file and what is wrong in it (the valid types for an unknown one).
    """
    path = Path(folder) / CONFIG_FILE
    raw = _read_json(path, "policy config")
    kind = raw.get("type")
    known = sorted(t for t in PreTrainedConfig.get_known_choices() if t.startswith("pomdp_"))
    if not isinstance(kind, str) or kind not in PreTrainedConfig.get_known_choices():
        raise BadInputError(f"unknown policy type {kind!r} in {path}; valid choices: {', '.join(known)}")
    belief = raw.get("belief")
    targets = belief.get("targets") if isinstance(belief, dict) else None
    if targets is not None:
        _check_belief_targets(targets, path)
    try:
        return PreTrainedConfig.from_pretrained(folder)
    except (DecodingError, OSError, ValueError, KeyError, TypeError) as err:
        raise BadInputError(f"{path} is not a valid {kind} config: {_first_line(err)}") from err


def _check_trained_targets(config: PreTrainedConfig, run: dict, folder: Path) -> None:
    """The belief targets and the mission vocabulary in ``config.json`` are the ones the policy was
    trained with, where ``train_config.json`` recorded them (runs from before it did are not checked).

    Raises:
        BadInputError: Targets or words edited after training, even ones that still fit the weights' shapes.
    """
    trained = run.get("belief_targets_sha256")
    belief = getattr(config, "belief", None)
    if trained is not None and targets_fingerprint(getattr(belief, "targets", None)) != trained:
        raise BadInputError(
            f"the belief targets in {folder / CONFIG_FILE} are not the ones the policy was trained with "
            f"({RUN_FILE} records another set): the folder was edited; use the folder pomdp train wrote"
        )
    words = run.get("mission_vocabulary_sha256")
    mission = getattr(config, "mission", None)
    if words is not None and vocabulary_fingerprint(getattr(mission, "vocabulary", None)) != words:
        raise BadInputError(
            f"the mission vocabulary in {folder / CONFIG_FILE} is not the one the policy was trained with "
            f"({RUN_FILE} records another): the folder was edited; use the folder pomdp train wrote"
        )


def _check_belief_targets(targets: object, path: Path) -> None:
    if not isinstance(targets, list) or not all(isinstance(t, dict) for t in targets):
        raise BadInputError(f"belief.targets in {path} must be a list of {{index, name, classes}} objects")
    for target in targets:
        try:
            BeliefTarget(**target)
        except (TypeError, ValueError) as err:
            raise BadInputError(f"bad belief target in {path}: {_first_line(err)}") from err


def _check_weights(path: Path) -> None:
    """The weights file is there and its header reads (a truncated or random file does not)."""
    if not path.is_file():
        raise BadInputError(f"no {path.name} in {path.parent}: the policy's weights are missing")
    try:
        with safe_open(str(path), framework="pt") as weights:
            weights.keys()
    except (SafetensorError, OSError) as err:
        raise BadInputError(f"{path} is damaged (not a whole safetensors file: {_first_line(err)})") from err


def read_run_description(path: Path) -> dict:
    """A run description (``train_config.json``): a JSON object whose ``dataset``, ``train`` and
    ``policy_type``, where present, have the types ``pomdp train`` writes.

    Raises:
        BadInputError: Naming the file and what is wrong in it.
    """
    run = _read_json(Path(path), "run description")
    expected = {"dataset": dict, "train": dict, "policy_type": str}
    for key, kind in expected.items():
        if key in run and not isinstance(run[key], kind):
            raise BadInputError(f"{path}: {key!r} must be a JSON {kind.__name__}, not {run[key]!r}")
    dataset = run.get("dataset", {})
    for key in ("ref", "content_hash"):
        if dataset.get(key) is not None and not isinstance(dataset[key], str):
            raise BadInputError(f"{path}: dataset.{key} must be a string, not {dataset[key]!r}")
    return run


def _read_json(path: Path, what: str) -> dict:
    try:
        content = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise BadInputError(f"cannot read the {what} {path}: {_first_line(err)}") from err
    if not isinstance(content, dict):
        raise BadInputError(f"the {what} {path} is not a JSON object")
    return content


def _first_line(err: BaseException) -> str:
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    if len(lines) > 1 and lines[0].lower().startswith("error(s) in loading"):
        lines = lines[1:]  # torch's header; the first mismatch says more
    text = lines[0] if lines else type(err).__name__
    return text if len(text) <= 240 else text[:237] + "..."
