"""The short scenario the CLI, live-streaming and viewer tests run: 4 m of
straight path at 2 m depth in a 0.03 m/s current, on the analytic engine,
at most 40 s (``SHORT``, TOML text; ``short`` writes it to a file)."""

from pathlib import Path

SHORT = """
seed = 2
[simulation]
engine = "analytic"
time_limit_s = 40
[initial]
position_m = [0, 0, 2]
[path]
kind = "waypoints"
depth_m = 2.0
waypoints = [[0, 0], [4, 0]]
[current]
kind = "uniform"
speed_mps = 0.03
direction_deg = 45
"""


def write_short(folder: Path) -> Path:
    """``SHORT`` as ``folder/short.toml``."""
    p = Path(folder) / "short.toml"
    p.write_text(SHORT)
    return p
