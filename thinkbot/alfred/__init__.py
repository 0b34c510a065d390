"""ALFRED: its data read once, its scenes imported into GridHome, the priors GridHome keeps.

- ``reader``: the project's one reader of ALFRED's files (``traj_data.json``, ``gen/layouts``,
  ``splits``), from a checkout, the lite data or its tarball: ``open_alfred``, ``Trajectory``,
  ``GridFrame`` (world floor <-> grid cells), ``gold_subgoals``;
- ``importer``: a trajectory as a GridHome scene, initial state and task (``import_trajectory``;
  ``build_scene`` in named phases), and ALFRED's expert replayed in it (``replay_expert``);
- ``priors``: GridHome's placement and task priors counted from ALFRED train, committed as
  ``sim/data/alfred_priors.json`` (``python -m thinkbot.alfred.priors``).

It may import ``thinkbot.sim`` (GridHome's world, dynamics, expert walker); the simulator core
imports nothing of it, so GridHome runs without ALFRED, from its committed priors.
"""
