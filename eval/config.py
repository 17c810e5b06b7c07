"""What a ``pomdp eval`` run is: the :class:`EvalConfig` (the CLI is generated from its fields)."""

from dataclasses import dataclass

from policies.devices import check_device
from pomdp_datasets.errors import check_whole
from pomdp_datasets.layouts import DEFAULT_TEST_SHARE, SPLITS, check_split
from pomdp_datasets.limits import check_workers
from pomdp_datasets.paths import check_output_file
from pomdp_datasets.ray_session import check_ray
from pomdp_datasets.refs import parse_ref


@dataclass(frozen=True)
class EvalConfig:
    """One evaluation: an agent on seeded episodes of a task from a start. Checked whole when built,
    before a policy is loaded."""

    policy: str
    """A save_pretrained policy folder, or an expert (dp; bot on BabyAI levels) or random."""
    env: str
    """Task, by our name or MiniGrid's id: memory-s11, MiniGrid-Unlock-v0 (pomdp tasks lists them)."""
    start: str = "default"
    """Named start: default, left_room, aisle, midpoint (pomdp tasks lists each task's)."""
    episodes: int = 100
    """Episodes to evaluate."""
    seed: int = 0
    """Root seed of the episodes' reset seeds (and of the random agent)."""
    workers: int = 1
    """Env processes (the CPUs of a local Ray with --ray)."""
    batch_size: int | None = None
    """Envs stepped together (default: 16 per worker)."""
    device: str | None = None
    """Torch device of the policy (default: the one its config names)."""
    json: str | None = None
    """Write the full result as JSON to this file."""
    gif: str | None = None
    """Render the first episodes as a GIF to this file."""
    gif_episodes: int = 3
    """Episodes in the GIF."""
    layouts: str = "all"
    """Only episodes whose layout is in this side of the task's split: train, test or all."""
    test_share: float = DEFAULT_TEST_SHARE
    """The share of the task's layouts the split puts in test."""
    held_out_from: tuple[str, ...] = ()
    """Only episodes whose layout none of these dataset versions holds (refs: NAME@rN, NAME, hub:...)."""
    ray: str | None = None
    """Run the episodes as Ray tasks: on the cluster at this address (HOST:PORT, as ray start --head prints
    it, or auto), or, with the flag alone, on a Ray of --workers CPUs started here and stopped with the
    command. The same results as without it (needs the ray extra: pip install -e '.[ray]')."""

    CHOICES = {"layouts": SPLITS}

    def __post_init__(self) -> None:
        # Here, not at the top: the env registry and the rollouts bring gymnasium and MiniGrid, which
        # ``pomdp eval --help`` (generated from this class) must not wait for.
        from collect.envs import canonical_task, check_start

        from .rollout import resolve_seeds

        object.__setattr__(self, "env", canonical_task(self.env))
        check_start(self.env, self.start)
        resolve_seeds(self.episodes, self.seed, None)
        check_workers("--workers", self.workers)
        check_ray(self.ray)
        check_device("--device", self.device)
        if self.batch_size is not None:
            check_whole("--batch-size", self.batch_size, 1)
        check_whole("--gif-episodes", self.gif_episodes, 1)
        check_output_file("--json", self.json)
        check_output_file("--gif", self.gif)
        check_split(self.layouts, self.test_share)
        for ref in self.held_out_from:
            parse_ref(ref)
