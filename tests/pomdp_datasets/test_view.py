"""Stored episodes drawn from the data alone: the pixels of the env's own rendering, the ``view`` command's
GIF and PNG, and the dataset card's picture pushed beside the card."""

import io

import numpy as np
import pytest
from minigrid.core.constants import TILE_PIXELS
from minigrid.utils.rendering import highlight_img
from PIL import Image

from collect.collector import CollectRequest, collect
from collect.envs import make_env
from pomdp_cli import main as pomdp_main
from pomdp_datasets import hub, hub_pull, view
from pomdp_datasets.card import CARD_PICTURE, picture_section
from pomdp_datasets.env_state import StateLayout
from pomdp_datasets.schema import VIEW_SIZE
from pomdp_datasets.store import LocalStore

TASKS = {"memory-s11": "left_room", "doorkey-8x8": "default"}  # DoorKey: a key carried, a door opened


def lit(color: tuple[int, int, int]) -> tuple[int, int, int]:
    """``color`` as MiniGrid draws it on a cell the agent sees (its own cell always is)."""
    pixel = np.array([[color]], dtype=np.uint8)
    highlight_img(pixel)
    return tuple(int(v) for v in pixel[0, 0])


AGENT_RED = lit((255, 0, 0))
REPO = "pomdp/view-demo"


@pytest.fixture(scope="session")
def versions(tmp_path_factory) -> tuple[LocalStore, dict[str, str]]:
    """One small version per task in a store of the session: task -> its ref."""
    store = LocalStore(tmp_path_factory.mktemp("view-store"))
    refs = {}
    for task, start in TASKS.items():
        request = CollectRequest(env=task, start=start, episodes=4, seed=3)
        refs[task] = collect(request, store, progress=False, command=["test"]).ref
    return store, refs


def has_color(image: np.ndarray, color: tuple[int, int, int]) -> bool:
    return bool((image.reshape(-1, 3) == color).all(axis=1).any())


@pytest.mark.parametrize("task", list(TASKS), ids=list(TASKS))
def test_every_stored_step_draws_the_envs_own_pixels(versions, task):
    store, refs = versions
    manifest, folder = store.manifest(refs[task]), store.path(refs[task])
    env = make_env(manifest.env, manifest.start)
    base = env.unwrapped
    for index, seed in enumerate(manifest.episode_seeds):
        episode = view.read_episode(folder, index)
        obs, _ = env.reset(seed=seed)
        for t in range(len(episode)):
            state, grid = episode.env_state[t], episode.grid[t]
            assert np.array_equal(obs["image"], grid), (index, t)
            for tile in (TILE_PIXELS, view.CARD_TILE_SIZE):
                full = view.full_render(state, grid, tile)
                assert np.array_equal(full, base.get_frame(highlight=True, tile_size=tile)), (index, t, tile)
                assert np.array_equal(view.view_render(grid, tile), base.get_pov_render(tile)), (index, t)
            plain = view.full_render(state, grid, TILE_PIXELS, highlight=False)
            assert np.array_equal(plain, base.get_frame(highlight=False, tile_size=TILE_PIXELS))
            obs, *_ = env.step(int(episode.action[t]))
        assert episode.success


def test_view_writes_a_gif_of_every_step_by_default(versions, tmp_path, monkeypatch, capsys):
    store, refs = versions
    ref = refs["memory-s11"]
    monkeypatch.chdir(tmp_path)
    assert pomdp_main(["datasets", "view", ref, "--episode", "2", "--store", str(store.root)]) == 0
    written = capsys.readouterr().out.strip().splitlines()[-1]
    assert written == ref.replace("@", "-") + "-episode-2.gif"
    episode = view.read_episode(store.path(ref), 2)
    side = StateLayout.from_size(episode.env_state.shape[1]).side
    with Image.open(tmp_path / written) as gif:
        assert gif.format == "GIF" and gif.n_frames == len(episode)
        width, height = gif.size
        assert width == side * TILE_PIXELS + view.GAP + VIEW_SIZE * TILE_PIXELS
        assert side * TILE_PIXELS < height < side * TILE_PIXELS + TILE_PIXELS  # the caption's strip
        for t in (0, len(episode) - 1):
            gif.seek(t)
            frame = np.asarray(gif.convert("RGB"))
            assert has_color(frame[:, : side * TILE_PIXELS], AGENT_RED)  # the agent on the full grid
            assert has_color(frame[: VIEW_SIZE * TILE_PIXELS, -VIEW_SIZE * TILE_PIXELS :], AGENT_RED)
            assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 8
            assert np.array_equal(frame, view.episode_frames(episode, TILE_PIXELS, [t])[0])  # lossless
    caption = view.step_caption(episode, len(episode) - 1)
    assert caption.startswith(f"t={len(episode) - 1}: ") and caption.endswith(
        f"success in {len(episode)} steps"
    )


