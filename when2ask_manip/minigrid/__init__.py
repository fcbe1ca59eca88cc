"""The paper's MiniGrid suite (Table 1): five locked-door rooms seen through fog of war."""

from __future__ import annotations

from when2ask_manip.minigrid.names import ENV_IDS, ROOMS, TASK_NAMES, register_minigrid

__all__ = ["ENV_IDS", "ROOMS", "TASK_NAMES", "register_minigrid"]
