# orthosis_sim parameters (orthosis_ntsm)
# Generated from the tables: python -m orthosis_ntsm.cli.param_files config
# (test/test_ros_params.py checks that this file matches them).
/**:
  ros__parameters:
    # lockstep: one control period per command, publishes /clock; realtime: integrate on the wall clock, hold the last command; one of lockstep, realtime; read at start only
    mode: 'lockstep'
    # scenario name in config/scenarios/ or a path to a scenario YAML file; any; read at start only
    scenario: 'dummy'
    # lockstep: sim time of the start (> 0: a sim-time timer waits for time to move); realtime: not used, the start is the wall time of ~/start [s]; (0, 1e+06] s; read at start only
    time_origin: 1.0
    # stop stepping after this much scenario time; 0 = unbounded [s]; [0, 1e+07] s
    duration: 0.0
    # start at once instead of waiting for ~/start; true or false
    autostart: false
    # realtime: apply zero current when no command arrived for this long (wall clock); lockstep: unused, each step applies the command that triggered it [s]; (0, 10] s
    command_timeout: 0.05
    # lockstep: republish the last joint_states and /clock after this long without a command (wall clock) [s]; (0, 60] s
    stall_timeout: 0.2
    # lockstep: hold a command while the recorder (recorder_progress) is more than this much sim time behind, so a recorder short of CPU loses nothing; 0 = never wait [s]; [0, 60] s
    recorder_lead: 0.0
    # publish the plant's exact angle and velocity instead of the scenario's encoder and drive velocity (the reference case); true or false; read at start only
    ideal_sensing: false
    # lockstep: publish /clock; false for the simulators of the other legs when one simulator owns /clock for several legs; true or false; read at start only
    publish_clock: true
    # lockstep: joint_states topics of the other legs' simulators, comma-separated; /clock then moves only once every leg has reached the same state time; '' = this leg alone; any; read at start only
    clock_peers: ''
    # joint name written into joint_states; any; read at start only
    joint_name: 'knee'
    # rate of /diagnostics (steady clock); one also goes out at start and at the end [Hz]; [0.1, 100] Hz
    diagnostics_rate_hz: 2.0
    # wall clock only: the ticks fall at whole multiples of the period plus this (their phase against other nodes); < the period [s]; [0, 1] s; read at start only
    tick_offset: 0.0
    # wall clock only: the tick wakes this early, takes its inputs and waits for its time (a sleep; on an rclpy timer a sleep and a 50 us busy-wait), so its time does not move with the input it handled; < the period [s]; [0, 0.01] s; read at start only
    tick_spin: 0.0
    # message on current_command: float64 (std_msgs/Float64) or float64_multi_array (std_msgs/Float64MultiArray, one entry, for a ros2_control forward_command_controller); one of float64, float64_multi_array; read at start only
    command_message: 'float64'
    # unit of the command: current [A] or effort [N m at the joint] = torque_per_current x current; one of current, effort; read at start only
    command_interface: 'current'
    # command_interface effort: joint torque per ampere (motor torque constant x gear ratio x efficiency); 0 = unset, refused with effort [N m/A]; [0, 10000] N m/A; read at start only
    torque_per_current: 0.0
