"""A whole plan: the pipeline, gripper profiles, grasp configuration, the scene, ranking, the plan's JSON."""
