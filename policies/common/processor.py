"""Pre/post-processor pipelines shared by the four policies.

They are LeRobot's default pipelines (rename, batch, device, normalize / unnormalize, cpu), with our
own batch step in place of LeRobot's (see :class:`AddGridBatchDimStep`) and every feature type mapped to
IDENTITY: the grid and the actions are categorical and pass through untouched. The normalizer steps stay
so that lerobot-train can apply its usual overrides when it fine-tunes or resumes from a checkpoint.
"""

from dataclasses import dataclass
from typing import Any

import torch
from lerobot.configs import PipelineFeatureType, PolicyFeature
from lerobot.processor import (
    EnvTransition,
    PolicyAction,
    PolicyProcessorPipeline,
    ProcessorStep,
    ProcessorStepRegistry,
    TransitionKey,
)
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines

from pomdp_datasets.schema import DIRECTION, GRID

from .config import PomdpConfig


@ProcessorStepRegistry.register(name="pomdp_add_batch_dim")
@dataclass
class AddGridBatchDimStep(ProcessorStep):
    """Adds a batch dimension to a lone step: a (7, 7, 3) view, its direction and its action.

    It replaces LeRobot's batch step, which skips our grid and, worse, turns a batch of scalar actions
    (B,) into (1, B): here the grid alone decides whether the transition is batched.
    """

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        observation = transition.get(TransitionKey.OBSERVATION) or {}
        grid = observation.get(GRID)
        if not isinstance(grid, torch.Tensor) or grid.dim() != 3:
            return transition
        transition = transition.copy()
        observation = dict(observation)
        observation[GRID] = grid.unsqueeze(0)  # (7, 7, 3) -> (1, 7, 7, 3)
        if DIRECTION in observation:
            observation[DIRECTION] = torch.as_tensor(observation[DIRECTION]).reshape(1, 1)
        transition[TransitionKey.OBSERVATION] = observation
        action = transition.get(TransitionKey.ACTION)
        if isinstance(action, torch.Tensor):
            transition[TransitionKey.ACTION] = action.reshape(1, -1)  # () or (1,) -> (1, 1)
        return transition

    def transform_features(
        self, features: dict[PipelineFeatureType, dict[str, PolicyFeature]]
    ) -> dict[PipelineFeatureType, dict[str, PolicyFeature]]:
        return features


def make_pomdp_pre_post_processors(
    config: PomdpConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
) -> tuple[
    PolicyProcessorPipeline[dict[str, Any], dict[str, Any]],
    PolicyProcessorPipeline[PolicyAction, PolicyAction],
]:
    """Build the pipeline pair of a pomdp policy.

    Args:
        config: The policy config (its ``device`` and features).
        dataset_stats: Ignored: nothing is normalized, so no statistics are stored.

    Returns:
        The pre-processor and post-processor.
    """
    steps = make_default_policy_processor_steps(config, dataset_stats=None)
    return make_policy_processor_pipelines(
        input_steps=[
            steps.rename_observations,
            AddGridBatchDimStep(),
            steps.to_device,
            steps.normalize,
        ],
        output_steps=[steps.unnormalize, steps.to_cpu],
    )
