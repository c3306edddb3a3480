# Robot and world description of the whisker simulator: the ONE source of every physical
# parameter of the generated MuJoCo models (whisker_sim.model_builder builds the MJCF from it).
# SI units throughout (m, kg, s, rad, Pa, V). See src/whisker_sim/README.md for the model and
# its conventions.

simulation:
  timestep: 0.0005            # physics step [s]; must divide sample_period
  sample_period: 0.001        # Hall-effect sampling period [s] (1 kHz per axis)
  # MuJoCo's 'discrete' integrator: joint stiffness and damping are implicit and the contact
  # solve runs in the same metric (M + h D + h^2 K). With the explicit-stiffness integrators
  # ('implicitfast') the contact forces are sized for M alone while the stiff whisker modes move
  # with M + h D, and a pressed whisker chatters at 150-250 Hz (README, "Contact").
  integrator: discrete
  cone: elliptic              # isotropic Coulomb friction cone (pyramidal: tip stick-slip snags)
  segments: 10                # rigid segments per whisker (N); override per simulator instance
  gravity: [0.0, 0.0, -9.81]
  # Stiffness-proportional damping c = beta * k. 'discrete' adds beta = timestep by itself (implicit
  # stiffness) and the joints get the rest; with an explicit-stiffness integrator beta must be
  # >= timestep / 2 for stability and is raised to at least min_beta_timesteps * timestep.
  min_beta_timesteps: 1.0
  settle_time: 0.3           # whiskers settle under gravity this long before time zero [s]
  # Fast-forward through free space (WhiskerSimulator(fast_forward=True): dataset generation and
  # the stage experiments). A tree without actuators sleeps in MuJoCo once it stays slower than
  # sleep_tolerance. In a batch with nothing commanded to move, once every joint is slower than
  # rest_speed and accelerates less than rest_acceleration and nothing is in contact, the rest
  # of the batch is not simulated (the Hall model samples the resting whisker).
  fast_forward:
    # Measured on 8 realistic Evans trials: aligned Hall records within 0.07 mV RMS of the full
    # simulation's (two full runs with other white noise: 1.2 mV and more); sleep_tolerance 1e-5
    # gives up to 1.4 mV.
    sleep_tolerance: 1.0e-6   # [rad/s, m/s] MuJoCo's opt.sleep_tolerance
    rest_speed: 1.0e-3        # [rad/s, m/s] every awake joint, to skip the rest of a batch
    rest_acceleration: 1.0    # [rad/s^2, m/s^2] every awake joint, to skip the rest of a batch
    check_samples: 50         # how often a batch with nothing commanded to move checks for rest
  min_inertia: 1.0e-13        # lower bound of every body's principal inertia [kg m^2]
  contact:
    friction: 0.3             # sliding friction of whisker on object (plastic on plastic)
    solref: [0.002, 1.0]      # contact time constant [s] (>= 2 timesteps) and damping ratio
    solimp: [0.95, 0.99, 0.0005]
    margin: 0.0