def test_view_writes_a_png_sheet_of_the_steps_or_one_step(versions, tmp_path):
    store, refs = versions
    ref, folder = refs["doorkey-8x8"], store.path(refs["doorkey-8x8"])
    episode = view.read_episode(folder, 0)
    args = ["datasets", "view", ref, "--store", str(store.root), "--tile-size", "8"]
    assert pomdp_main([*args, "--png", str(tmp_path / "one.png"), "--frame", "3"]) == 0
    assert pomdp_main([*args, "--png", str(tmp_path / "sheet.png")]) == 0
    one = view.episode_frames(episode, 8, [3])[0]
    with Image.open(tmp_path / "one.png") as image:
        assert image.format == "PNG"
        assert np.array_equal(np.asarray(image.convert("RGB")), one)
    columns = min(view.SHEET_COLUMNS, len(episode))
    rows = -(-len(episode) // columns)
    with Image.open(tmp_path / "sheet.png") as image:
        height, width = one.shape[:2]
        assert image.size == (columns * (width + view.GAP) - view.GAP, rows * (height + view.GAP) - view.GAP)
        sheet = np.asarray(image.convert("RGB"))
    assert np.array_equal(
        sheet[height + view.GAP :][:height, :width], view.episode_frames(episode, 8, [columns])[0]
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.png", "sheet.png"]  # no temporary file left


@pytest.mark.parametrize(
    "args, texts",
    [
        (["--episode", "4"], ["bad --episode 4", "has episodes 0..3"]),
        (["--episode=-1"], ["bad --episode -1", "0..3"]),
        (["--frame", "999"], ["bad --frame 999", "steps 0.."]),
        (["--tile-size", "2"], ["bad --tile-size 2", ">= 4"]),
        (["--gif", "/proc/no/such/folder/x.gif"], ["cannot write", "/proc/no/such/folder/x.gif"]),
    ],
    ids=["episode-past-end", "episode-negative", "frame-past-end", "tile-too-small", "unwritable"],
)
def test_bad_view_requests_are_one_line_naming_the_valid_range(versions, tmp_path, capsys, args, texts):
    store, refs = versions
    command = ["datasets", "view", refs["memory-s11"], "--store", str(store.root), *args]
    assert pomdp_main(command) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and all(text in err for text in texts), err


def test_an_unknown_ref_names_the_datasets_there(versions, capsys):
    store, _ = versions
    assert pomdp_main(["datasets", "view", "nothing@r1", "--store", str(store.root)]) == 2
    assert "'nothing'" in capsys.readouterr().err


def test_the_card_shows_episode_0_pushed_beside_it_and_nothing_hashed_changes(versions, hub_env, tmp_path):
    store, refs = versions
    ref = refs["memory-s11"]
    manifest = store.manifest(ref)
    assert hub.push(store, ref, REPO).status == "pushed"
    card = hub_env.server.read_file("dataset", REPO, manifest.version, "README.md").decode()
    assert f"]({CARD_PICTURE})" in card and f"pomdp datasets view hub:{REPO}@{manifest.version}" in card
    picture = hub_env.server.read_file("dataset", REPO, manifest.version, CARD_PICTURE)
    episode = view.read_episode(store.path(ref), 0)
    with Image.open(io.BytesIO(picture)) as gif:
        assert gif.format == "GIF" and gif.n_frames == min(len(episode), view.CARD_MAX_FRAMES)
        assert has_color(np.asarray(gif.convert("RGB")), AGENT_RED)
    assert CARD_PICTURE not in manifest.files and store.verify(ref) == []
    pulled = hub_pull.pull(LocalStore(tmp_path / "fresh"), f"hub:{REPO}@{manifest.version}")
    assert pulled.content_hash == manifest.content_hash
    assert LocalStore(tmp_path / "fresh").verify(pulled.ref) == []
    assert picture_section(REPO, "r1", None) == ""
