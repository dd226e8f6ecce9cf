# Vehicle model of the simulator: a Volvo XC90 (2nd generation, B6/T6 AWD, 8-speed automatic),
# standing in for the paper's IPG CarMaker XC90.  Every value carries its source: a published
# specification, or "estimated" with the reasoning.  SI units throughout.
# The DPM's physics layers and the controller read only the `chassis` block (m, Iz, lf, lr, track,
# steering limits); everything else is simulator ground truth they must learn.
chassis:
  mass:               {value: 2150.0, source: "Volvo XC90 B6 AWD curb weight ~2,060 kg (Volvo spec sheet) + driver and fuel, estimated"}
  yaw_inertia:        {value: 4400.0, source: "estimated: m*k^2 with yaw radius of gyration k = 1.43 m (SUV typical 0.47-0.49 x wheelbase)"}
  wheelbase:          {value: 2.984, source: "Volvo XC90 spec sheet (2,984 mm)"}
  cg_to_front_axle:   {value: 1.343, source: "estimated: 55 % front axle load (front-engined AWD SUV), lf = 0.45 L"}
  track_front:        {value: 1.665, source: "Volvo XC90 spec sheet (1,665 mm)"}
  track_rear:         {value: 1.665, source: "Volvo XC90 spec sheet (1,665 mm)"}
  cg_height:          {value: 0.70, source: "estimated: SUV, NHTSA SSF measurements of mid-size SUVs 0.65-0.75 m"}
  roll_stiffness_front_share: {value: 0.58, source: "estimated: front-biased anti-roll (understeer), typical 0.55-0.60"}
  load_transfer_lag:  {value: 0.12, source: "estimated: first-order stand-in for roll/pitch dynamics (body roll natural frequency ~1.5 Hz, damped)"}
  drag_coefficient:   {value: 0.32, source: "estimated: published XC90 Cd figures 0.31-0.33"}
  frontal_area:       {value: 2.80, source: "estimated: 1.92 m width x 1.78 m height x 0.82 fill"}
  air_density:        {value: 1.20, source: "ISA sea level, 20 C"}
  rolling_resistance: {value: 0.012, source: "estimated: passenger-car tire on asphalt 0.010-0.015"}
  gravity:            {value: 9.81, source: "standard gravity"}
steering:
  max_angle:          {value: 0.50, source: "estimated from the 11.8 m turning circle (Volvo spec): atan(L / 5.9 m) = 0.47 rad, rounded up"}
  max_rate:           {value: 0.70, source: "estimated: ~630 deg/s handwheel rate / 15.8:1 steering ratio"}
  lag:                {value: 0.05, source: "estimated: EPS actuator time constant"}
  ackermann:          {value: 1.0, source: "estimated: full Ackermann geometry (1 = Ackermann, 0 = parallel)"}
wheels:
  radius:             {value: 0.365, source: "275/45 R20: unloaded 0.378 m, effective rolling radius estimated 0.365 m"}
  inertia:            {value: 1.6, source: "estimated: 20 in alloy wheel + tire + brake disc, per wheel"}
  relaxation_length_long: {value: 0.25, source: "estimated: passenger tire longitudinal relaxation length 0.1-0.3 m"}
  relaxation_length_lat:  {value: 0.55, source: "estimated: passenger tire lateral relaxation length ~0.5 x tire width x 2"}
  low_speed_damping:  {value: 10000.0, source: "estimated: contact-patch damping [N s/m] blended in below low_speed (Pacejka, Tire and Vehicle Dynamics, sec. 8.7), keeps standstill stable"}
  low_speed:          {value: 2.0, source: "estimated: speed [m/s] below which low-speed damping is blended in"}
  max_transient_slip: {value: 2.0, source: "numerical bound on transient slip states (tire force is saturated far below it)"}
