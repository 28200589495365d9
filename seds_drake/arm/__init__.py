"""The elastic-joint arm's model: chain dynamics and kinematics read from a MultibodyPlant,

springs, the elastic drive.
"""
