"""A second, independent vehicle simulator that speaks only the documented topic contract.

Why: it proves that the dpm_ros node graph can drive *any* simulator meeting msg_docs/
driving_your_own_simulator.md.  It therefore shares no code with dpm_ros (it never imports it) and
uses its own vehicle model: a dynamic single-track model with Fiala brush tyres, rear-wheel drive,
a friction circle on the rear axle and a kinematic blend at low speed.

Time modes (``time_mode``):

* ``wall``: steps on a steady wall timer at ``rate_hz`` with whatever commands arrived last; stamps
  are the ROS system time; no /clock.
* ``sim``: the same paced stepping, ``time_factor`` x real time, on its own /clock.
* ``lockstep``: synchronous mode, as real simulators offer it (CARLA's synchronous mode, CarMaker
  with a co-simulation master): publishes /clock and ``odom(t_k)``, then steps only once a steering
  command *and* a speed command stamped t_k (the answer to that odometry) have arrived, so a run
  gives the same trajectory on an idle or a loaded machine.  While it waits it republishes
  ``odom(t_k)`` every ``lockstep_resend`` wall seconds (lost best-effort messages, late joiners);
  after ``lockstep_timeout`` wall seconds without the answer it steps anyway with the held commands
  (and, once they are older than ``command_timeout``, its stale-command braking) and warns.  The
  first step waits for the first commands without a timeout.  ``time_factor`` > 0 caps the pace at
  that multiple of real time (a recorder must keep up with best-effort odometry); 0: as fast as
  the commands come.

Run:  python test/external/toy_simulator.py --ros-args -p time_mode:=sim -p max_duration:=10.0
"""

from __future__ import annotations

import math
import signal
import sys
from dataclasses import dataclass

import rclpy
from geometry_msgs.msg import TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.clock import Clock, ClockType
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

SUBSTEP = 0.002      # s, integration substep
TAU_KIN = 0.05       # s, relaxation of (vy, r) toward the kinematic bicycle at low speed
V_KIN, V_DYN = 1.0, 2.0  # m/s: pure kinematic below V_KIN, pure dynamic above V_DYN


# ----------------------------------------------------------------------------------------- physics
@dataclass
class CarParams:
    """Vehicle constants (SI units); deliberately not the dpm_ros XC90."""
    mass: float = 1450.0
    yaw_inertia: float = 2300.0
    lf: float = 1.10
    lr: float = 1.50
    cf: float = 90000.0
    cr: float = 110000.0
    mu: float = 1.0
    g: float = 9.81
    kp: float = 1.5            # 1/s, the simulator's own speed loop (speed_input v_des)
    steer_tau: float = 0.08    # s
    steer_rate: float = 0.8    # rad/s
    steer_max: float = 0.55    # rad

    @property
    def wheelbase(self) -> float:
        return self.lf + self.lr

    @property
    def fz_front(self) -> float:
        return self.mass * self.g * self.lr / self.wheelbase

    @property
    def fz_rear(self) -> float:
        return self.mass * self.g * self.lf / self.wheelbase

    def understeer_gradient(self) -> float:
        """K_us [rad/(m/s^2)] of the linear bicycle: delta = (L + K_us v^2) / R."""
        return self.mass / self.wheelbase * (self.lr / self.cf - self.lf / self.cr)


def fiala(alpha: float, stiffness: float, fmax: float) -> float:
    """Fiala brush lateral force [N]; saturates at fmax once |tan(alpha)| >= 3 fmax / C."""
    if fmax <= 0.0:
        return 0.0
    z = math.tan(max(-1.5, min(1.5, alpha)))  # keep tan away from its pole; saturated there anyway
    c = stiffness
    if abs(z) < 3.0 * fmax / c:
        return c * z - c * c * abs(z) * z / (3.0 * fmax) + c ** 3 * z ** 3 / (27.0 * fmax ** 2)
    return math.copysign(fmax, z)


