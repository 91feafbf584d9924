"""`lnoc sweep`: grids of closed-loop runs on a Dask cluster, and the DC-motor robustness study.

motor.py        the perturbed reference motor: ranges, draws, the Python plant
motor_plant.py  the same motor as a C plant of the host closed loop, set at run time
engine.py       cells -> rows of measures on dask.distributed, a resumable CSV table
study.py        the DC-motor study: five controllers x the draws, summary and figure
"""

# the study's name and default size (here, so that `lnoc`'s parser needs no numpy)
STUDY = "dc_motor-study"
STUDY_DRAWS = 500
