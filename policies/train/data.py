"""The dataset side of a run: resolve and check a version, build the policy config and the sampler from it.

The features are checked from ``meta/info.json`` before the frames are loaded: a dataset the policies
cannot read is refused in one line naming the feature, not with a shape error from inside ``forward``.
"""

import json
from dataclasses import dataclass, fields
from pathlib import Path

from lerobot.configs import FeatureType, PreTrainedConfig
from lerobot.policies.factory import make_policy_config
from lerobot.utils.feature_utils import dataset_to_policy_features

from policies import register_policies
from policies.common.batch import VIEW_SHAPE
from policies.common.belief import find_belief_targets
from policies.common.config import PomdpConfig
from policies.common.mission import token_table
from pomdp_datasets.env_state import StateLayout
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.mapped import cache_root, load_mapped
from pomdp_datasets.refs import parse_ref
from pomdp_datasets.resolve import resolve_dataset
from pomdp_datasets.sampling import EpisodeSampler, WindowSampler
from pomdp_datasets.schema import ACTION, DIRECTION, ENV_STATE, GRID
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import INFO_PATH

from .config import DEFAULT_EPISODE_BATCH, DEFAULT_WINDOW_BATCH, TrainConfig

INTEGER_DTYPES = ("uint8", "int8", "int16", "int32", "int64", "uint16", "uint32", "uint64")
# What the four policies read and predict, as dataset features: (shape, what the values are).
REQUIRED = {
    GRID: (VIEW_SHAPE, "the 7x7 (object, color, state) view"),
    DIRECTION: ((1,), "the agent's direction"),
    ACTION: ((1,), "MiniGrid's discrete action"),
}


@dataclass(frozen=True)
class TrainingData:
    """A resolved, verified dataset version in memory.

    Attributes:
        manifest: The version's manifest (exact ``ref``, ``content_hash``, env, start, seeds).
        folder: Its LeRobot ``root`` folder.
        hub_repo: ``ORG/REPO`` when it was given as a Hub reference, else None.
        features: LeRobot ``features`` from ``meta/info.json``.
        tensors: Every frame, as tensors on the run's device.
        loader: How they were read: ``mapped`` (memory-mapped from the column cache) or ``memory``.
    """

    manifest: Manifest
    folder: Path
    hub_repo: str | None
    features: dict[str, dict]
    tensors: EpisodeTensors
    loader: str = "memory"

    @property
    def source(self) -> str:
        """Where the version came from: ``hub:ORG/REPO@rN`` or the local ``NAME@rN``."""
        if self.hub_repo:
            return f"hub:{self.hub_repo}@{self.manifest.version}"
        return self.manifest.ref


def check_dataset_features(features: dict[str, dict], ref: str) -> None:
    """Check that a dataset gives what the policies read: the view, the direction, a discrete action.

    Raises:
        BadInputError: One line naming the dataset and the missing or mismatched feature.
    """
    for key, (shape, what) in REQUIRED.items():
        feature = features.get(key)
        if feature is None:
            raise BadInputError(
                f"dataset {ref} has no {key!r} feature ({what}); the pomdp policies need "
                f"{', '.join(REQUIRED)}"
            )
        if tuple(feature.get("shape", ())) != shape:
            raise BadInputError(
                f"dataset {ref} has {key} of shape {tuple(feature.get('shape', ()))}, but the pomdp "
                f"policies read {what} of shape {shape}"
            )
        if feature.get("dtype") not in INTEGER_DTYPES:
            kind = "discrete (integer)" if key == ACTION else "categorical (integer)"
            raise BadInputError(
                f"dataset {ref} has {key} of dtype {feature.get('dtype')!r}; the pomdp policies need a "
                f"{kind} {key}"
            )


