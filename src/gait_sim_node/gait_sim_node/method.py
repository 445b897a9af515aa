"""The method's fixed numbers that every package shares (``../shared/METHOD.md``), one place
each. Plain Python, no imports: every package may use it, the stability monitor's verdict
functions and the launcher included.
"""

#: Control rate of the HOAP-2 controller: one gait sample, one trial-runner step, every 10 ms [Hz].
CONTROL_RATE_HZ = 100.0
#: K: gait cycles (double steps) per sequence. The human reference and the robot gait are
#: five-cycle sequences, a candidate executes five cycles, and Eq. 2 judges five (METHOD.md).
SEQUENCE_CYCLES = 5
#: Runs per stability evaluation: "every candidate is executed 5 times in simulation" (METHOD.md),
#: each with its own noise; the candidate is stable only if every run is.
RUNS_PER_EVALUATION = 5