def _clip(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class ToyCar:
    """Planar single-track model; state (X, Y, psi, vx, vy, r) plus the applied steering angle.

    Pure Python, no ROS: ``step(dt, steer_cmd, v_des=...)`` or ``step(dt, steer_cmd,
    pedals=(throttle, brake))`` integrates dt with zero-order-hold commands (RK4, 2 ms substeps).
    """

    def __init__(self, params: CarParams | None = None, x0=0.0, y0=0.0, yaw0=0.0, v0=0.0):
        self.p = params or CarParams()
        self.initial = (float(x0), float(y0), float(yaw0), max(0.0, float(v0)))
        self.reset()

    def reset(self) -> None:
        x0, y0, yaw0, v0 = self.initial
        self.state = (x0, y0, yaw0, v0, 0.0, 0.0)
        self.delta = 0.0

    def longitudinal_force(self, vx: float, v_des=None, pedals=None) -> float:
        """Rear-axle drive/brake force [N] before the friction-circle limit."""
        p = self.p
        if pedals is not None:
            throttle, brake = pedals
            if vx <= 0.0:  # at standstill the brake holds against the throttle, never reverses
                return max(0.0, 6000.0 * throttle - 15000.0 * brake)
            return 6000.0 * throttle - 15000.0 * brake
        fx = p.mass * p.kp * (max(0.0, v_des or 0.0) - vx)
        return _clip(fx, -0.8 * p.mu * p.mass * p.g, 0.4 * p.mass * p.g)

    def derivatives(self, s, delta, v_des=None, pedals=None):
        p = self.p
        _, _, psi, vx, vy, r = s
        fzr = p.mu * p.fz_rear
        fx = _clip(self.longitudinal_force(vx, v_des, pedals), -0.9 * fzr, 0.9 * fzr)
        vxg = max(vx, 1.0)  # low-speed guard of the slip angles
        fyf = fiala(delta - math.atan2(vy + p.lf * r, vxg), p.cf, p.mu * p.fz_front)
        fyr = fiala(-math.atan2(vy - p.lr * r, vxg), p.cr,
                    fzr * math.sqrt(max(0.0, 1.0 - (fx / fzr) ** 2)))
        drag = -(0.4 * vx * abs(vx) + math.copysign(150.0, vx)) if abs(vx) > 0.1 else 0.0
        w = _clip((vx - V_KIN) / (V_DYN - V_KIN), 0.0, 1.0)  # 1 = dynamic, 0 = kinematic
        r_kin = vx * math.tan(delta) / p.wheelbase
        vy_kin = p.lr * r_kin
        dvx = (fx + drag) / p.mass + w * (vy * r - fyf * math.sin(delta) / p.mass)
        dvy = (w * ((fyr + fyf * math.cos(delta)) / p.mass - vx * r)
               + (1 - w) * (vy_kin - vy) / TAU_KIN)
        dr = (w * (p.lf * fyf * math.cos(delta) - p.lr * fyr) / p.yaw_inertia
              + (1 - w) * (r_kin - r) / TAU_KIN)
        c, sn = math.cos(psi), math.sin(psi)
        return (vx * c - vy * sn, vx * sn + vy * c, r, dvx, dvy, dr)

    def step(self, dt: float, steer_cmd: float, v_des=None, pedals=None) -> None:
        if dt <= 0.0:
            return
        p = self.p
        n = max(1, math.ceil(dt / SUBSTEP - 1e-9))
        h = dt / n
        cmd = _clip(steer_cmd, -p.steer_max, p.steer_max)
        for _ in range(n):
            rate = _clip((cmd - self.delta) / p.steer_tau, -p.steer_rate, p.steer_rate)
            self.delta = _clip(self.delta + rate * h, -p.steer_max, p.steer_max)
            s = self.state
            k1 = self.derivatives(s, self.delta, v_des, pedals)
            k2 = self.derivatives(_axpy(s, k1, h / 2), self.delta, v_des, pedals)
            k3 = self.derivatives(_axpy(s, k2, h / 2), self.delta, v_des, pedals)
            k4 = self.derivatives(_axpy(s, k3, h), self.delta, v_des, pedals)
            s = tuple(si + h / 6 * (a + 2 * b + 2 * c + d)
                      for si, a, b, c, d in zip(s, k1, k2, k3, k4))
            if s[3] < 0.0:  # no reversing: clamp at standstill
                s = (s[0], s[1], s[2], 0.0, s[4], s[5])
            self.state = s


def _axpy(s, k, h):
    return tuple(si + h * ki for si, ki in zip(s, k))


# -------------------------------------------------------------------------------------------- node
def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


class ToySimulator(Node):
    """Publishes /vehicle/odom (and /clock in sim mode); applies steering and v_des or pedals."""

    def __init__(self):
        super().__init__('toy_simulator')
        any_type = ParameterDescriptor(dynamic_typing=True)  # accept `-p rate_hz:=20` as well
        d = lambda name, default: self.declare_parameter(name, default, any_type).value  # noqa
        self.time_mode = d('time_mode', 'wall')
        self.rate_hz = float(d('rate_hz', 10.0))
        self.time_factor = float(d('time_factor', 4.0))
        self.max_duration = float(d('max_duration', 0.0))
        self.wait_subs = int(d('wait_for_subscribers', 0))
        self.speed_input = d('speed_input', 'v_des')
        self.command_timeout = float(d('command_timeout', 0.5))
        self.lockstep_timeout = float(d('lockstep_timeout', 1.0))
        self.lockstep_resend = float(d('lockstep_resend', 0.1))
        odom_topic = d('odom_topic', '/vehicle/odom')
        steering_topic = d('steering_topic', '/vehicle/steering_cmd')
        v_des_topic = d('v_des_topic', '/vehicle/v_des')
        pedal_topic = d('pedal_topic', '/vehicle/pedal_cmd')
        self.odom_frame = d('odom_frame', 'map')
        self.base_frame = d('base_frame', 'base_link')
        reliability = d('odom_reliability', 'reliable')
        pose = [float(d(n, 0.0)) for n in ('x0', 'y0', 'yaw0', 'v0')]
        defaults = CarParams()
        params = CarParams(**{n: float(d(n, getattr(defaults, n))) for n in
                              ('mass', 'yaw_inertia', 'lf', 'lr', 'cf', 'cr', 'mu', 'g')})
        if self.time_mode not in ('wall', 'sim', 'lockstep'):
            raise ValueError(f"time_mode must be 'wall', 'sim' or 'lockstep', not {self.time_mode!r}")
        if self.speed_input not in ('v_des', 'pedals'):
            raise ValueError(f"speed_input must be 'v_des' or 'pedals', not {self.speed_input!r}")
        if reliability not in ('reliable', 'best_effort'):
            raise ValueError("odom_reliability must be 'reliable' or 'best_effort', "
                             f"not {reliability!r}")
        if self.rate_hz <= 0 or (self.time_factor <= 0 and self.time_mode != 'lockstep'):
            raise ValueError('rate_hz and time_factor must be > 0 (time_factor 0: lockstep only)')
        if self.lockstep_timeout <= 0 or self.lockstep_resend <= 0:
            raise ValueError('lockstep_timeout and lockstep_resend must be > 0')
        if self.get_parameter('use_sim_time').value:  # our pacing is a steady wall clock
            self.get_logger().warning('use_sim_time is not supported (steady wall pacing): '
                                      'forcing false')
            self.set_parameters([Parameter('use_sim_time', value=False)])

        self.car = ToyCar(params, *pose)
        odom_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                              durability=DurabilityPolicy.VOLATILE,
                              reliability=ReliabilityPolicy.RELIABLE if reliability == 'reliable'
                              else ReliabilityPolicy.BEST_EFFORT)
        cmd_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10,
                             reliability=ReliabilityPolicy.RELIABLE)
        self.odom_pub = self.create_publisher(Odometry, odom_topic, odom_qos)
        self.sim_clock = self.time_mode in ('sim', 'lockstep')
        self.clock_pub = (self.create_publisher(ClockMsg, '/clock', QoSProfile(
            depth=10, reliability=ReliabilityPolicy.RELIABLE)) if self.sim_clock else None)
        self.create_subscription(JointState, steering_topic, self._on_steering, cmd_qos)
        if self.speed_input == 'v_des':
            self.create_subscription(TwistStamped, v_des_topic, self._on_v_des, cmd_qos)
        else:
            self.create_subscription(JointState, pedal_topic, self._on_pedals, cmd_qos)
        self.create_service(Trigger, '~/reset', self._on_reset)

        self.done = False
        self.started = False
        self.elapsed_ns = 0           # the simulator's own clock since the start of physics
        self.t0_ns = 1_000_000_000    # sim mode: sim time starts at 1.0 s
        self.dt_ns = int(round(1e9 / self.rate_hz))
        self.last_steady_ns = 0
        self.last_stamp_ns = -1
        self.steer_stamp = self.speed_stamp = -1  # newest command stamps (out-of-order filter)
        self._clear_commands()
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.waits = self.timeouts = 0   # lockstep: steps taken without the answer (timeouts)
        self.last_send_ns = 0            # lockstep: when odom(t_k) was last (re)published
        self.min_step_ns = (int(self.dt_ns / self.time_factor) if self.time_factor > 0 else 0)
        if self.time_mode == 'lockstep':  # poll: pace cap, resends, timeout; commands step at once
            self.create_timer(0.005, self._lockstep_poll, clock=self.steady)
        else:
            period = 1.0 / (self.rate_hz * (self.time_factor if self.time_mode == 'sim' else 1.0))
            self.create_timer(period, self._tick, clock=self.steady)
        self.get_logger().info(f'toy_simulator: time_mode {self.time_mode}, speed_input '
                               f'{self.speed_input}, odometry on {odom_topic} at {self.rate_hz} Hz')

    # ------------------------------------------------------------------------------ commands
    def _clear_commands(self):
        self.steer = 0.0
        self.speed_cmd = None      # v_des [m/s] or (throttle, brake)
        self.speed_rx_ns = None    # self.elapsed_ns when the last valid speed command arrived
        self.stale = False

    def _reject(self, what: str):
        self.get_logger().warning(f'rejected {what}', throttle_duration_sec=2.0)

    def _fresh(self, msg, attr: str, what: str) -> bool:
        t = _stamp_ns(msg.header.stamp)
        if t < getattr(self, attr):
            self._reject(f'{what}: stamp older than the held command')
            return False
        setattr(self, attr, t)
        return True

    @staticmethod
    def _joints(msg: JointState, names):
        """Positions of the named joints, or None if one is missing, short or non-finite."""
        out = []
        for n in names:
            if n not in msg.name:
                return None
            i = list(msg.name).index(n)
            if i >= len(msg.position) or len(msg.position) < len(msg.name):
                return None
            v = float(msg.position[i])
            if not math.isfinite(v):
                return None
            out.append(v)
        return out

    def _on_steering(self, msg: JointState):
        vals = self._joints(msg, ('steering',))
        if vals is None:
            return self._reject('steering command: missing or non-finite "steering" joint')
        if self._fresh(msg, 'steer_stamp', 'steering command'):
            self.steer = _clip(vals[0], -self.car.p.steer_max, self.car.p.steer_max)
            self._lockstep_poll()

    def _on_v_des(self, msg: TwistStamped):
        v = float(msg.twist.linear.x)
        if not math.isfinite(v):
            return self._reject('v_des: non-finite')
        if self._fresh(msg, 'speed_stamp', 'v_des'):
            self._accept_speed(max(0.0, v))

    def _on_pedals(self, msg: JointState):
        vals = self._joints(msg, ('throttle', 'brake'))
        if vals is None or any(v < -0.01 or v > 1.01 for v in vals):
            return self._reject('pedal command: missing, non-finite or out of [0, 1]')
        if self._fresh(msg, 'speed_stamp', 'pedal command'):
            self._accept_speed(tuple(_clip(v, 0.0, 1.0) for v in vals))

    def _accept_speed(self, cmd):
        self.speed_cmd, self.speed_rx_ns = cmd, self.elapsed_ns
        if self.stale:
            self.stale = False
            self.get_logger().info(f'{self.speed_input} commands are back')
        self._lockstep_poll()

    def _speed_input(self) -> dict:
        """The speed command to apply now; stale (or none yet) means: brake to a stop."""
        age = None if self.speed_rx_ns is None else (self.elapsed_ns - self.speed_rx_ns) / 1e9
        if age is None or age > self.command_timeout:
            if age is not None and not self.stale:
                self.stale = True
                self.get_logger().warning(f'{self.speed_input} stale for {age:.2f} s: braking to '
                                          'a stop, holding the steering angle')
            return {'v_des': 0.0} if self.speed_input == 'v_des' else {'pedals': (0.0, 0.5)}
        key = 'v_des' if self.speed_input == 'v_des' else 'pedals'
        return {key: self.speed_cmd}

    def _on_reset(self, request, response):
        self.car.reset()
        self._clear_commands()
        response.success, response.message = True, 'reset to the initial pose; time continues'
        return response

    # ------------------------------------------------------------------------------ stepping
    def _tick(self):
        """Paced stepping (wall and sim modes)."""
        if self.done:
            return
        now = self.steady.now().nanoseconds
        if not self.started:
            if self.odom_pub.get_subscription_count() < self.wait_subs:
                return
            self.started, self.last_steady_ns = True, now
            return self._publish()
        if self.time_mode == 'sim':
            dt_ns = self.dt_ns
        else:
            dt_ns = min(now - self.last_steady_ns, 200_000_000)
        self.last_steady_ns = now
        self.car.step(dt_ns / 1e9, self.steer, **self._speed_input())
        self.elapsed_ns += dt_ns
        self._publish()
        if self.max_duration > 0 and self.elapsed_ns >= self.max_duration * 1e9 - 1e3:
            self.get_logger().info(f'max_duration {self.max_duration} s reached: stopping')
            self.done = True

    def _lockstep_poll(self):
        """Lockstep: step once both commands answer odom(t_k) (or after the timeout); else resend."""
        if self.time_mode != 'lockstep' or self.done:
            return
        now = self.steady.now().nanoseconds
        if not self.started:
            if self.odom_pub.get_subscription_count() < self.wait_subs:
                return
            self.started = True
            self.last_steady_ns = now
            return self._publish()
        t_k = self.t0_ns + self.elapsed_ns
        answered = self.steer_stamp >= t_k and self.speed_stamp >= t_k
        waited = (now - self.last_steady_ns) / 1e9
        first = self.elapsed_ns == 0 and (self.steer_stamp < 0 or self.speed_stamp < 0)
        if answered:
            if now - self.last_steady_ns < self.min_step_ns:
                return               # the pace cap; the poll timer steps it
        elif first or waited < self.lockstep_timeout:
            if (now - self.last_send_ns) / 1e9 >= self.lockstep_resend:
                self._publish()      # resend odom(t_k): a lost message or a late subscriber
            if first and waited >= 5.0 * (1 + self.waits):
                self.waits += 1
                self.get_logger().info('lockstep: waiting for the first commands at t_0')
            return
        else:
            self.timeouts += 1
            self.get_logger().warning(
                f'lockstep: no answer to t={t_k / 1e9:.1f} s within {self.lockstep_timeout:g} s: '
                f'stepping with the held commands ({self.timeouts} timeouts; the run now depends on '
                'timing)', throttle_duration_sec=2.0)
        self.last_steady_ns = now
        self.car.step(self.dt_ns / 1e9, self.steer, **self._speed_input())
        self.elapsed_ns += self.dt_ns
        self._publish()
        if self.max_duration > 0 and self.elapsed_ns >= self.max_duration * 1e9 - 1e3:
            self.get_logger().info(f'max_duration {self.max_duration} s reached: stopping '
                                   f'({self.timeouts} lockstep timeouts)')
            self.done = True

    def _publish(self):
        self.last_send_ns = self.steady.now().nanoseconds
        if self.sim_clock:
            stamp_ns = self.t0_ns + self.elapsed_ns
            clk = ClockMsg()
            clk.clock.sec, clk.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
            self.clock_pub.publish(clk)  # /clock first, then the odometry of the same step
        else:
            stamp_ns = max(self.get_clock().now().nanoseconds, self.last_stamp_ns + 1)
        self.last_stamp_ns = stamp_ns
        x, y, psi, vx, vy, r = self.car.state
        m = Odometry()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        m.header.frame_id, m.child_frame_id = self.odom_frame, self.base_frame
        m.pose.pose.position.x, m.pose.pose.position.y = x, y
        m.pose.pose.orientation.z, m.pose.pose.orientation.w = math.sin(psi / 2), math.cos(psi / 2)
        m.twist.twist.linear.x, m.twist.twist.linear.y, m.twist.twist.angular.z = vx, vy, r
        self.odom_pub.publish(m)


def main(argv=None) -> int:
    """Spin until SIGINT/SIGTERM or max_duration; exit 0 without a traceback."""
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: stop.append(signum))
    rclpy.init(args=sys.argv if argv is None else argv,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    try:
        node = ToySimulator()
    except Exception as exc:  # bad parameters: report briefly, no traceback
        print(f'toy_simulator: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    try:
        while not stop and not node.done and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