def load_training_data(
    ref: str, store: LocalStore | None = None, device: str = "cpu", loader: str = "mapped"
) -> TrainingData:
    """Resolve ``ref``, check its features, read its frames (sha256- and data-hash-verified) onto ``device``.

    Args:
        ref: The dataset reference.
        store: The local store; the default store when None.
        device: Where the frames go (a GPU: copied there whole, from the maps).
        loader: ``mapped`` (:func:`pomdp_datasets.mapped.load_mapped`: the version's column cache,
            built on first use, memory-mapped) or ``memory`` (decoded into RAM). A version without a data
            hash (written before data hashes) cannot key a cache and is read into memory.

    Raises:
        BadInputError: An unknown reference, or features the policies cannot read.
        IntegrityError: Files that do not match the version's manifest.
        WriteFailed: A column cache that cannot be written (a full disk).
    """
    store = store if store is not None else LocalStore()
    parsed = parse_ref(ref)
    manifest, folder = resolve_dataset(parsed, store)
    features = json.loads((folder / INFO_PATH).read_text())["features"]
    check_dataset_features(features, manifest.ref)
    mapped = loader == "mapped" and bool(manifest.data_hash)
    if mapped:
        tensors = load_mapped(folder, manifest, cache_root(store.root))
    else:
        tensors = EpisodeTensors.from_folder(folder)
    if device != "cpu":
        tensors = tensors.to(device)
    hub_repo = parsed.name if parsed.hub else None
    return TrainingData(manifest, folder, hub_repo, features, tensors, "mapped" if mapped else "memory")


def _run_overrides(config: TrainConfig) -> dict:
    """The policy config fields a run sets: pushing off, then :meth:`TrainConfig.policy_fields`."""
    # Runs save locally; pushing is a separate, explicit step (and LeRobot refuses push_to_hub without a
    # repo_id when the saved config is fine-tuned with lerobot-train --policy.path).
    return {"push_to_hub": False, **config.policy_fields()}


def check_policy_options(config: TrainConfig) -> None:
    """The run's policy fields (``policy_overrides``, ``lr``, the belief weight), checked before any data
    is read or made.

    Raises:
        BadInputError: An unknown policy field or a value its config refuses.
    """
    register_policies()  # a fresh process (pomdp a2d) may check before anything imported the encoders
    try:
        make_policy_config(config.policy_type, **{"device": config.device, **_run_overrides(config)})
    except (TypeError, ValueError) as err:
        raise _bad_option(config, err) from err


def _bad_option(config: TrainConfig, err: Exception) -> BadInputError:
    """One line for a policy field its config refuses; an unknown one points to the list of keys."""
    hint = "; pomdp train --help lists the --policy-arg keys" if isinstance(err, TypeError) else ""
    return BadInputError(f"bad policy option for {config.policy_type}: {err}{hint}")


def build_policy_config(config: TrainConfig, data: TrainingData) -> PomdpConfig:
    """The policy config of a run: the dataset's features, the run's overrides, its learning rate and
    belief weight, with a belief weight the belief targets found from the dataset's full states, and the
    mission vocabulary from its tasks where ``mission.enabled`` asks for one (two or more missions).

    Features are split as ``lerobot-train`` does (``make_policy``): the action outputs, every other
    feature in; the policy itself keeps only the view and the direction.

    Raises:
        BadInputError: An unknown or invalid policy field, features the policy refuses, or a belief
            weight on a dataset without full states (or one whose full state never varies).
    """
    features = dataset_to_policy_features(data.features)
    outputs = {key: ft for key, ft in features.items() if ft.type is FeatureType.ACTION}
    inputs = {key: ft for key, ft in features.items() if key not in outputs}
    overrides = _run_overrides(config)
    register_policies()
    try:
        config_class = PreTrainedConfig.get_choice_class(config.policy_type)
        # A policy that reads timestamps must read them at the dataset's rate.
        if "fps" in {f.name for f in fields(config_class)}:
            overrides.setdefault("fps", float(data.tensors.fps))
        policy_config = make_policy_config(
            config.policy_type,
            input_features=inputs,
            output_features=outputs,
            device=config.device,
            **overrides,
        )
        policy_config.validate_features()
    except TypeError as err:
        raise _bad_option(config, err) from err
    except ValueError as err:
        raise BadInputError(f"{config.policy_type} cannot train on {data.manifest.ref}: {err}") from err
    if policy_config.belief_active and ENV_STATE in data.features:  # the grid the targets index
        layout = state_layout(data)
        policy_config.belief.grid = [layout.width, layout.height] if layout.known else None
    if policy_config.belief_active and policy_config.belief.targets is None:
        policy_config.belief.targets = belief_targets(data, policy_config.belief.objects)
    policy_config.mission.resolve(data.tensors.tasks)
    check_episode_lengths(policy_config, data)
    return policy_config


