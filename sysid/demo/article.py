"""The simulated test article: a low-cost aeroelastic wind-tunnel model.

A half-wing on a pitch pivot (free in pitch), driven by RC servos on the
elevator, an inboard and an outboard aileron and an upstream gust vane.
The aeroelastic plant is written in modal coordinates,

``x = [theta, q, eta1, eta1_dot, eta2, eta2_dot]``

with ``theta`` the pitch angle (deg), ``q`` its rate (deg/s) and ``eta1``,
``eta2`` the tip deflections (mm) of the first and second wing bending
modes. Each mode is one 2x2 block ``[[0, 1], [-w^2, -2 zeta w]]`` of ``A``,
so the modal truth (natural frequency, damping) is exactly what the
eigenvalues of ``A`` give; inputs and sensors couple the modes through
``B``, ``C`` and ``D``. Aerodynamic forces scale with the dynamic pressure
fraction ``q_frac`` (0 wind-off, 1 the tunnel's maximum); the pitch
stiffness and the damping of every mode grow with it.

Body-freedom flutter: the article is free in pitch, and the pitch (short-
period-like) frequency rises with ``q_frac`` towards the first bending
frequency. Quasi-steady aerodynamics couple the two through the stiffness
terms ``A[q, eta1]`` (pitching moment from bending) and ``A[eta1_dot,
theta]`` (lift on the bending mode from pitch), both proportional to
``q_frac`` and of opposite sign, so the modes attract: the first-bending
("hump") mode's damping first rises with ``q_frac`` (aerodynamic damping),
then falls and crosses zero at the flutter onset, above the tunnel's maximum
(:meth:`AeroelasticArticle.flutter_onset`). Every entry of ``A`` and ``B``
is a polynomial of at most second degree in ``q_frac`` (frequencies and
damping ratios linear in it), which is the form ``A(q) = A0 + q A1 + q^2 A2``
a model-based flutter prediction assumes. The natural frequencies and
damping ratios the truth gives are those of the coupled eigenvalues, each
followed from wind-off by continuity and named after the uncoupled mode it
starts as.

The inputs of the plant are the surface deflections (deg) as the
potentiometers see them; the commands reach the surfaces through the servo
models (:class:`Servo`: second order, transport delay, optional gear
backlash).

For the ground vibration test the pitch pivot is locked and the wing is hit
with an impact hammer; :class:`WingStructure` gives its two bending modes for
the four foam/tip-mass configurations from modal masses, stiffnesses and
damping coefficients (the tip mass lowers the frequencies, the foam adds
damping).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..errors import ParameterError

__all__ = [
    "Mode",
    "Servo",
    "Sensor",
    "AeroelasticArticle",
    "WingStructure",
    "SERVOS",
    "BENCH_SERVO",
    "SENSORS",
    "CONFIGS",
    "modes_from_eigenvalues",
]


@dataclass(frozen=True)
class Mode:
    """One vibration mode: undamped natural frequency (Hz) and damping ratio."""

    name: str
    freq_hz: float
    zeta: float

    @property
    def freq_damped_hz(self) -> float:
        """Damped natural frequency ``f sqrt(1 - zeta^2)``."""
        return self.freq_hz * np.sqrt(1.0 - self.zeta ** 2)

    def to_dict(self) -> dict:
        return {"name": self.name, "freq_hz": self.freq_hz,
                "freq_damped_hz": self.freq_damped_hz, "zeta": self.zeta}


def _block(mode: Mode) -> np.ndarray:
    w = 2 * np.pi * mode.freq_hz
    return np.array([[0.0, 1.0], [-w * w, -2 * mode.zeta * w]])


def modes_from_eigenvalues(A: np.ndarray) -> list[tuple[float, float]]:
    """``(freq_hz, zeta)`` of each complex pole pair of ``A``, by frequency.

    ``freq_hz = |lambda| / 2 pi`` (undamped), ``zeta = -Re(lambda) / |lambda|``.
    """
    lam = np.linalg.eigvals(np.asarray(A, dtype=float))
    lam = lam[lam.imag > 0]
    out = [(abs(l) / (2 * np.pi), -l.real / abs(l)) for l in lam]
    return sorted(out)


# -- actuators -----------------------------------------------------------

@dataclass(frozen=True)
class Servo:
    """RC servo: ``G(s) = num(s) / den(s)`` after a transport delay.

    Parameters
    ----------
    name : str
        The surface it drives (channel name of its potentiometer).
    num, den : tuple of float
        Coefficients in descending powers of s, ``den[0] == 1``.
    delay_s : float
        Transport delay from the logged command to the servo (PWM frame,
        controller latency).
    backlash_deg : float
        Total play of the linkage between servo and surface (0: none).
    """

    name: str
    num: tuple
    den: tuple
    delay_s: float
    backlash_deg: float = 0.0

    def tf(self) -> control.TransferFunction:
        return control.tf(list(self.num), list(self.den))

    def ss(self) -> control.StateSpace:
        return control.ss(self.tf())

    @property
    def dc_gain(self) -> float:
        return float(self.num[-1] / self.den[-1])

    @property
    def mode(self) -> Mode:
        a1, a0 = self.den[1], self.den[2]
        w = np.sqrt(a0)
        return Mode(f"{self.name}-servo", w / (2 * np.pi), a1 / (2 * w))

    def response(self, freq_hz) -> np.ndarray:
        """Complex response ``G(j w) exp(-j w delay)`` at ``freq_hz``."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float)
        return np.polyval(self.num, s) / np.polyval(self.den, s) * np.exp(-s * self.delay_s)

    def to_dict(self) -> dict:
        m = self.mode
        return {
            "num": list(self.num), "den": list(self.den), "delay_s": self.delay_s,
            "backlash_deg": self.backlash_deg, "dc_gain": self.dc_gain,
            "natural_freq_hz": m.freq_hz, "zeta": m.zeta,
            "zeros": [float(z.real) for z in np.roots(self.num)] if len(self.num) > 1 else [],
            "form": "pos(s)/cmd(s) = num(s)/den(s) * exp(-s*delay_s); "
                    "descending powers of s; backlash (play) after the servo",
        }