tire:
  # Magic Formula 5.2 / PAC2002 style, pure and combined slip, no camber, no shifts.
  # Road friction mu scales the peak per wheel (LMUX = LMUY = mu) and, partly, the slip stiffness.
  nominal_load:       {value: 5000.0, source: "estimated: FNOMIN near the static wheel load (5,270 N)"}
  PCX1:               {value: 1.65, source: "estimated: typical passenger-car PAC2002 value"}
  PDX1:               {value: 1.10, source: "estimated: peak longitudinal friction on dry asphalt"}
  PDX2:               {value: -0.08, source: "estimated: load degressivity"}
  PEX1:               {value: 0.30, source: "estimated"}
  PEX2:               {value: -0.10, source: "estimated"}
  PKX1:               {value: 21.0, source: "estimated: longitudinal slip stiffness / Fz"}
  PKX2:               {value: 0.0, source: "estimated"}
  PKX3:               {value: 0.20, source: "estimated"}
  PCY1:               {value: 1.35, source: "estimated: typical passenger-car PAC2002 value"}
  PDY1:               {value: 1.00, source: "estimated: peak lateral friction on dry asphalt"}
  PDY2:               {value: -0.08, source: "estimated: load degressivity"}
  PEY1:               {value: -0.60, source: "estimated"}
  PEY2:               {value: -0.20, source: "estimated"}
  PKY1:               {value: 19.0, source: "estimated: gives ~80 kN/rad cornering stiffness at nominal load"}
  PKY2:               {value: 1.80, source: "estimated"}
  RBX1:               {value: 13.0, source: "estimated: typical PAC2002 combined-slip value"}
  RBX2:               {value: 9.7, source: "estimated"}
  RCX1:               {value: 1.0, source: "estimated"}
  RBY1:               {value: 10.6, source: "estimated: typical PAC2002 combined-slip value"}
  RBY2:               {value: 7.8, source: "estimated"}
  RCY1:               {value: 1.05, source: "estimated"}
  stiffness_mu_sensitivity: {value: 0.5, source: "estimated: LKX = LKY = 1 - s (1 - mu); slip stiffness measured on wet/snow falls with friction"}
engine:
  # Full-load torque curve of the 2.0 l turbo (B6/T6: 420 Nm from 2,100 to 4,800 rpm, ~220 kW).
  torque_curve_rpm:   {value: [600, 1000, 1500, 2100, 4800, 5400, 6000, 6500, 6800], source: "Volvo B6/T6 published torque/power curve, digitized roughly"}
  torque_curve_nm:    {value: [150, 250, 350, 420, 420, 390, 330, 280, 0], source: "Volvo B6/T6 published torque/power curve, digitized roughly"}
  inertia:            {value: 0.25, source: "estimated: crank, flywheel and converter pump"}
  idle_rpm:           {value: 750.0, source: "estimated"}
  idle_gain:          {value: 6.0, source: "estimated: idle governor [N m per rad/s]"}
  friction_torque:    {value: 15.0, source: "estimated: engine drag at zero throttle [N m]"}
  friction_viscous:   {value: 0.05, source: "estimated: engine drag per rad/s [N m s]"}
  rev_limit_rpm:      {value: 6500.0, source: "estimated"}
  throttle_lag:       {value: 0.10, source: "estimated: turbo/intake torque build-up time constant"}
torque_converter:
  capacity_factor:    {value: 12.3, source: "estimated: K-factor [rad/s / sqrt(N m)] giving ~2,350 rpm stall at 420 N m"}
  stall_torque_ratio: {value: 2.0, source: "estimated: typical 1.8-2.2"}
  coupling_speed_ratio: {value: 0.85, source: "estimated"}
transmission:
  gear_ratios:        {value: [5.250, 3.029, 1.950, 1.457, 1.221, 1.000, 0.809, 0.673], source: "Aisin AWF8F45 (XC90 8-speed Geartronic) published ratios"}
  final_drive:        {value: 3.329, source: "estimated: XC90 B6 AWD final drive"}
  efficiency:         {value: 0.92, source: "estimated: gearbox + final drive + AWD coupling"}
  awd_front_share:    {value: 0.45, source: "estimated: fixed front share of drive torque (XC90 AWD coupling is variable)"}
  # Upshift speeds [km/h] from gear i to i+1 at light throttle (<= 0.2) and full throttle (>= 0.9).
  upshift_light_kmh:  {value: [12, 22, 32, 42, 52, 62, 74], source: "estimated: economy shift map of an 8-speed automatic"}
  upshift_full_kmh:   {value: [34, 56, 80, 106, 134, 160, 190], source: "estimated: full-load shift points near the rev limit"}
  downshift_hysteresis_kmh: {value: 6.0, source: "estimated: downshift i+1 -> i at upshift(i) minus this"}
  shift_time:         {value: 0.40, source: "estimated: clutch-to-clutch shift duration"}
  shift_torque_dip:   {value: 0.55, source: "estimated: fraction of drive torque lost at mid-shift"}
  min_time_between_shifts: {value: 0.8, source: "estimated: shift-hunting guard"}
brakes:
  max_torque:         {value: 8400.0, source: "estimated: total brake torque at full pedal, ~1.1 g at the wheels"}
  front_share:        {value: 0.65, source: "estimated: front/rear brake split"}
  dead_time:          {value: 0.05, source: "estimated: brake actuation dead time (must be < control period)"}
  lag:                {value: 0.08, source: "estimated: hydraulic pressure build-up time constant"}
  abs_slip_start:     {value: 0.08, source: "estimated: ABS starts releasing below this slip ratio magnitude"}
  abs_slip_full:      {value: 0.20, source: "estimated: ABS fully releases at this slip ratio magnitude"}
