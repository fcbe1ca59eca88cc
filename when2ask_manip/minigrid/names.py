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
# the scripted options' versions (mediator/tasks/minigrid/options.py: GridSkill)
OPTIONS_VERSIONS = (1, 2)


def task_name(room: str, options_version: int = 1) -> str:
    """A room's evaluate --task name: "minigrid-<room>" with the options Table 1 was measured
    with (version 1), "minigrid-<room>-v2" with version 2's."""
    return TASK_PREFIX + room + ("" if options_version == 1 else f"-v{options_version}")


def parse_task_name(name: str) -> tuple[str, int]:
    """(room, options version) of a task_name; raises naming the allowed names."""
    for room in ROOMS:
        for version in OPTIONS_VERSIONS:
            if name == task_name(room, version):
                return room, version
    raise ValueError(f"task {name!r} is not a MiniGrid task; use one of {list(TASK_NAMES)}")


TASK_NAMES = tuple(task_name(r, v) for v in OPTIONS_VERSIONS for r in ROOMS)  # evaluate --task


def register_minigrid() -> None:
    """Registers the five rooms as gymnasium ids (idempotent; minigrid loads on make)."""
    import gymnasium

    for room, env_id in ENV_IDS.items():
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point="when2ask_manip.minigrid.rooms:LockedRoomEnv",
                               kwargs={"task": room})
