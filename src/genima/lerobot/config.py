"""Configs of ``genima export lerobot`` and ``genima import lerobot``."""

from __future__ import annotations

from dataclasses import dataclass

from genima.config import value


@dataclass
class ExportLerobotConfig:
    """``genima export lerobot``: an episode store as a LeRobotDataset v3 folder (lossless PNG frames)."""

    demos: str = value("outputs/demos/train", help="the episode store to export (`genima collect`, a recording)")
    out_dir: str = value("outputs/lerobot", help="the LeRobotDataset root to create (must not exist)")
    repo_id: str = value("", help="the dataset's Hub id, e.g. lab/genima-demos; empty: genima/<demos folder name>")
    robot_type: str = value("panda", help="info.json's robot_type")
    tasks: list[str] = value([], help="the tasks to export; empty: all of them")
    data_file_mb: float = value(100.0, gt=0, help="start a new data parquet file beyond this many MB (LeRobot's "
                                             "default)")


@dataclass
class ImportLerobotConfig:
    """``genima import lerobot``: a LeRobotDataset v3 folder into an episode store."""

    dataset: str = value("outputs/lerobot", help="the LeRobotDataset root (holds meta/info.json)")
    out_dir: str = value("outputs/demos/imported", help="the episode store to create (must not exist)")
    # Datasets that genima did not write are read as recordings (kind recorded_demos): each view's image key,
    # the state's layout and the gripper's reading.
    image_keys: list[str] = value([], help="the image feature of each view, in genima's view order (wrist, front, "
                                          "right_shoulder, left_shoulder); empty: observation.images.<view>")
    state_key: str = value("observation.state", help="joint positions (7) then the gripper in each state")
    gripper_index: int = value(7, ge=0, help="where the gripper's reading sits in the state")
    gripper_open_above: float = value(0.5, help="the gripper counts as open when its reading is above this")
    action_key: str = value("action", help="the commanded joint positions (7) + gripper (8 values); when the "
                                           "dataset's are another size, the next step's state stands in")
    task: str = value("", help="the task name of every imported episode; empty: each episode's task string, "
                               "lower-cased with underscores")
