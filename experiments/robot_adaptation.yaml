# The paper's adaptation experiment (Table II) on the simulated robot: the model was pre-trained with two
# COOPERATIVE SFM pedestrians (they see the robot); here two virtual SFM pedestrians are UNCOOPERATIVE
# (they ignore the robot). No physical pedestrians (the simulated robot publishes empty detections).
sim_env: {n_humans: 2}          # the pre-training environment's spaces: 2 pedestrian rows
hybrid: {n_virtual: 2, human_policy: sfm, cooperative: false}
sim_robot: {n_humans: 0}
