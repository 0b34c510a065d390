"""GridHome: a household grid simulator with ALFRED's task types. Imports nothing of ours.

Modules, leaves first:

- ``capabilities``: the one table of what each class can do (``CLASSES``), ``MAP_CLASSES``,
  ``ROOM_TYPES`` and ``PLACEMENT_PRIORS`` (derived from ALFRED train by ``thinkbot.alfred.priors``);
- ``world``: frozen ``Scene`` / ``ObjectState`` / ``State`` / ``Pose`` (x = column, y = row,
  origin top-left, N = decreasing y, 0.25 m cells);
- ``perception``: ``observe`` (90 degree cone, occlusion, small things up close, seeded noise);
- ``dynamics``: the pure ``step(state, LowAction) -> (state, ActionResult)``;
- ``mapping``: ``MapAccumulator``, the semantic map shared by the localizer and the agent;
- ``tasks``: ``TaskSpec`` and ALFRED's ``goal_conditions``;
- ``expert``: ``expert_plan`` (high_pddl, sub-goals with every Open/Close, low actions);
- ``instructions``: ALFRED-like goal and step texts that never say open or close;
- ``layouts`` / ``scenes``: procedural rooms by style, ASCII test scenes, ``build_state``;
- ``splits``: ``make_episode`` / ``episodes`` for the five splits and their hard subsets;
- ``metrics``: SR, GC, PLWSR, PLWGC as ALFRED's eval;
- ``env`` (gymnasium shell) and ``render`` (PNG, GIF).
"""
