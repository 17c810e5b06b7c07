"""The manifest of a collected version: what was run, by which code, from which command."""

import subprocess
import sys
from collections.abc import Callable, Sequence
from datetime import UTC, datetime
from pathlib import Path

from collect.envs import get_task
from collect.experts import make_expert
from collect.request import CollectRequest
from pomdp_datasets import schema
from pomdp_datasets.command_line import recorded_command
from pomdp_datasets.manifest import Manifest, package_version
from pomdp_datasets.refs import shard_bounds
from pomdp_datasets.v3_writer import WRITER_FORMAT


def _extra(request: CollectRequest) -> dict:
    extra: dict = {**request.extra, "workers": request.workers}
    if request.ray is not None:
        extra["ray"] = request.ray
    if request.layouts != "all":
        skipped = request.layout_draw().skipped if request.reset_seeds is None else None
        extra["layout_split"] = {
            "split": request.layouts,
            "test_share": request.test_share,
            "skipped_seeds": skipped,
        }
    if request.shard is not None:
        first, end = shard_bounds(request.episodes, *request.shard)
        extra["shard"] = {
            "index": request.shard[0],
            "count": request.shard[1],
            "base_name": request.base_name,
            "episodes_total": request.episodes,
            "first_episode": first,
        }
    return extra


def git_commit_of_code() -> str | None:
    """The commit of the checkout this code runs from, or None outside a git checkout."""
    try:
        out = subprocess.run(
            ["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def manifest_maker(
    request: CollectRequest,
    seeds: list[int],
    info: dict,
    successes: int,
    resumed: int,
    command: Sequence[str] | None,
) -> Callable[[str], Manifest]:
    """The manifest of the collected version, given the version the store assigns it."""
    expert_params = make_expert(request.expert, request.env, **request.expert_params).params()
    git_commit = git_commit_of_code()
    extra = _extra(request) | ({"resumed_at_episode": resumed} if resumed else {})

    def make_manifest(version: str) -> Manifest:
        return version_manifest(
            name=request.dataset_name,
            version=version,
            parent=request.parent,
            env=request.env,
            start=request.start,
            expert=request.expert,
            expert_params=expert_params,
            seed=request.seed,
            episode_seeds=seeds,
            info=info,
            successes=successes,
            git_commit=git_commit,
            command=command,
            extra=extra,
        )

    return make_manifest


def version_manifest(
    *,
    name: str,
    version: str,
    parent: str | None,
    env: str,
    start: str,
    expert: str,
    expert_params: dict,
    seed: int,
    episode_seeds: list[int],
    info: dict,
    successes: int,
    git_commit: str | None,
    command: Sequence[str] | None,
    extra: dict,
) -> Manifest:
    """A written version's manifest: what made it, the writer's ``info`` (its totals, plus the version's
    ``layouts`` count and ``data_hash``) and the code that ran (``command`` None: this process's argv)."""
    return Manifest(
        name=name,
        version=version,
        parent=parent,
        env=env,
        env_id=get_task(env).env_id,
        start=start,
        expert=expert,
        expert_params=expert_params,
        seed=seed,
        episode_seeds=episode_seeds,
        episodes=info["total_episodes"],
        frames=info["total_frames"],
        success_rate=successes / info["total_episodes"],
        mean_length=info["total_frames"] / info["total_episodes"],
        package_version=package_version(),
        git_commit=git_commit,
        created=datetime.now(UTC).isoformat(timespec="seconds"),
        command=recorded_command(command if command is not None else sys.argv),
        lerobot_codebase_version=schema.CODEBASE_VERSION,
        layouts=info["layouts"],
        data_hash=info["data_hash"],
        writer_format=WRITER_FORMAT,
        extra=extra,
    )
