"""Versioned LeRobot v3 episode datasets: schema, writer, local store, Hub, loaders."""
