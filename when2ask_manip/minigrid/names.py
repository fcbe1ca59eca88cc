"""The MiniGrid rooms' names and gymnasium ids (no minigrid import: the CLI reads these)."""

from __future__ import annotations

ENV_IDS = {
    "simple-door-key": "When2Ask/MiniGrid-SimpleDoorKey-v0",
    "key-in-box": "When2Ask/MiniGrid-KeyInBox-v0",
    "random-box-key": "When2Ask/MiniGrid-RandomBoxKey-v0",
    "colored-door-key": "When2Ask/MiniGrid-ColoredDoorKey-v0",
    "moving-obstacle": "When2Ask/MiniGrid-MovingObstacle-v0",
}
ROOMS = tuple(ENV_IDS)  # the paper's Table 1 order
TASK_PREFIX = "minigrid-"
TASK_NAMES = tuple(TASK_PREFIX + r for r in ROOMS)  # evaluate --task names


def register_minigrid() -> None:
    """Registers the five rooms as gymnasium ids (idempotent; minigrid loads on make)."""
    import gymnasium

    for room, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="when2ask_manip.minigrid.rooms:LockedRoomEnv",
                               kwargs={"task": room})
