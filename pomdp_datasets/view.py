"""Pictures of stored episodes, drawn from the data alone: no env is made.

A frame is MiniGrid's own rendering rebuilt from a stored step: the whole grid decoded from
``observation.environment_state`` with the agent at its stored pose and the cells it sees highlighted
(``env.get_frame()``), beside the agent's 7x7 view decoded from ``observation.grid``, agent at the bottom
centre (``env.get_pov_render()``); pixel for pixel what the env drew at that step. A caption under it
names the step (its ``frame_index``) and the action taken from it.
"""

import contextlib
import io
import json
import os
import uuid
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from minigrid.core.actions import Actions
from minigrid.core.constants import DIR_TO_VEC, OBJECT_TO_IDX, TILE_PIXELS
from minigrid.core.grid import Grid
from PIL import Image, ImageDraw, ImageFont

from pomdp_datasets import schema
from pomdp_datasets.env_state import StateLayout
from pomdp_datasets.errors import BadInputError, PomdpError
from pomdp_datasets.manifest import IntegrityError
from pomdp_datasets.v3_writer import DATA_PATH, INFO_PATH, column_to_numpy

ACTION_NAMES = tuple(action.name for action in Actions)  # left, right, forward, pickup, drop, toggle, done
FORMATS = ("gif", "png")
FRAME_MS = 100
LAST_FRAME_MS = 1000  # hold each episode's end
GAP = 8
BACKGROUND = 40
CAPTION_COLOR = (230, 230, 230)
SHEET_COLUMNS = 8
SHEET_BACKGROUND = 200  # lighter than a frame's own background, so the frames stand apart
MAX_SHEET_FRAMES = 120  # a PNG sheet of a longer episode would be tens of megapixels
CARD_TILE_SIZE = 16
CARD_MAX_FRAMES = 60  # keeps the card's GIF small (a DP expert's episodes are shorter)
_UNSEEN = OBJECT_TO_IDX["unseen"]


@dataclass(frozen=True)
class StoredEpisode:
    """One episode's stored steps, as the renderer needs them.

    Attributes:
        index: Its episode index in the version.
        env_state: (T, S) uint8 full states.
        grid: (T, 7, 7, 3) uint8 egocentric views.
        action: (T,) int64 actions taken from each state.
        success: Whether the episode ended in success.
        layout: What the full states' entries are (None: recovered from their length, as for a
            dataset that records no layout).
    """

    index: int
    env_state: np.ndarray
    grid: np.ndarray
    action: np.ndarray
    success: bool
    layout: StateLayout | None = None

    def __len__(self) -> int:
        return len(self.action)


def read_episode(folder: Path | str, episode: int, ref: str | None = None) -> StoredEpisode:
    """Read one episode of a dataset folder (only the data file that holds it).

    Args:
        folder: The dataset folder (LeRobot ``root``).
        episode: Its episode index.
        ref: The version's name for messages (the folder when None).

    Raises:
        BadInputError: If ``episode`` is not an episode index of the version (the valid range is named).
        PomdpError: If the version stores no full state, or the episode's rows are not where its
            metadata says.
    """
    folder = Path(folder)
    ref = ref or str(folder)
    with _damaged_files(ref, folder / INFO_PATH):
        info = json.loads((folder / INFO_PATH).read_text())
        total = int(info["total_episodes"])
    if isinstance(episode, bool) or not isinstance(episode, int) or not 0 <= episode < total:
        raise BadInputError(f"bad --episode {episode!r}; {ref} has episodes 0..{total - 1}")
    features = info["features"]
    if schema.ENV_STATE not in features:
        raise PomdpError(f"{ref} stores no {schema.ENV_STATE}: its episodes cannot be drawn")
    with _damaged_files(ref, folder / INFO_PATH):
        layout = StateLayout.from_feature(features[schema.ENV_STATE])
    location = _episode_location(folder, episode, ref)
    columns = (schema.ENV_STATE, schema.GRID, schema.ACTION, schema.SUCCESS)
    data = folder / DATA_PATH.format(chunk_index=location[0], file_index=location[1])
    with _damaged_files(ref, data):
        table = pq.read_table(data, columns=list(columns), filters=[("episode_index", "==", episode)])
        arrays = {key: column_to_numpy(table.column(key), features[key]["shape"]) for key in columns}
    if not len(arrays[schema.ACTION]):
        raise PomdpError(f"{ref}: episode {episode} has no rows in its data file")
    return StoredEpisode(
        index=episode,
        env_state=arrays[schema.ENV_STATE].astype(np.uint8),
        grid=arrays[schema.GRID].astype(np.uint8),
        action=arrays[schema.ACTION].astype(np.int64),
        success=bool(arrays[schema.SUCCESS][-1]),
        layout=layout,
    )


