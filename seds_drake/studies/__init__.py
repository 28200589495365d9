"""Studies over models: reproduction metrics, closed-loop metrics, rollouts' evaluation, sweeps,

the jerk study, the resumable parallel runner.
"""
