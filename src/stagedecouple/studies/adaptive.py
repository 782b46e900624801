"""Old home of the adaptive hybrid, kept only for the names ``tests/test_cog_estimator.py`` imports.

The adaptive hybrid now lives in :mod:`stagedecouple.studies.adaptation` (the
update law), :mod:`stagedecouple.studies.adaptive_scenario` (the repeated
moves), :mod:`stagedecouple.studies.adaptive_uncertainty` (the goals' table)
and :mod:`stagedecouple.studies.batched_moves` (many sampled loops at once).
Import from there; this module goes once that test does.
"""

from stagedecouple.studies.adaptive_scenario import ScenarioSettings, move_inputs
from stagedecouple.studies.batched_moves import controller_blocks as _controllers  # noqa: F401 (re-export)
from stagedecouple.studies.batched_moves import measured_signals as _measured  # noqa: F401 (re-export)
from stagedecouple.studies.batched_moves import run_move as _run_move  # noqa: F401 (re-export)
from stagedecouple.studies.batched_moves import sampled_plants as _plants  # noqa: F401 (re-export)

__all__ = ["ScenarioSettings", "move_inputs"]
