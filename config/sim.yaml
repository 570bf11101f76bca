# Parameters of the orthosis_sim node (defaults; orthosis_ntsm/nodes/simulator.py SIM_PARAMS is the
# source of truth, test/test_sim_node.py checks this file against it).
/**:
  ros__parameters:
    mode: lockstep          # lockstep (sim time, publishes /clock) | realtime (wall clock)
    scenario: dummy         # name in config/scenarios/ or a path to a scenario file
    time_origin: 1.0        # [s] lock-step sim time of the start (> 0)
    duration: 0.0           # [s] stop stepping after this much scenario time; 0 = unbounded
    autostart: false        # start at once instead of waiting for ~/start
    command_timeout: 0.05   # [s] realtime: zero current when no command for this long
    stall_timeout: 0.2      # [s] lockstep: republish joint_states and /clock after a stall
    recorder_lead: 0.0      # [s] lockstep: hold commands while the recorder lags more; 0 = off
    ideal_sensing: false    # true: joint_states carries the exact state (reference case)
    joint_name: knee
    diagnostics_rate_hz: 2.0  # [Hz] /diagnostics (steady clock), plus one at start and end
    tick_offset: 0.0        # [s] realtime: ticks (and stamps) at whole periods + this
    tick_spin: 0.0          # [s] realtime: wake this early and busy-wait to each tick
