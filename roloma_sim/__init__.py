"""roloma_sim: MuJoCo simulation of the roloma robot (ANYmal B + Kinova arm), built from the Pinocchio model.

Modules: `model` (MjSpec of the robot from `roloma_planner.model.robot`), `scene` (robot + floor + props),
`convert` (Pinocchio <-> MuJoCo states), `meshes` (cached .dae -> .obj conversion), `render` (headless
PNG / MP4). Conventions for q, v, frames and units are those of `roloma_planner.model.robot`.
"""
