# ntsm_controller parameters (orthosis_ntsm)
# Generated from the tables: python -m orthosis_ntsm.cli.param_files config
# (test/test_ros_params.py checks that this file matches them).
/**:
  ros__parameters:
    # control law; one of ntsm, pid, pi, pd, p
    law: 'ntsm'
    # control rate (paper: 1 kHz sampling) [Hz]; [1, 10000] Hz
    rate_hz: 1000.0
    # joint selected by name from joint_states; any
    joint_name: 'knee'
    # output current limit applied after the law [A]; (0, 100] A; read at start only
    current_limit: 8.0
    # first-order low-pass on the measured angle; 0 turns it off [Hz]; [0, 5000] Hz
    filter_cutoff_hz: 100.0
    # estimate velocity from the encoder angle (velocity_estimator); false: use joint_states' velocity (the drive's); true or false
    estimate_velocity: true
    # kalman: model-based with the Kalman gain of the sensor_* encoder, and the law reads its angle estimate; observer: the same model, poles at observer_bandwidth_hz; levant: robust exact differentiator; difference: backward difference + low-pass (paper); one of kalman, observer, levant, difference
    velocity_estimator: 'kalman'
    # difference: low-pass on the differenced angle [Hz]; (0, 5000] Hz
    velocity_cutoff_hz: 20.0
    # levant: bound L on the third derivative of theta [rad/s^3]; (0, 1e+06] rad/s^3
    levant_lipschitz: 5000.0
    # observer: triple pole of the error dynamics [Hz]; (0, 200] Hz
    observer_bandwidth_hz: 5.0
    # observer: input gain b = cm/J of its model theta'' = b i + d; default: the default orthosis alone (5.525 N m/A / 1.735 kg m^2), orthosis_identify writes a rig's; 0 drops the current from the model [rad/(s^2 A)]; [0, 1000] rad/(s^2 A)
    observer_input_gain: 3.18
    # kalman: intensity of the white jerk that drives the disturbance state; larger follows faster, smooths less [rad^2/s^5]; (0, 1e+09] rad^2/s^5
    kalman_disturbance_psd: 0.003
    # the encoder the controller is told about: counts per encoder turn; 0 = not quantised (sets the kalman estimator's measurement noise); [0, 1.07374e+09]
    sensor_counts: 32768
    # joint: the encoder is on the knee axis; motor: on the motor, seen at the knee through sensor_gear; one of joint, motor
    sensor_placement: 'joint'
    # gear ratio between motor and knee, for a motor-side encoder; (0, 10000]
    sensor_gear: 130.0
    # standard deviation of the angle noise of the encoder the controller is told about [rad]; [0, 1] rad
    sensor_noise: 0.0001
    # ntsm: the boundary layer is at least this times the stated sensor's angle error (sqrt(sensor_noise^2 + count^2/12)), whatever delta; 0 turns it off; [0, 100000]
    sensor_boundary_layer: 437.0
    # surface gain alpha_s > 0, eq. (15) [s^gamma_s rad^(1-gamma_s)]; (0, 1000] s^gamma_s rad^(1-gamma_s)
    alpha_s: 3.0
    # surface exponent, 1 < gamma_s < 2, eq. (15); (1, 2)
    gamma_s: 1.5
    # reaching gain on s, alpha_r > 0, eq. (25) [1/s^2]; (0, 1000] 1/s^2
    alpha_r: 5.0
    # gain on |s|^gamma_r, beta_r > 0, eq. (25) [rad^(1-gamma_r)/s^2]; (0, 1000] rad^(1-gamma_r)/s^2
    beta_r: 1.0
    # reaching exponent, 0 < gamma_r < 1, eq. (25); (0, 1)
    gamma_r: 0.5
    # constant term of the bound P on |f|, eq. (6) [rad/s^2]; (0, 1000] rad/s^2
    a0: 2.0
    # |cos(theta)| term of the bound P on |f|, eq. (6) [rad/s^2]; (0, 1000] rad/s^2
    a1: 1.5
    # |theta_dot| term of the bound P on |f|, eq. (6) [1/s]; (0, 1000] 1/s
    a2: 0.5
    # reaching margin kappa > 0, eqs. (25), (35) [rad/s^2]; (0, 1000] rad/s^2
    kappa: 0.1
    # input gain, 1/lambda <= phi = cm/J, eq. (6) [A s^2/rad]; (0, 1000] A s^2/rad
    lambda: 2.0
    # boundary-layer thickness of sat_delta(s), eq. (46) [rad]; (0, 1000] rad
    delta: 0.05
    # proportional gain Kp, eq. (50) [A/rad]; [0, 10000] A/rad
    kp: 10.0
    # integral gain Ki, eq. (50) [A/(rad s)]; [0, 10000] A/(rad s)
    ki: 5.0
    # derivative gain Kd, eq. (50) [A s/rad]; [0, 10000] A s/rad
    kd: 30.0
    # FAULT when no valid joint state arrived for this long (10 periods at 1 kHz) [s]; (0, 1] s; read at start only
    state_timeout: 0.01
    # excursion beyond the range of motion after which a joint state is rejected [rad]; [0, 0.5] rad; read at start only
    position_margin: 0.05
    # a joint state further than this plus max_velocity x (stamp step) from the last accepted one is rejected as a position jump [rad]; (0, 1] rad; read at start only
    max_position_step: 0.05
    # distance from 0 and 2pi/3 at which the soft-limit guard stops outward current [rad]; [0, 1.0472) rad; read at start only
    soft_limit_margin: 0.1
    # soft limits: allowed outward velocity per rad of distance to the soft limit [1/s]; (0, 10000] 1/s; read at start only
    k_position: 10.0
    # soft limits: current per rad/s of velocity beyond the allowed band [A s/rad]; (0, 10000] A s/rad; read at start only
    k_velocity: 5.0
    # joint velocity limit; faster outward motion is braked [rad/s]; (0, 50] rad/s; read at start only
    max_velocity: 4.0
    # a faster reference (declared or by finite difference) is refused [rad/s]; (0, 50] rad/s; read at start only
    max_reference_velocity: 2.0
    # a reference closer than this to 0 or 2pi/3 is refused [rad]; [0, 0.5] rad; read at start only
    reference_margin: 0.0
    # a reference stamped further than this from the node's clock is refused (keep it above the trajectory's lead) [s]; (0, 60] s; read at start only
    reference_stamp_window: 5.0
    # enabling needs a valid reference younger than this; while enabled, older latches FAULT (stale_reference); a step is judged over at most this long [s]; (0, 60] s; read at start only
    reference_timeout: 0.1
    # enable once, when a valid joint state and reference are in; true or false; read at start only
    autostart: false
    # real time: autostart waits until joint states have come this long with no gap over state_timeout (a new graph settles); lock-step: not used [s]; [0, 60] s; read at start only
    autostart_settle: 1.0
    # rate of /diagnostics (steady clock, so it keeps going when sim time stops) [Hz]; [0.1, 100] Hz
    diagnostics_rate_hz: 5.0
    # FAULT and 0 A on the steady clock when neither a valid joint state nor a tick came for this long (wall time; a dead simulator stops sim time) [s]; (0, 10] s; read at start only
    stall_timeout: 0.03
    # sim time (use_sim_time) only: clock ticks on /clock; joint_states takes no /clock: the joint_states stamps are the sim time, a tick runs as a state stamped on the next period arrives (lock-step, doc/lockstep.md); one of clock, joint_states; read at start only
    tick_source: 'clock'
    # wall clock only: the ticks fall at whole multiples of the period plus this (their phase against other nodes); < the period [s]; [0, 1] s
    tick_offset: 0.0
    # wall clock only: the tick wakes this early, takes its inputs and waits for its time (a sleep; on an rclpy timer a sleep and a 50 us busy-wait), so its time does not move with the input it handled; < the period [s]; [0, 0.01] s
    tick_spin: 0.0
    # message on current_command: float64 (std_msgs/Float64) or float64_multi_array (std_msgs/Float64MultiArray, one entry, for a ros2_control forward_command_controller); one of float64, float64_multi_array; read at start only
    command_message: 'float64'
    # unit of the command: current [A] or effort [N m at the joint] = torque_per_current x current; one of current, effort; read at start only
    command_interface: 'current'
    # command_interface effort: joint torque per ampere (motor torque constant x gear ratio x efficiency); 0 = unset, refused with effort [N m/A]; [0, 10000] N m/A; read at start only
    torque_per_current: 0.0
