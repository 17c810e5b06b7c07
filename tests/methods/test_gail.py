"""GAIL: a short run on memory-s7, the discriminator learning a trivial case, the accuracy limit."""

import json

import pytest
import torch

from collect.collector import CollectRequest, collect
from methods.gail import Args, Discriminator, main
from methods.gail.gail import disc_loss, expert_stacks, update_discriminator
from methods.ppo.ppo import fresh_actor
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.loader import EpisodeTensors
from tests.fixtures.policies import TINY

K = 5


@pytest.fixture
def bc_folder(tmp_path):
    """A tiny untrained frame-stack policy saved as a policy folder (stands in for a BC checkpoint)."""
    folder = tmp_path / "bc"
    fresh_actor(dict(TINY), seed=0).save_pretrained(folder)
    return str(folder)


@pytest.fixture
def expert_data(store):
    collect(CollectRequest(env="memory-s7", start="midpoint", episodes=4, name="gail-expert"), store, False)
    return "gail-expert"


def trivial_pairs(n: int, seed: int):
    """Expert: blank views, facing east, always action 2. Agent: random views, directions and actions."""
    gen = torch.Generator().manual_seed(seed)
    valid = torch.ones(n, K, dtype=torch.bool)
    expert = {"grid": torch.ones(n, K, 7, 7, 3, dtype=torch.uint8), "direction": torch.zeros(n, K).long()}
    agent = {
        "grid": torch.randint(0, 3, (n, K, 7, 7, 3), generator=gen, dtype=torch.uint8),
        "direction": torch.randint(0, 4, (n, K), generator=gen),
    }
    return (
        (expert | {"valid": valid}, torch.full((n,), 2)),
        (agent | {"valid": valid}, torch.randint(0, 7, (n,), generator=gen)),
    )


def make_disc(**overrides):
    args = Args(init="unused", disc_batch_size=64, disc_lr=3e-3, **overrides)
    encoder = fresh_actor(dict(TINY), seed=0).encoder
    return args, Discriminator(encoder, 32, args.disc_use_action, train_encoder=False)


def test_discriminator_separates_expert_from_random_histories(one_torch_thread):
    args, disc = make_disc(disc_updates_per_iter=10)
    opt = torch.optim.Adam(disc.net.parameters(), lr=args.disc_lr)
    expert, agent = trivial_pairs(256, seed=0)
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        first = disc_loss(disc, *expert, *agent)[1]["disc_accuracy"]
    for _ in range(5):
        update_discriminator(disc, opt, expert, agent, args, gen)
    with torch.no_grad():
        last = disc_loss(disc, *expert, *agent)[1]
    assert first < 0.8 and last["disc_accuracy"] > 0.95
    assert last["disc_expert_prob"] > 0.8 > 0.2 > last["disc_agent_prob"]
    reward_e = disc.reward(expert[0], expert[1], clip=10.0).mean()
    assert reward_e > disc.reward(agent[0], agent[1], clip=10.0).mean() > 0  # -log(1 - D): always > 0
    assert disc.reward(agent[0], agent[1], clip=10.0, form="logit").mean() < 0


def test_accuracy_limit_skips_updates(one_torch_thread):
    args, disc = make_disc(disc_updates_per_iter=3, disc_max_accuracy=0.6)
    opt = torch.optim.Adam(disc.net.parameters(), lr=args.disc_lr)
    expert, agent = trivial_pairs(256, seed=1)
    gen = torch.Generator().manual_seed(0)
    for _ in range(20):  # train past the threshold; the limit only stops it once it is above
        stats = update_discriminator(disc, opt, expert, agent, args, gen)
        if stats["updated"] == 0:
            break
    assert stats["updated"] == 0 and stats["disc_accuracy"] > 0.6
    before = [p.clone() for p in disc.parameters()]
    assert update_discriminator(disc, opt, expert, agent, args, gen)["updated"] == 0
    assert all(torch.equal(a, b) for a, b in zip(before, disc.parameters(), strict=True))


def test_expert_stacks_lead_with_absent_frames(expert_data):
    data = EpisodeTensors.from_store(expert_data)
    obs, action = expert_stacks(data, K)
    first = int(data.starts[1])
    assert obs["valid"][first].tolist() == [False] * (K - 1) + [True]
    assert obs["grid"][first, : K - 1].sum() == 0
    assert torch.equal(obs["grid"][first, -1], data.grid[first]) and torch.equal(action, data.action)


@pytest.mark.parametrize("limit", [None, 1e-9], ids=["plain", "always-skip"])
def test_short_run_on_memory(tmp_path, bc_folder, expert_data, limit, one_torch_thread):
    args = Args(
        init=bc_folder, expert=expert_data, total_timesteps=256, num_envs=4, num_steps=32,
        num_minibatches=2, update_epochs=1, disc_batch_size=32, disc_updates_per_iter=2,
        disc_max_accuracy=limit, eval_episodes=4, out=str(tmp_path / "run"), quiet=True,
    )  # fmt: skip
    result = main(args)
    rows = [json.loads(line) for line in (tmp_path / "run" / "log.jsonl").read_text().splitlines()]
    assert len(rows) == 2 and all(r["gail_reward"] > 0 for r in rows)
    expected = 0 if limit else 2
    assert [r["disc_updated"] for r in rows] == [expected, expected]
    assert result["disc_skipped"] == (2 if limit else 0)
    assert 0.0 <= result["eval"]["explore_left_share"] <= 1.0
    assert (tmp_path / "run" / "policy" / "config.json").is_file()


def test_args_need_init():
    with pytest.raises(BadInputError, match="--init"):
        Args()
    with pytest.raises(BadInputError, match="disc_max_accuracy"):
        Args(init="x", disc_max_accuracy=1.5)