#: Servo on the bench test (the elevator servo type).
BENCH_SERVO = Servo("pos", (1394.0,), (1.0, 62.2, 1461.0), delay_s=0.012)

#: The four servos of the wind-tunnel model, by surface.
SERVOS = {
    "elevator": Servo("elevator", (1394.0,), (1.0, 62.2, 1461.0), delay_s=0.012),
    "aileron_in": Servo("aileron_in", (1380.0,), (1.0, 60.5, 1440.0), delay_s=0.010,
                        backlash_deg=0.25),
    # a faster servo with a zero near 16 Hz (stiffer output stage)
    "aileron_out": Servo("aileron_out", (14.0, 1394.0), (1.0, 64.0, 1480.0), delay_s=0.014,
                         backlash_deg=0.25),
    "gust_vane": Servo("gust_vane", (1394.0,), (1.0, 62.2, 1461.0), delay_s=0.008),
}


# -- sensors -------------------------------------------------------------

@dataclass(frozen=True)
class Sensor:
    """A transducer with its ADC: white noise, quantisation, offset and range."""

    name: str
    unit: str
    lsb: float
    noise_rms: float
    offset: float = 0.0
    range: tuple = (-np.inf, np.inf)
    description: str = ""

    def measure(self, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """What the logger records for the true signal ``x``."""
        y = x + self.offset + self.noise_rms * rng.standard_normal(x.shape)
        return self.quantize(y)

    def quantize(self, x: np.ndarray) -> np.ndarray:
        """Clip to the range and round to the ADC step (no noise)."""
        # + 0.0 turns the -0.0 of np.round into 0.0 so files do not show "-0"
        return self.lsb * np.round(np.clip(x, *self.range) / self.lsb) + 0.0

    def to_dict(self) -> dict:
        return {"unit": self.unit, "lsb": self.lsb, "noise_rms": self.noise_rms,
                "offset": self.offset, "range": [float(r) for r in self.range],
                "description": self.description}


_POT = dict(unit="deg", lsb=270.0 / 4096, noise_rms=0.04, range=(-135.0, 135.0),
            description="potentiometer on the surface, 12-bit ADC over 270 deg")
_G = 9.80665

#: Every sensor of the campaign, by channel name.
SENSORS = {
    "cmd": Sensor("cmd", "deg", lsb=0.09, noise_rms=0.0, range=(-45.0, 45.0),
                  description="servo command as sent: 1 us PWM steps over 1000-2000 us = +-45 deg"),
    "pos": Sensor("pos", **_POT),
    "elevator": Sensor("elevator", **_POT),
    "aileron_in": Sensor("aileron_in", **_POT),
    "aileron_out": Sensor("aileron_out", **_POT),
    "gust_vane": Sensor("gust_vane", **_POT),
    "pitch": Sensor("pitch", "deg", lsb=90.0 / 4096, noise_rms=0.02, range=(-45.0, 45.0),
                    description="Hall-effect angle sensor on the pitch pivot, 12-bit over +-45 deg"),
    "strain": Sensor("strain", "ustrain", lsb=0.1, noise_rms=0.5,
                     description="wing-root strain gauge bridge (micro-strain), 24-bit bridge ADC"),
    "acc_fwd": Sensor("acc_fwd", "m/s^2", lsb=16 * _G / 65536, noise_rms=0.015,
                      offset=_G + 0.021, range=(-8 * _G, 8 * _G),
                      description="MEMS accelerometer at the wing tip, 40 mm ahead of the pivot; "
                                  "+-8 g 16-bit; reads +1 g at rest plus its bias"),
    "acc_aft": Sensor("acc_aft", "m/s^2", lsb=16 * _G / 65536, noise_rms=0.015,
                      offset=_G - 0.034, range=(-8 * _G, 8 * _G),
                      description="MEMS accelerometer at the wing tip, 90 mm behind the pivot"),
    "laser": Sensor("laser", "mm", lsb=0.005, noise_rms=0.01, offset=47.3, range=(0.0, 100.0),
                    description="laser triangulation displacement sensor at 70% span, 60 mm "
                                "behind the pivot; 47.3 mm stand-off (DC offset)"),
    "force": Sensor("force", "N", lsb=0.002, noise_rms=0.02,
                    description="impact hammer load cell"),
    "acc_tip": Sensor("acc_tip", "m/s^2", lsb=1e-4, noise_rms=0.004,
                      description="piezo accelerometer at the wing tip (AC coupled)"),
}


# -- the aeroelastic plant -----------------------------------------------

@dataclass(frozen=True)
class AeroelasticArticle:
    """Modal aeroelastic model of the wind-tunnel article versus dynamic pressure.

    All defaults are the demo's truth; every number that shapes the model
    is a field so the whole parameter set is saved with the campaign.
    """

    q_max_pa: float = 450.0
    #: pitch (short-period-like) frequency wind-off and at q_frac 0.6 (Hz),
    #: uncoupled: the pitch stiffness is affine in q_frac
    pitch_freq0_hz: float = 0.30
    pitch_freq06_hz: float = 0.85
    #: pitch damping wind-off (pivot friction) and at q_frac 0.6, uncoupled;
    #: the damping coefficient is affine in q_frac
    pitch_zeta0: float = 0.03
    pitch_zeta06: float = 0.20
    #: first bending, uncoupled: f = f0 + df * q_frac; zeta = z0 + dz * q_frac
    bend1_freq0_hz: float = 1.42
    bend1_dfreq_hz: float = -0.06
    bend1_zeta0: float = 0.005
    bend1_dzeta: float = 0.035
    bend2_freq0_hz: float = 10.30
    bend2_dfreq_hz: float = -0.05
    bend2_zeta0: float = 0.010
    bend2_dzeta: float = 0.004
    #: aerodynamic pitch/bending coupling at q_frac 1: pitch acceleration per
    #: mm of first-bending deflection (deg/s^2/mm, A[q, eta1]) and bending
    #: acceleration per degree of pitch (mm/s^2/deg, A[eta1_dot, theta]) as a
    #: multiple of minus the first; both scale with q_frac
    coupling: float = 13.5
    coupling_ratio: float = 1.0
    #: static modal response per degree of each input at q_frac 0.6
    #: (rows theta [deg], eta1 [mm], eta2 [mm]; columns as INPUTS)
    static_gain06: tuple = (
        (-0.80, -0.08, -0.05, 0.35),
        (0.15, 0.30, 0.50, 0.80),
        (0.004, 0.060, -0.120, 0.010),
    )
    #: wind-off (inertial, surface mass imbalance) forcing as a fraction of the
    #: aerodynamic forcing at q_frac 1, per mode; the gust vane has none (it
    #: acts only through the flow)
    inertial_fraction: tuple = (0.005, 0.05, 0.30)
    #: sensor geometry: chordwise position (mm, + ahead of the pivot) and
    #: modal deflection of bending 1/2 at each displacement-type sensor
    acc_fwd_geometry: tuple = (40.0, 1.0, 1.0)
    acc_aft_geometry: tuple = (-90.0, 1.0, 0.85)
    laser_geometry: tuple = (-60.0, 0.55, -0.35)
    #: root strain per mm of tip deflection in bending 1 and 2 (the second
    #: mode's curvature at the root is much larger)
    strain_per_mm: tuple = (4.0, -25.0)

    STATES = ("theta", "q", "eta1", "eta1_dot", "eta2", "eta2_dot")
    INPUTS = ("elevator", "aileron_in", "aileron_out", "gust_vane")
    OUTPUTS = ("pitch", "strain", "acc_fwd", "acc_aft", "laser")

    #: highest q_frac the model is defined for (runs stay at q_frac <= 1;
    #: the truth follows the modes beyond, to the flutter onset)
    Q_LIMIT = 3.0

    def _check_q(self, q_frac: float) -> float:
        q = float(q_frac)
        if not 0.0 <= q <= self.Q_LIMIT:
            raise ParameterError(f"q_frac must be in [0, {self.Q_LIMIT:g}], got {q_frac!r}")
        return q

    def _pitch_omega(self, q: float) -> float:
        f0, f6 = self.pitch_freq0_hz, self.pitch_freq06_hz
        return 2 * np.pi * np.sqrt(f0 ** 2 + (f6 ** 2 - f0 ** 2) * q / 0.6)

    def uncoupled_modes(self, q_frac: float) -> list[Mode]:
        """The three modal blocks of ``A`` at ``q_frac`` without the coupling."""
        q = self._check_q(q_frac)
        # pitch damping coefficient: pivot friction + aerodynamic, affine in q
        w0, w6 = self._pitch_omega(0.0), self._pitch_omega(0.6)
        c0 = 2 * self.pitch_zeta0 * w0
        ca = (2 * self.pitch_zeta06 * w6 - c0) / 0.6
        wp = self._pitch_omega(q)
        return [
            Mode("pitch", wp / (2 * np.pi), (c0 + ca * q) / (2 * wp)),
            Mode("bending1", self.bend1_freq0_hz + self.bend1_dfreq_hz * q,
                 self.bend1_zeta0 + self.bend1_dzeta * q),
            Mode("bending2", self.bend2_freq0_hz + self.bend2_dfreq_hz * q,
                 self.bend2_zeta0 + self.bend2_dzeta * q),
        ]

    def state_matrix(self, q_frac: float) -> np.ndarray:
        """``A`` at ``q_frac``: the modal blocks plus the aerodynamic coupling."""
        q = self._check_q(q_frac)
        A = np.zeros((6, 6))
        for k, m in enumerate(self.uncoupled_modes(q)):
            A[2 * k:2 * k + 2, 2 * k:2 * k + 2] = _block(m)
        A[1, 2] = self.coupling * q
        A[3, 0] = -self.coupling * self.coupling_ratio * q
        return A

    def _eigen_tracked(self, q: float) -> np.ndarray:
        """Upper-half-plane eigenvalues at ``q``, in the order of the modes at
        wind-off (pitch, bending 1, bending 2), followed by continuity."""
        def upper(qq):
            lam = np.linalg.eigvals(self.state_matrix(qq))
            return lam[lam.imag > 0]

        lam0 = upper(0.0)
        names = [2 * np.pi * m.freq_hz for m in self.uncoupled_modes(0.0)]
        cur = lam0[[int(np.argmin(np.abs(lam0.imag - w))) for w in names]]
        steps = max(int(np.ceil(q / 0.01)), 1)
        for qq in np.linspace(0.0, q, steps + 1)[1:]:
            lam = upper(qq)
            # predicted from the last step; each mode takes its nearest eigenvalue
            order = []
            free = list(range(lam.size))
            for c in cur:
                k = min(free, key=lambda i: abs(lam[i] - c))
                free.remove(k)
                order.append(k)
            cur = lam[order]
        return cur

    def modes(self, q_frac: float) -> list[Mode]:
        """Pitch, first and second bending modes at ``q_frac``: the coupled
        eigenvalues of :meth:`state_matrix`, followed from wind-off by
        continuity (a negative ``zeta`` is an unstable mode: past the flutter
        onset)."""
        q = self._check_q(q_frac)
        lam = self._eigen_tracked(q)
        return [Mode(n, float(abs(l) / (2 * np.pi)), float(-l.real / abs(l)))
                for n, l in zip(("pitch", "bending1", "bending2"), lam)]

    def _growth(self, q: float) -> float:
        """Largest real part of the eigenvalues at ``q`` (1/s): > 0 is unstable."""
        return float(np.linalg.eigvals(self.state_matrix(q)).real.max())

    def flutter_onset(self, *, q_max: float | None = None) -> tuple[float, str]:
        """The lowest ``q_frac`` where a mode's damping crosses zero, and the mode.

        The first sign change of the largest eigenvalue real part on a 0.01
        grid, refined by Brent's method to 1e-10. Raises
        :class:`ParameterError` when every mode stays stable up to ``q_max``
        (default :attr:`Q_LIMIT`).
        """
        import scipy.optimize

        q_max = self.Q_LIMIT if q_max is None else float(q_max)
        grid = np.linspace(0.0, q_max, int(round(q_max / 0.01)) + 1)
        g = np.array([self._growth(q) for q in grid])
        up = np.flatnonzero(g >= 0)
        if not up.size:
            raise ParameterError(f"no flutter onset below q_frac {q_max:g}")
        k = int(up[0])
        if k == 0:
            raise ParameterError("the article is unstable wind-off")
        q = float(scipy.optimize.brentq(self._growth, grid[k - 1], grid[k], xtol=1e-10))
        mode = min(self.modes(min(q + 1e-6, q_max)), key=lambda m: m.zeta)
        return q, mode.name

    @classmethod
    def with_onset(cls, onset_q_frac: float, **fields) -> "AeroelasticArticle":
        """The article whose pitch/bending coupling puts the flutter onset at
        ``onset_q_frac`` (Brent's method on :attr:`coupling`)."""
        import dataclasses

        import scipy.optimize

        base = cls(**fields)

        def miss(c):
            art = dataclasses.replace(base, coupling=c)
            try:
                return art.flutter_onset()[0] - onset_q_frac
            except ParameterError:
                return cls.Q_LIMIT - onset_q_frac

        lo, hi = 1.0, 60.0        # weak coupling: late onset; strong: early
        if not (miss(lo) > 0 > miss(hi)):
            raise ParameterError(f"no coupling gives a flutter onset at q_frac {onset_q_frac:g}")
        c = scipy.optimize.brentq(miss, lo, hi, xtol=1e-9)
        return dataclasses.replace(base, coupling=float(c))

    def _forcing(self, q: float) -> np.ndarray:
        """Modal forcing per degree (3 modes x 4 inputs), on the rate states.

        Scaled so the static modal response at q_frac 0.6 is
        :attr:`static_gain06` (with the coupling), each column affine in q.
        """
        A6 = self.state_matrix(0.6)
        # x_static = -A^-1 B  =>  B = -A x_static, x_static on the displacement states
        x = np.zeros((6, 4))
        x[[0, 2, 4], :] = np.asarray(self.static_gain06)
        b6 = (-A6 @ x)[[1, 3, 5], :]
        frac = np.repeat(np.asarray(self.inertial_fraction, dtype=float)[:, None], 4, axis=1)
        frac[:, 3] = 0.0
        # forcing(q) = aero * (frac + q): inertial (wind-off) plus aerodynamic
        return b6 / (frac + 0.6) * (frac + q)

    def plant(self, q_frac: float) -> control.StateSpace:
        """State-space plant at ``q_frac``: surface deflections (deg) to sensors.

        Outputs are pitch (deg), root strain (ustrain), the two tip
        accelerations (m/s^2, dynamic part: gravity and bias are sensor
        offsets) and the laser displacement (mm, without its stand-off).
        """
        q = self._check_q(q_frac)
        A = self.state_matrix(q)
        B = np.zeros((6, 4))
        B[[1, 3, 5], :] = self._forcing(q)
        deg = np.pi / 180
        pos = [0, 2, 4]   # displacement states
        acc = [1, 3, 5]   # their derivatives are the accelerations
        C = np.zeros((5, 6))
        D = np.zeros((5, 4))
        C[0, 0] = 1.0
        C[1, 2], C[1, 4] = self.strain_per_mm
        for row, geo in ((2, self.acc_fwd_geometry), (3, self.acc_aft_geometry)):
            phi = 1e-3 * np.array([geo[0] * deg, geo[1], geo[2]])  # m per state unit
            C[row] = phi @ A[acc]
            D[row] = phi @ B[acc]
        x, p1, p2 = self.laser_geometry
        C[4, pos] = [x * deg, p1, p2]
        return control.ss(A, B, C, D, states=list(self.STATES),
                          inputs=list(self.INPUTS), outputs=list(self.OUTPUTS))

    def to_dict(self) -> dict:
        d = {k: (list(map(list, v)) if isinstance(v, tuple) and v and isinstance(v[0], tuple)
                 else list(v) if isinstance(v, tuple) else v)
             for k, v in self.__dict__.items()}
        d["states"] = list(self.STATES)
        d["inputs"] = list(self.INPUTS)
        d["outputs"] = list(self.OUTPUTS)
        return d


# -- the ground vibration test -------------------------------------------

#: Ground-vibration-test configurations: foam damper on/off, tip mass on/off.
CONFIGS = ("-Foam,-Tip", "+Foam,-Tip", "-Foam,+Tip", "+Foam,+Tip")


@dataclass(frozen=True)
class WingStructure:
    """The wing with the pitch pivot locked: two bending modes, physical units.

    Modal masses are normalised to a unit tip deflection; the bare wing
    reproduces the wind-off bending modes of :class:`AeroelasticArticle`.
    """

    modal_mass_kg: tuple = (0.60, 0.25)
    freq_hz: tuple = (1.42, 10.30)
    zeta: tuple = (0.005, 0.010)
    tip_mass_kg: float = 0.15
    #: damping the foam adds, as a damping ratio of the bare wing
    foam_zeta: tuple = (0.022, 0.012)
    #: modal deflection at the hammer point (mid-span) and at the tip accelerometer
    drive_shape: tuple = (0.35, -0.60)
    response_shape: tuple = (1.0, 1.0)
    names: tuple = ("bending1", "bending2")

    def _coefficients(self, config: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if config not in CONFIGS:
            raise ParameterError(
                f"unknown configuration {config!r}: expected one of {', '.join(CONFIGS)}"
            )
        m0 = np.asarray(self.modal_mass_kg)
        w0 = 2 * np.pi * np.asarray(self.freq_hz)
        k = m0 * w0 ** 2
        c = 2 * np.asarray(self.zeta) * m0 * w0
        if config.startswith("+Foam"):
            c = c + 2 * np.asarray(self.foam_zeta) * m0 * w0
        m = m0 + (self.tip_mass_kg * np.asarray(self.response_shape) ** 2
                  if config.endswith("+Tip") else 0.0)
        return m, c, k

    def modes(self, config: str) -> list[Mode]:
        m, c, k = self._coefficients(config)
        w = np.sqrt(k / m)
        return [Mode(n, wi / (2 * np.pi), ci / (2 * mi * wi))
                for n, wi, ci, mi in zip(self.names, w, c, m)]

    def system(self, config: str) -> control.StateSpace:
        """Hammer force (N) to tip acceleration (m/s^2)."""
        m, c, k = self._coefficients(config)
        A = np.zeros((4, 4))
        B = np.zeros((4, 1))
        for i in range(2):
            A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[0, 1], [-k[i] / m[i], -c[i] / m[i]]]
            B[2 * i + 1, 0] = self.drive_shape[i] / m[i]
        phi = np.asarray(self.response_shape)
        C = (phi @ A[[1, 3]])[None, :]
        D = (phi @ B[[1, 3]])[None, :]
        return control.ss(A, B, C, D, states=["eta1", "eta1_dot", "eta2", "eta2_dot"],
                          inputs=["force"], outputs=["acc_tip"])

    def to_dict(self) -> dict:
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in self.__dict__.items()}
