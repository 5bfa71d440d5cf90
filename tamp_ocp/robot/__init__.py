"""Robot layer: Pinocchio models with coal collision geometry, free kinematics/distance functions, and
symbolic CasADi kinematics generated from any ``pin.Model``. Imports nothing from ``task``."""

from tamp_ocp.robot.casadi_kinematics import SymbolicKinematics
from tamp_ocp.robot.distance import Obstacle, Scene, Witness, broad_phase, distance_gradient, geometry_placements, pair_distance, robot_scene_distances
from tamp_ocp.robot.kinematics import forward_kinematics, frame_jacobian, frame_placement, frame_position, inverse_kinematics, point_jacobian
from tamp_ocp.robot.model import RobotData, RobotModel
from tamp_ocp.robot.planar import PlanarGripperParams, build_planar_gripper_robot
from tamp_ocp.robot.sawyer import build_sawyer_robot

__all__ = [
    "RobotModel", "RobotData", "SymbolicKinematics", "Obstacle", "Scene", "Witness",
    "forward_kinematics", "frame_placement", "frame_position", "frame_jacobian", "point_jacobian", "inverse_kinematics",
    "robot_scene_distances", "broad_phase", "geometry_placements", "distance_gradient", "pair_distance",
    "PlanarGripperParams", "build_planar_gripper_robot", "build_sawyer_robot",
]
