"""Load a ``save_pretrained`` folder of any registered policy type (the four encoders included)."""

import contextlib
import io
from pathlib import Path

from lerobot.configs import PreTrainedConfig
from lerobot.policies.factory import get_policy_class

from policies import register_policies
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.refs import HUB_PREFIX


def load_policy(path: str | Path, device: str | None = None):
    """Load a ``save_pretrained`` policy folder of any registered type (``policies`` included).

    Raises:
        BadInputError: A Hub reference (not supported yet), a missing folder, or one that holds no
            loadable policy.
    """
    text = str(path)
    if text.startswith(HUB_PREFIX):
        raise BadInputError(f"hub policy references ({text!r}) are not supported yet; give a local folder")
    folder = Path(path)
    if not folder.is_dir():
        raise BadInputError(f"no policy folder {text!r}")
    if not (folder / "config.json").is_file():
        raise BadInputError(f"{text!r} holds no config.json: not a save_pretrained policy folder")
    register_policies()
    try:
        config = PreTrainedConfig.from_pretrained(folder)
        if device is not None:
            config.device = device
        # from_pretrained prints "Loading weights from local directory" on stdout.
        with contextlib.redirect_stdout(io.StringIO()):
            return get_policy_class(config.type).from_pretrained(folder, config=config)
    except (OSError, ValueError, KeyError, TypeError) as err:
        raise BadInputError(f"cannot load the policy in {text!r}: {err}") from err
