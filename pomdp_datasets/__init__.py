"""Versioned LeRobot v3 episode datasets: schema, writer, local store, Hub, loaders."""

import logging

# lerobot logs a multi-line warning (with tracebacks) when torchcodec cannot find FFmpeg's shared
# libraries. This project stores no video, so that one logger is silenced below ERROR.
logging.getLogger("lerobot.utils.import_utils").setLevel(logging.ERROR)
