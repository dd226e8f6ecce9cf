"""Index constants shared by the numba kernels: parameter array slots and state vector slots."""

from dpm_ros.vehicle.params import SCALARS

_P = {name: i for i, name in enumerate(SCALARS)}

# --- parameter slots -------------------------------------------------------------------------
MASS = _P["chassis.mass"]
IZ = _P["chassis.yaw_inertia"]
WHEELBASE = _P["chassis.wheelbase"]
LF = _P["chassis.cg_to_front_axle"]
TRACK_F = _P["chassis.track_front"]
TRACK_R = _P["chassis.track_rear"]
H_CG = _P["chassis.cg_height"]
ROLL_SHARE_F = _P["chassis.roll_stiffness_front_share"]
LT_LAG = _P["chassis.load_transfer_lag"]
CD = _P["chassis.drag_coefficient"]
AREA = _P["chassis.frontal_area"]
RHO = _P["chassis.air_density"]
F_RR = _P["chassis.rolling_resistance"]
G = _P["chassis.gravity"]
STEER_MAX = _P["steering.max_angle"]
STEER_RATE = _P["steering.max_rate"]
STEER_LAG = _P["steering.lag"]
ACKERMANN = _P["steering.ackermann"]
R_W = _P["wheels.radius"]
J_W = _P["wheels.inertia"]
SIGMA_X = _P["wheels.relaxation_length_long"]
SIGMA_Y = _P["wheels.relaxation_length_lat"]
D_LOW = _P["wheels.low_speed_damping"]
V_LOW = _P["wheels.low_speed"]
S_MAX = _P["wheels.max_transient_slip"]
FZ0 = _P["tire.nominal_load"]
PCX1 = _P["tire.PCX1"]
PDX1 = _P["tire.PDX1"]
PDX2 = _P["tire.PDX2"]
PEX1 = _P["tire.PEX1"]
PEX2 = _P["tire.PEX2"]
PKX1 = _P["tire.PKX1"]
PKX2 = _P["tire.PKX2"]
PKX3 = _P["tire.PKX3"]
PCY1 = _P["tire.PCY1"]
PDY1 = _P["tire.PDY1"]
PDY2 = _P["tire.PDY2"]
PEY1 = _P["tire.PEY1"]
PEY2 = _P["tire.PEY2"]
PKY1 = _P["tire.PKY1"]
PKY2 = _P["tire.PKY2"]
RBX1 = _P["tire.RBX1"]
RBX2 = _P["tire.RBX2"]
RCX1 = _P["tire.RCX1"]
RBY1 = _P["tire.RBY1"]
RBY2 = _P["tire.RBY2"]
RCY1 = _P["tire.RCY1"]
K_MU = _P["tire.stiffness_mu_sensitivity"]
J_E = _P["engine.inertia"]
IDLE_RPM = _P["engine.idle_rpm"]
IDLE_GAIN = _P["engine.idle_gain"]
E_FRIC = _P["engine.friction_torque"]
E_VISC = _P["engine.friction_viscous"]
REV_LIMIT = _P["engine.rev_limit_rpm"]
THR_LAG = _P["engine.throttle_lag"]
TC_K = _P["torque_converter.capacity_factor"]
TC_TR = _P["torque_converter.stall_torque_ratio"]
TC_SRC = _P["torque_converter.coupling_speed_ratio"]
FINAL = _P["transmission.final_drive"]
ETA = _P["transmission.efficiency"]
AWD_F = _P["transmission.awd_front_share"]
DOWN_HYST = _P["transmission.downshift_hysteresis_kmh"]
SHIFT_TIME = _P["transmission.shift_time"]
SHIFT_DIP = _P["transmission.shift_torque_dip"]
SHIFT_GAP = _P["transmission.min_time_between_shifts"]
BRAKE_MAX = _P["brakes.max_torque"]
BRAKE_F = _P["brakes.front_share"]
BRAKE_DEAD = _P["brakes.dead_time"]
BRAKE_LAG = _P["brakes.lag"]
ABS_START = _P["brakes.abs_slip_start"]
ABS_FULL = _P["brakes.abs_slip_full"]

# --- state vector slots ----------------------------------------------------------------------
X, Y, PSI, VX, VY, YAW_RATE = 0, 1, 2, 3, 4, 5
OMEGA = 6          # 6..9 wheel spin fl, fr, rl, rr [rad/s]
SX = 10            # 10..13 transient longitudinal slip
SY = 14            # 14..17 transient lateral slip (tan of slip angle, ISO sign)
AX_F, AY_F = 18, 19  # lagged accelerations driving load transfer
DELTA = 20         # applied road-wheel angle
BRAKE_P = 21       # applied brake (pressure, normalized)
THROTTLE = 22      # applied throttle (engine response)
OMEGA_E = 23       # engine speed [rad/s]
N_STATE = 24

# --- auxiliary outputs of one derivative evaluation (ground truth) -----------------------------
A_FX = 0           # 0..3
A_FY = 4           # 4..7
A_FZ = 8           # 8..11
A_ALPHA = 12       # 12..15
A_KAPPA = 16       # 16..19
A_TORQUE = 20      # 20..23 wheel torque (drive - brake - rolling) [N m]
A_TNET = 24        # 24..27 drive torque minus tire reaction, before resistances
A_TRES = 28        # 28..31 resisting torque magnitude (brake + rolling)
A_AX, A_AY = 32, 33
A_DELTA_W = 34     # 34..37 per-wheel steer angle
N_AUX = 38

# --- gearbox state (float64 array) -----------------------------------------------------------
GB_GEAR, GB_SHIFTING, GB_SHIFT_T, GB_SINCE, GB_FROM = 0, 1, 2, 3, 4
N_GB = 5
