"""The shipped skill checkpoints load offline and beat a uniform random policy on test episodes."""

from __future__ import annotations

import pytest

from when2ask_manip.options import Option
from when2ask_manip.skills.actor import make_actor, shipped_skill_checkpoint
from when2ask_manip.skills.checkpoint import load_skill
from when2ask_manip.skills.evaluate import evaluate_skill

EPISODES = {"navigate": 6, "pick": 6, "place": 20}


@pytest.mark.parametrize("skill", ["navigate", "pick", "place"])
def test_shipped_checkpoint_loads(skill):
    path = shipped_skill_checkpoint(skill)
    assert path.stat().st_size < 8e6  # small enough to ship
    learned = load_skill(path)
    assert learned.skill == skill


def test_actor_has_a_learned_skill_per_option():
    actor = make_actor("learned")
    assert set(actor) == set(Option)
    assert actor[Option.NAVIGATE_SINK].option is Option.NAVIGATE_SINK


# The shipped skills must beat uniform random actions: Navigate (90.0 % on 200 test episodes
# with its stop gate; random 0 %: six episodes show no success with probability under 0.1 %),
# Pick (98.0 % with its grip gate, 84.0 % without; random 0 %) and Place (99 % vs 53 % on 30:
# the rest pose already hangs the apple over the basin, hence 20 episodes here). Episodes and
# actions are seeded: the outcome repeats run to run on a machine.


@pytest.mark.slow
@pytest.mark.parametrize("skill", ["navigate", "pick", "place"])
def test_shipped_skill_beats_random(skill):
    n = EPISODES[skill]
    learned = evaluate_skill(skill, shipped_skill_checkpoint(skill), n, seed=500)
    random = evaluate_skill(skill, "random", n, seed=500)
    assert learned["success_rate"] > random["success_rate"], (learned, random)