g1_rig:
  # BIOTACT G1 head (Lepora et al. 2012): a truncated cone, axis vertical, narrow end down,
  # carried by a Cartesian arm; rows of 4 whisker modules on the cone, radially symmetric.
  whisker:
    lengths: [0.050, 0.080, 0.115, 0.160]      # front (bottom of the head) to back
    base_radius: 0.00075                       # 1.5 mm base diameter
    tip_radius: 0.000125                       # 0.25 mm tip diameter
    youngs_modulus: 2.5e+9                      # plastic (ABS-like) [Pa]
    density: 1150.0                            # [kg/m^3]
    damping_ratio: 0.05                        # modal damping ratio of the first bending mode
  follicle:
    stiffness: 0.05           # rotational stiffness of the compliant follicle [N m/rad], per axis
    rigid: false              # true: no follicle joint (validation of the beam alone)
  hall:
    gain: [40.0, 40.0]        # [V/rad] of base deflection, per axis (x, y)
    offset: [2.5, 2.5]        # [V] output at zero deflection
    coupling: [[1.0, 0.02], [0.02, 1.0]]   # cross-axis coupling (row = output axis)
    noise_std: 0.0008         # Gaussian noise [V] before quantisation
    quantisation: 0.001       # ADC step [V]
    rails: [0.0, 5.0]         # saturation [V]
  head:
    bottom_radius: 0.060      # radius of the narrow (front, lower) end of the cone [m]
    top_radius: 0.080
    height: 0.100
    # Resting whisker tips (protraction angle 0, undeflected) lie on the plane this far below
    # the head origin (centre of the cone's bottom face), at these distances from the head axis.
    tip_plane_depth: 0.030
    tip_radial_distances: [0.100, 0.130, 0.160, 0.190]
    module_mass: 0.005        # whisker module (follicle case, magnet, drive) [kg]
    max_rows: 6
    # Head origin at reset: resting tips' plane at the objects' top height, the middle of the
    # tip span (145 mm from the head axis) above the object's axis.
    home: [-0.145, 0.0, 0.130]
  whisking:
    drive_inertia: 0.0        # reflected inertia of the module's drive at the hinge [kg m^2] (armature)
    kp: 2.0                   # position servo of each module's protraction hinge [N m/rad]
    damping_ratio: 1.0        # of the servo (with module and whisker inertia)
    angle_range: [-0.8, 0.8]  # protraction angle limits [rad]; positive = tips toward the head's front (down)
    # Speed and acceleration limits of the whisking motors: the servo targets follow any command
    # (a whisk trajectory's samples, a held angle) no faster (whisker_sim.whisk_command.WhiskRateLimiter).
    # ASSUMED: the G1 papers give no motor figures. Chosen (a) well above every default whisk, so
    # that the default patterns pass unchanged (tested): 2 Hz, 0.5 rad peak to peak peaks at
    # 3.1 rad/s; per 1 kHz sample its largest acceleration is 3e3 rad/s^2 where a contact ends
    # a protraction at once (4e3 with the realistic robot's per-whisk jitter); that jitter also
    # joins two cycles with a step of up to about 0.015 rad in one sample (15 rad/s,
    # 1.5e4 rad/s^2 in 4800 simulated whisks). About a rat's fastest whisks too (25 Hz at
    # 0.3 rad peak to peak).
    # (b) Well below what destabilises the physics (a +0.8 -> -0.8 rad command due 1-5 ms later
    # swung the modules at 300-1600 rad/s and MuJoCo's solve diverged; limited here it takes
    # 65 ms, and its Hall jumps are those of normal whisking over the same angles: tested).
    max_speed: 25.0           # [rad/s]
    max_acceleration: 2.5e+4  # [rad/s^2]
  arm:
    workspace_min: [-0.40, -0.30, 0.05]
    workspace_max: [0.40, 0.30, 0.50]
    max_speed: 0.25           # [m/s]
    max_acceleration: 1.0     # [m/s^2]
  objects:
    # Hemi-cylinders, curved side up, axis along world y (perpendicular to the whisker row),
    # on bases sized so every object's top is at top_height above the table. The paper's six
    # (30-80 mm), then three between them that no model is trained on (tests of perception
    # between the trained shapes).
    diameters: [0.030, 0.040, 0.050, 0.060, 0.070, 0.080, 0.045, 0.055, 0.065]
    top_height: 0.100
    length: 0.150             # along the cylinder axis
    position: [0.0, 0.0]      # (x, y) of the object's axis centre on the table
    default: hemicylinder_50

stage_rig:
  # One SCRATCHbot-like whisker (about 5x rat scale) in a follicle fixed on the table; a
  # vertical pole on a Yamaha PXYX-like XY stage (Evans et al. 2010).
  whisker:
    length: 0.185
    base_radius: 0.0010       # 2.0 mm base diameter
    tip_radius: 0.00025       # 0.5 mm tip diameter
    youngs_modulus: 2.5e+9
    density: 1150.0
    damping_ratio: 0.05
  follicle:
    stiffness: 0.2
    rigid: false
    # Base of the whisker; the shaft points along world +y, Hall x = bending toward world +x.
    position: [0.0, 0.0, 0.060]
  hall:
    gain: [20.0, 20.0]
    offset: [2.5, 2.5]
    coupling: [[1.0, 0.02], [0.02, 1.0]]
    noise_std: 0.0008
    quantisation: 0.001
    rails: [0.0, 5.0]
  pole:
    radius: 0.004
    height: 0.120
  stage:
    range_x: [-0.175, 0.175]  # pole position limits [m] (350 mm)
    range_y: [-0.100, 0.550]  # (650 mm)
    max_speed: 0.72           # [m/s] per axis
    max_acceleration: 5.0     # [m/s^2] per axis
    repeatability: 0.00001    # +/- [m]
    home: [-0.060, 0.150]     # pole position at reset
    carriage_mass: 1.0        # moving mass of each axis [kg]
    servo_frequency: 60.0     # bandwidth of the axes' position servo [Hz] (critically damped)
    extrapolation_horizon: 0.5  # a setpoint's feed-forward velocity is followed this long [s]
  default_object: pole
