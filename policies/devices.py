"""Torch devices as the commands accept them: checked when a config is built, not when weights move."""

from pomdp_datasets.errors import BadInputError

DEVICE_TYPES = ("cpu", "cuda", "mps")


def check_device(option: str, device: str | None) -> None:
    """``device`` (None: the policy's own) must name a device type torch knows and this machine has.

    Raises:
        BadInputError: ``unknown --device 'x'; valid choices: cpu, cuda, cuda:N, mps``, or the device is
            not present here.
    """
    if device is None:
        return
    import torch  # here, not at the top: a config is checked (and --help read) without torch

    try:
        kind = torch.device(device).type
    except (RuntimeError, TypeError):
        kind = None
    if kind not in DEVICE_TYPES:
        raise BadInputError(f"unknown {option} {device!r}; valid choices: cpu, cuda, cuda:N, mps")
    present = {"cpu": True, "cuda": torch.cuda.is_available(), "mps": torch.backends.mps.is_available()}
    if not present[kind]:
        raise BadInputError(f"{option} {device!r}: this machine has no {kind} device; use --device cpu")