@contextlib.contextmanager
def _damaged_files(ref: str, path: Path):
    """A file of the version that cannot be read or decoded (truncated, edited) -> one line naming it."""
    try:
        yield
    except (OSError, ValueError, KeyError, TypeError, pa.ArrowException) as err:
        reason = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
        raise IntegrityError(
            f"{ref} is damaged: cannot read {path} ({reason}); `pomdp datasets verify` lists what differs"
        ) from err


def _episode_location(folder: Path, episode: int, ref: str) -> tuple[int, int]:
    """The (chunk, file) of the data file that holds ``episode``, from ``meta/episodes``."""
    keys = ["data/chunk_index", "data/file_index"]
    for path in sorted((folder / "meta" / "episodes").rglob("*.parquet")):
        with _damaged_files(ref, path):
            rows = pq.read_table(path, columns=keys, filters=[("episode_index", "==", episode)])
        if rows.num_rows:
            return tuple(int(rows.column(key)[0].as_py()) for key in keys)
    raise PomdpError(f"{folder}: episode {episode} is not in meta/episodes")


def full_render(
    state: np.ndarray,
    view: np.ndarray,
    tile_size: int = TILE_PIXELS,
    highlight: bool = True,
    layout: StateLayout | None = None,
) -> np.ndarray:
    """The whole grid of one stored step, as MiniGrid's ``env.get_frame(highlight, tile_size)``.

    Args:
        state: (S,) uint8 full state (``observation.environment_state``).
        view: (7, 7, 3) uint8 view of the same step: which of its cells are seen gives the highlight.
        tile_size: Pixels per cell.
        highlight: Lighten the cells the agent sees, as MiniGrid does.
        layout: The dataset's recorded layout (None: a square grid recovered from the state's length).

    Returns:
        (H * tile_size, W * tile_size, 3) uint8 RGB.

    Raises:
        PomdpError: A state whose layout is unknown, or not of ``layout``'s length.
    """
    layout = StateLayout.from_size(len(state)) if layout is None else layout
    if not layout.known or layout.size != len(state):
        raise PomdpError(f"a full state of {len(state)} entries has no known grid: it cannot be drawn")
    grid, _ = Grid.decode(layout.grid(state))
    x, y, direction = (int(v) for v in state[layout.grid_entries : layout.grid_entries + 3])
    mask = _seen_cells(view, (x, y), direction, (layout.width, layout.height)) if highlight else None
    return grid.render(tile_size, (x, y), direction, highlight_mask=mask)