def state_layout(data: TrainingData) -> StateLayout:
    """The layout of the version's full state, as its ``meta/info.json`` records it.

    Raises:
        BadInputError: Recorded names that are not a full state's layout.
    """
    try:
        return StateLayout.from_feature(data.features[ENV_STATE])
    except ValueError as err:
        raise BadInputError(f"{data.manifest.ref}: {err}") from None


def belief_targets(data: TrainingData, objects: str = "types") -> list:
    """The belief targets of a training version (:func:`policies.common.belief.find_belief_targets`).

    Raises:
        BadInputError: If the version has no full state, or nothing in it varies.
    """
    state = data.tensors.environment_state
    if state is None:
        raise BadInputError(
            f"{data.manifest.ref} has no observation.environment_state for the belief loss; train with "
            "--belief-weight 0 (plain behaviour cloning)"
        )
    try:
        targets = find_belief_targets(state.cpu().numpy(), objects, state_layout(data))
    except ValueError as err:
        raise BadInputError(str(err)) from None
    if not targets:
        raise BadInputError(
            f"nothing in {data.manifest.ref}'s full state varies, so there is no belief to learn; train "
            "with --belief-weight 0 (plain behaviour cloning)"
        )
    return targets


def check_episode_lengths(policy_config: PomdpConfig, data: TrainingData) -> None:
    """A policy with a step limit (the transformer's ``max_len``) must fit the longest episode.

    Raises:
        BadInputError: If an episode is longer than the limit.
    """
    limit = getattr(policy_config, "max_len", None)
    longest = int(data.tensors.lengths.max())
    if limit is not None and longest > limit:
        raise BadInputError(
            f"{data.manifest.ref} has an episode of {longest} steps, past {policy_config.type}'s "
            f"max_len={limit}; set max_len={longest} or more"
        )


def resolved_batch_size(config: TrainConfig, policy_config: PomdpConfig) -> int:
    """The run's batch size: as given, else the default of its sampler."""
    if config.batch_size is not None:
        return config.batch_size
    return DEFAULT_EPISODE_BATCH if type(policy_config).per_step_targets else DEFAULT_WINDOW_BATCH


def make_sampler(
    policy_config: PomdpConfig, data: TrainingData, batch_size: int, seed: int
) -> WindowSampler | EpisodeSampler:
    """Whole padded episodes for the sequence models (a target per step), else windows of ``n_obs_steps``;
    with the full states of the supervised steps when the run trains the belief head, and each item's
    mission token ids when the policy reads missions."""
    options = {"batch_size": batch_size, "seed": seed, "state": policy_config.belief_active}
    if policy_config.mission.active:
        options["task_tokens"] = token_table(policy_config.mission, data.tensors.tasks)
    if type(policy_config).per_step_targets:
        return EpisodeSampler(data.tensors, **options)
    return WindowSampler(data.tensors, k=policy_config.n_obs_steps, **options)


def describe_sampler(sampler: WindowSampler | EpisodeSampler) -> str:
    """One line for the run description: what a batch is."""
    belief = ", with the full state of each target (belief loss)" if sampler.state else ""
    if sampler.task_tokens is not None:
        belief += f", with the mission's token ids ({sampler.task_tokens.shape[0]} missions)"
    if isinstance(sampler, EpisodeSampler):
        return f"whole episodes, padded at the end, {sampler.batch_size} per batch, a target per step{belief}"
    return f"windows of the last {sampler.k} frames, {sampler.batch_size} per batch, one target each{belief}"
