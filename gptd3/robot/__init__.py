"""The robots and their task: differential-drive kinematics, the MuJoCo physics plant, the stage-01 data
protocol and the leader's paths.
"""
