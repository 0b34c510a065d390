"""The ThinkBot agent: the episode loop over an embodiment protocol, its beliefs, mapper,
navigation, GridHome's adapter, ablations and evaluation.

The executor (``executor``) drives any body that implements ``embodiment.Embodiment``: it
reads observations and the results of its own actions, never the world's hidden state,
and keeps what it learns in ``beliefs``. ``gridhome`` is the simulator's implementation.
A robot stack runs ThinkBot's executor on its own robot by writing one class::

    from thinkbot.agent.ablations import get_ablation
    from thinkbot.agent.embodiment import (
        ActionResult, BodySpec, CellKind, Observation, SeenCell, SeenObject,
    )
    from thinkbot.agent.executor import Executor
    from thinkbot.agent.navigation import GridPose
    from thinkbot.client import ThinkBotClient

    class MyRobot:
        # The 0.25 m grid its SLAM map covers, its arm's reach and camera's close range.
        spec = BodySpec(map_width=64, map_height=64, reach_cells=6, close_range_cells=6,
                        room="Kitchen")

        def observe(self) -> Observation:
            x, y, heading = self.slam.grid_pose()  # snapped to cells and N/E/S/W
            cells = tuple(
                SeenCell(c.x, c.y, CellKind.FIXTURE, c.label, c.track_id) if c.track_id
                else SeenCell(c.x, c.y, CellKind.WALL if c.occupied else CellKind.FLOOR)
                for c in self.slam.cells_in_view()
            )
            objects = tuple(
                SeenObject(t.track_id, t.label, t.x, t.y, parent=t.support_id,
                           is_open=t.open_state)  # None where the detector cannot tell
                for t in self.detector.tracks_in_view()
            )
            held = self.gripper.held_track()
            return Observation(GridPose(x, y, heading), cells, objects,
                               held and held.track_id, held and held.label)

        def act(self, kind: str, object_id: str | None = None) -> ActionResult:
            status = self.skills[kind].run(object_id)  # e.g. a ROS action client per skill
            return ActionResult(status.succeeded, status.text)

        def view_from(self, pose: GridPose) -> dict[tuple[int, int], int]:
            return self.slam.raycast(pose, fov_deg=90, max_cells=14)  # cell -> squared dist

        def world_record(self) -> object:
            return None  # nothing to hand to observers

    with ThinkBotClient("http://planner:8000") as client:
        run = Executor(client, get_ablation("full")).execute(
            MyRobot(), "Put a chilled apple on the table.", steps)

Action names are ALFRED's (``MoveAhead``, ``RotateLeft``, ``RotateRight``, one cell and 90
degrees; ``PickupObject``, ``PutObject``, ``OpenObject``, ``CloseObject``,
``ToggleObjectOn``, ``ToggleObjectOff``, ``SliceObject`` on a seen object id); classes
are ALFRED's CamelCase. ``tests/test_agent_embodiment.py`` drives the executor through a
scripted robot written the same way.
"""