def _seen_cells(view: np.ndarray, pos: tuple[int, int], direction: int, shape: tuple[int, int]) -> np.ndarray:
    """(width, height) bool: the full-grid cells of the view's seen (not ``unseen``) cells."""
    size = len(view)
    forward = DIR_TO_VEC[direction]
    right = np.array((-forward[1], forward[0]))
    top_left = np.array(pos) + forward * (size - 1) - right * (size // 2)
    mask = np.zeros(shape, dtype=bool)
    for i, j in zip(*np.nonzero(view[:, :, 0] != _UNSEEN), strict=True):
        cx, cy = top_left - forward * j + right * i
        if 0 <= cx < shape[0] and 0 <= cy < shape[1]:
            mask[cx, cy] = True
    return mask


def view_render(view: np.ndarray, tile_size: int = TILE_PIXELS) -> np.ndarray:
    """The agent's view of one stored step, as MiniGrid's ``env.get_pov_render(tile_size)``.

    Args:
        view: (7, 7, 3) uint8 ``observation.grid``; ``unseen`` cells are drawn dark, the others lit.
        tile_size: Pixels per cell.
    """
    grid, seen = Grid.decode(view)
    size = len(view)
    return grid.render(tile_size, (size // 2, size - 1), 3, highlight_mask=seen)


def side_by_side(full: np.ndarray, view: np.ndarray) -> np.ndarray:
    """One RGB frame: ``full`` (H1, W1, 3) and ``view`` (H2, W2, 3), top-aligned, on a dark background."""
    height = max(full.shape[0], view.shape[0])
    frame = np.full((height, full.shape[1] + GAP + view.shape[1], 3), BACKGROUND, np.uint8)
    frame[: full.shape[0], : full.shape[1]] = full
    frame[: view.shape[0], full.shape[1] + GAP :] = view
    return frame


def step_frame(
    state: np.ndarray, view: np.ndarray, tile_size: int = TILE_PIXELS, layout: StateLayout | None = None
) -> np.ndarray:
    """A stored step drawn as :func:`side_by_side` of its full grid and its view (no caption); ``layout``
    as :func:`full_render` takes it."""
    full = full_render(state, view, tile_size, layout=layout)
    return side_by_side(full, view_render(view, tile_size))


def captioned(frame: np.ndarray, text: str, tile_size: int = TILE_PIXELS) -> np.ndarray:
    """``frame`` with a line of ``text`` on a strip under it."""
    font = ImageFont.load_default(size=max(10, round(tile_size * 0.45)))
    line_height = font.getbbox("Ag")[3]
    pad = max(2, line_height // 3)
    image = Image.new("RGB", (frame.shape[1], frame.shape[0] + line_height + 2 * pad), (BACKGROUND,) * 3)
    image.paste(Image.fromarray(frame))
    ImageDraw.Draw(image).text((pad, frame.shape[0] + pad), text, fill=CAPTION_COLOR, font=font)
    return np.asarray(image)


def step_caption(episode: StoredEpisode, t: int) -> str:
    """``t=T: action`` (``t`` the step's ``frame_index``); the last step's also says how the episode ended."""
    action = int(episode.action[t])
    name = ACTION_NAMES[action] if 0 <= action < len(ACTION_NAMES) else str(action)
    text = f"t={t}: {name}"
    if t == len(episode) - 1:
        text += f"  -> {'success' if episode.success else 'no success'} in {len(episode)} steps"
    return text


def episode_frames(
    episode: StoredEpisode, tile_size: int = TILE_PIXELS, steps: Sequence[int] | None = None
) -> list[np.ndarray]:
    """The captioned frames of ``episode``'s ``steps`` (0-based; every step when None)."""
    steps = range(len(episode)) if steps is None else steps
    return [
        captioned(
            step_frame(episode.env_state[t], episode.grid[t], tile_size, episode.layout),
            step_caption(episode, t),
            tile_size,
        )
        for t in steps
    ]


def gif_bytes(frames: Sequence[np.ndarray], durations: Sequence[int] | None = None) -> bytes:
    """An animated GIF of ``frames`` that loops, each shown for its ``durations`` (ms); None: ``FRAME_MS``
    each, the last ``LAST_FRAME_MS``."""
    images = _paletted(frames)
    if durations is None:
        durations = [FRAME_MS] * (len(images) - 1) + [LAST_FRAME_MS]
    out = io.BytesIO()
    images[0].save(out, format="GIF", save_all=True, append_images=images[1:], duration=durations, loop=0)
    return out.getvalue()


def _paletted(frames: Sequence[np.ndarray]) -> list[Image.Image]:
    """The frames as palette images sharing one palette: every pixel exact when they hold at most 256
    colours together (MiniGrid's, their blended edges and the caption's grays come to about 200), else the
    256 of a median cut. PIL's own per-frame conversion would shift even the agent's red."""
    packed = [
        (f[..., 0].astype(np.uint32) << 16) | (f[..., 1].astype(np.uint32) << 8) | f[..., 2] for f in frames
    ]
    present = np.zeros(1 << 24, dtype=bool)  # a table over every RGB value: faster than np.unique here
    for p in packed:
        present[p] = True
    colors = np.flatnonzero(present)
    if len(colors) > 256:
        pixels = Image.fromarray(np.concatenate([f.reshape(-1, 1, 3) for f in frames]))
        palette = pixels.quantize(256, dither=Image.Dither.NONE)
        return [Image.fromarray(f).quantize(palette=palette, dither=Image.Dither.NONE) for f in frames]
    code = np.zeros(1 << 24, dtype=np.uint8)
    code[colors] = np.arange(len(colors))
    rgb = np.stack([colors >> 16, (colors >> 8) & 255, colors & 255], axis=1).astype(np.uint8)
    images = []
    for p in packed:
        image = Image.fromarray(code[p], mode="P")
        image.putpalette(rgb.reshape(-1).tolist())
        images.append(image)
    return images


def sheet(frames: Sequence[np.ndarray], columns: int = SHEET_COLUMNS) -> np.ndarray:
    """The frames in reading order on one image, ``columns`` to a row."""
    columns = min(columns, len(frames))
    rows = -(-len(frames) // columns)
    height, width = frames[0].shape[:2]
    shape = ((height + GAP) * rows - GAP, (width + GAP) * columns - GAP, 3)
    out = np.full(shape, SHEET_BACKGROUND, np.uint8)
    for i, frame in enumerate(frames):
        top, left = (i // columns) * (height + GAP), (i % columns) * (width + GAP)
        out[top : top + height, left : left + width] = frame
    return out


def write_picture(
    episode: StoredEpisode,
    path: Path | str,
    fmt: str = "gif",
    frame: int | None = None,
    tile_size: int = TILE_PIXELS,
) -> Path:
    """Draw ``episode`` to ``path``: a GIF of every step, or a PNG of one step or of them all.

    The file appears whole or not at all (written beside it, then renamed).

    Args:
        episode: The episode.
        path: The file to write.
        fmt: ``gif`` or ``png``.
        frame: Only this step (0-based), for either format; None = every step (a PNG then lays them
            out as a sheet, ``SHEET_COLUMNS`` to a row).
        tile_size: Pixels per grid cell.

    Raises:
        BadInputError: For an unknown format, a step outside the episode, a tile size under 4, or a PNG
            sheet of an episode longer than ``MAX_SHEET_FRAMES``.
    """
    if fmt not in FORMATS:
        raise BadInputError(f"unknown picture format {fmt!r}; valid choices: {', '.join(FORMATS)}")
    if isinstance(tile_size, bool) or not isinstance(tile_size, int) or tile_size < 4:
        raise BadInputError(f"bad --tile-size {tile_size!r}; it must be a whole number >= 4")
    if frame is not None and not 0 <= frame < len(episode):
        raise BadInputError(f"bad --frame {frame!r}; episode {episode.index} has steps 0..{len(episode) - 1}")
    if fmt == "png" and frame is None and len(episode) > MAX_SHEET_FRAMES:
        raise BadInputError(
            f"episode {episode.index} has {len(episode)} frames, more than a PNG sheet holds "
            f"({MAX_SHEET_FRAMES}); pick one with --frame T, or write a GIF"
        )
    if not Path(path).parent.is_dir():
        raise BadInputError(f"cannot write {str(path)!r}: no folder {str(Path(path).parent)!r}")
    frames = episode_frames(episode, tile_size, None if frame is None else [frame])
    data = gif_bytes(frames) if fmt == "gif" else _png_bytes(sheet(frames))
    return write_atomic(Path(path), data)


def _png_bytes(image: np.ndarray) -> bytes:
    out = io.BytesIO()
    Image.fromarray(image).save(out, format="PNG", optimize=True)
    return out.getvalue()


def write_atomic(path: Path, data: bytes) -> Path:
    """Write ``data`` to a temporary file beside ``path`` and rename it into place.

    Raises:
        BadInputError: If ``path`` cannot be written (its folder is missing, not writable, ...).
    """
    path = Path(path)
    temp = path.with_name(f".{path.name}.{uuid.uuid4().hex}.tmp")
    try:
        with open(temp, "xb") as out:  # "x" honours the umask, unlike mkstemp's 0600
            out.write(data)
        os.replace(temp, path)
    except OSError as err:
        with contextlib.suppress(OSError):
            os.unlink(temp)
        raise BadInputError(f"cannot write {str(path)!r}: {err.strerror or err}") from err
    return path


def card_picture(folder: Path | str) -> bytes:
    """The dataset card's picture: a small GIF of episode 0 (its first ``CARD_MAX_FRAMES`` steps)."""
    episode = read_episode(folder, 0)
    return gif_bytes(episode_frames(episode, CARD_TILE_SIZE, range(min(len(episode), CARD_MAX_FRAMES))))
