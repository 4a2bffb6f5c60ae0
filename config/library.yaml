# The behaviour library (roloma library ...): robust plans precomputed over robot-to-prop poses.
# Schema: roloma_planner/library/settings.py (LibrarySettings).
db: null                    # SQLite file; null = <data dir>/roloma/library.sqlite ($XDG_DATA_HOME, else ~/.local/share)
poses:                      # the robot's start offsets from its nominal stance in front of the prop
  x_m: [-0.10, 0.10]        # base x offset range [m] (the robot's forward axis at yaw 0)
  y_m: [-0.10, 0.10]        # base y offset range [m]
  yaw_deg: [-15.0, 15.0]    # base yaw offset range [deg]
objective: robust           # what the library stores: robust (NLP 3) or baseline (NLP 1)
exact_floor_rounds: 6       # robust builds: up to 6 re-solves with exact cuts, so that a stored plan's exact SUF is
                            # nowhere below its baseline's (planner._exact_floor). Offline, the guarantee is worth
                            # the time that keeps it off online (config/solver.yaml nlp3.exact_floor_rounds: 0)
rate_hz: null               # transcription rate [Hz]; null = the task's own
workers: 2                  # local worker processes (one plan each at a time)
serve:                      # online use: a request is served from an entry as close as this
  position_m: 0.005         # prop position in the robot's base frame, entry vs request [m]
  yaw_deg: 0.5              # prop yaw in the robot's base frame [deg]
  joints_rad: 0.02          # start joint angles, entry vs the robot's actual [rad], largest
  warm_start: false         # farther: warm-start the solve from the nearest entry (else solve cold). Off: measured
                            # no gain (roloma bench library: robust wheel at 25 Hz, warm 3.8-7.0 s vs cold 5.1-5.4 s)
