"""The sections of the configuration, each with the paper's defaults and its ranges.

What: one frozen dataclass per ``[section]`` of a config file (area, city, uav, slot,
radio, mission, fleet, scheduler, reward, td3, energy, sensing), every field with its
unit in its name and an allowed range (docs/design.md section 1). Why apart from
:class:`skytwin.config.Config`: a section is read by the layer it configures, the whole
config and its files by the commands.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from skytwin.config.checks import ConfigError, Validated
from skytwin.config.checks import ranged as _rng

BOUNDARY_MODES = ("veto", "clamp")
"""``uav.boundary``: cancel a move leaving the flight box (the paper) or keep it inside."""
FOOTPRINTS = ("cone", "disk")
"""``radio.footprint``: the horizontal radius of the sensing and communication footprints
drawn in the state and revealed by sensing: ``cone``, z tan(beta) (the cone's ground
footprint: ground points within the paper's range z / cos(beta) as a 3-D distance), or
``disk``, z / cos(beta) taken as a horizontal radius (as the paper's state section draws
the circles of radius d_sen and d_com). Service always uses the 3-D distance z / cos(beta_com)."""
FORMULA_MODELS = ("paper", "3gpp-uma-av", "3gpp-umi-av", "3gpp-rma-av")
"""The models that are a formula of distance, height and LoS: the paper's free space plus a
fixed LoS / NLoS excess, or a 3GPP TR 36.777 aerial-vehicle model (urban macro, urban
micro, rural macro; ``skytwin.radio.aerial``)."""
RADIO_MODELS = (*FORMULA_MODELS, "raytraced")
"""``radio.model``: a formula (:data:`FORMULA_MODELS`) or ``raytraced``, the path gain of
the city itself from Sionna RT's radio maps (``skytwin.radio.radiomap``)."""
LOS_MODELS = ("geometry", "probability")
"""``radio.los``: a link is LoS when its segment meets no building (the paper; the BS-UAV
link always LoS), or drawn each slot from the 3GPP model's LoS probability."""
ON_CRASH = ("stay", "end")
"""``uav.on_crash``: the UAV stays where it was and the episode goes on (the paper's
suite, as measured so far), or the crash ends the mission (the UAV is lost)."""


@dataclass(frozen=True)
class AreaConfig(Validated):
    """The mission area and the state grid."""

    size_x_m: float = _rng(1000.0, 0.0, 1e5, lo_open=True)
    """Extent of the area along x [m]; x lies in [0, size_x_m]."""
    size_y_m: float = _rng(1000.0, 0.0, 1e5, lo_open=True)
    """Extent of the area along y [m]; y lies in [0, size_y_m]."""
    height_m: float = _rng(150.0, 0.0, 1e4, lo_open=True)
    """Height of the area [m]; also the scale of building heights in S2."""
    grid_m: int = _rng(100, 1, 2000)
    """Number of state-grid cells along x (m); cells are indexed [ix, iy]."""
    grid_n: int = _rng(100, 1, 2000)
    """Number of state-grid cells along y (n)."""

    @property
    def cell_x_m(self) -> float:
        """Cell size along x [m]."""
        return self.size_x_m / self.grid_m

    @property
    def cell_y_m(self) -> float:
        """Cell size along y [m]."""
        return self.size_y_m / self.grid_n


@dataclass(frozen=True)
class CityConfig(Validated):
    """Random city generation (docs/design.md section 2)."""

    n_buildings: int = _rng(8, 0, 5000)
    """Number of buildings; ignored when obstacle_ratio is set."""
    obstacle_ratio: float | None = _rng(None, 0.0, 0.2)
    """Target total building volume / area volume; None means use n_buildings. At most
    0.2: with the default footprints (40-100 m) and gaps (20 m) the generator packs
    about 0.22 at most (measured: 0.2256 and 0.2293 where 0.25 and 0.3 were asked)."""
    side_min_m: float = _rng(40.0, 0.0, 1e4, lo_open=True)
    """Smallest footprint side [m] (each side drawn independently, uniform)."""
    side_max_m: float = _rng(100.0, 0.0, 1e4, lo_open=True)
    """Largest footprint side [m]."""
    height_scale_m: float = _rng(100.0, 0.0, 1e4, lo_open=True)
    """Rayleigh scale of building heights [m]."""
    height_min_m: float = _rng(40.0, 0.0, 1e4)
    """Heights below this are re-drawn [m]."""
    height_max_m: float = _rng(150.0, 0.0, 1e4, lo_open=True)
    """Heights above this are re-drawn [m]."""
    gap_m: float = _rng(20.0, 0.0, 1e4)
    """Least distance between two footprints [m]."""
    start_clearance_m: float = _rng(60.0, 0.0, 1e4)
    """No footprint within this horizontal distance of the UAV start [m]."""
    gu_building_clearance_m: float = _rng(5.0, 0.0, 1e4)
    """Least distance of a GU from any footprint [m]."""
    gu_edge_clearance_m: float = _rng(10.0, 0.0, 1e4)
    """Least distance of a GU from the area edge [m]."""
    max_attempts: int = _rng(20000, 1, 10**8)
    """Rejection-sampling attempts before generation fails with an error."""

    def _check(self) -> None:
        if self.side_min_m > self.side_max_m:
            raise ConfigError(
                f"CityConfig.side_min_m = {self.side_min_m} exceeds side_max_m = "
                f"{self.side_max_m}; allowed side_min_m <= side_max_m"
            )
        if self.height_min_m >= self.height_max_m:
            raise ConfigError(
                f"CityConfig.height_min_m = {self.height_min_m} must be below height_max_m "
                f"= {self.height_max_m}"
            )


@dataclass(frozen=True)
class UavConfig(Validated):
    """UAV start, altitude band, speed and safety clearance."""

    start_m: tuple[float, float, float] = _rng((10.0, 10.0, 20.0), 0.0, 1e5)
    """Launch position (x, y, z) [m], beside the BS in the lower-left corner."""
    z_min_m: float = _rng(10.0, 0.0, 1e4)
    """Lowest allowed altitude [m]."""
    z_max_m: float = _rng(140.0, 0.0, 1e4, lo_open=True)
    """Highest allowed altitude [m]."""
    v_max_mps: float = _rng(40.0, 0.0, 1e3, lo_open=True)
    """Maximum speed [m/s]."""
    clearance_m: float = _rng(5.0, 0.0, 1e3)
    """Safety margin around obstacles [m]: a move passing closer is unsafe."""
    boundary: str = "veto"
    """What a move leaving the flight box does: ``veto`` (the paper: the shield cancels
    it) or ``clamp`` (it is kept inside the box, see ``skytwin.world.kinematics``)."""
    on_crash: str = "stay"
    """What a crash into a building does: ``stay`` (the UAV stops where it was and the
    episode goes on; the ``paper`` suite) or ``end`` (the mission ends: the UAV is lost)."""
    battery_wh: float | None = _rng(None, 0.0, 1e5, lo_open=True)
    """Battery capacity [Wh]; None: no battery (the ``paper`` suite). With one, a mission
    whose energy (``skytwin.energy``) passes the usable part ends "out of energy"."""
    battery_reserve_fraction: float = _rng(0.2, 0.0, 0.99)
    """Share of ``battery_wh`` kept in reserve (to land); the mission may spend the rest."""

    def _check(self) -> None:
        if self.on_crash not in ON_CRASH:
            raise ConfigError(
                f"UavConfig.on_crash = {self.on_crash!r} is unknown; allowed: {', '.join(ON_CRASH)}"
            )
        if self.boundary not in BOUNDARY_MODES:
            raise ConfigError(
                f"UavConfig.boundary = {self.boundary!r} is unknown; allowed: "
                f"{', '.join(BOUNDARY_MODES)}"
            )
        if self.z_min_m >= self.z_max_m:
            raise ConfigError(
                f"UavConfig.z_min_m = {self.z_min_m} must be below z_max_m = {self.z_max_m}"
            )
        if len(self.start_m) != 3:
            raise ConfigError(f"UavConfig.start_m = {self.start_m!r} must have 3 entries")
        if not self.z_min_m <= self.start_m[2] <= self.z_max_m:
            raise ConfigError(
                f"UavConfig.start_m z = {self.start_m[2]} outside [z_min_m, z_max_m] = "
                f"[{self.z_min_m}, {self.z_max_m}]"
            )


@dataclass(frozen=True)
class SlotConfig(Validated):
    """The slot protocol: BS-UAV, UAV-GU and UAV-BS sub-slots, and the episode limit."""

    delta1_s: float = _rng(0.5, 0.0, 100.0, lo_open=True)
    """BS-UAV sub-slot [s]."""
    delta2_s: float = _rng(0.5, 0.0, 100.0, lo_open=True)
    """UAV-GU sub-slot [s]; data per slot is rate * delta2_s."""
    delta3_s: float = _rng(0.2, 0.0, 100.0)
    """UAV-BS (sensing upload) sub-slot [s]."""
    max_slots: int = _rng(500, 1, 10**7)
    """Episode limit T [slots]."""

    @property
    def slot_s(self) -> float:
        """Slot length delta_s = delta1 + delta2 + delta3 [s] (1.2 s by default)."""
        return self.delta1_s + self.delta2_s + self.delta3_s


@dataclass(frozen=True)
class RadioConfig(Validated):
    """Link budget, antenna cones and fading (docs/design.md section 1)."""

    p_bs_dbm: float = _rng(40.0, -100.0, 100.0)
    """BS transmit power [dBm]."""
    p_uav_dbm: float = _rng(10.0, -100.0, 100.0)
    """UAV transmit power [dBm]."""
    bandwidth_hz: float = _rng(10e6, 0.0, 1e12, lo_open=True)
    """Bandwidth B [Hz]."""
    carrier_hz: float = _rng(2e9, 0.0, 1e13, lo_open=True)
    """Carrier frequency f_c [Hz]."""
    noise_dbm: float = _rng(-75.0, -300.0, 100.0)
    """Noise power N_0 over the band [dBm]."""
    beta_sen_rad: float = _rng(math.pi / 6, 0.0, math.pi / 2 - 1e-6, lo_open=True)
    """Half-angle of the sensing cone [rad]."""
    beta_com_rad: float = _rng(math.pi / 4, 0.0, math.pi / 2 - 1e-6, lo_open=True)
    """Half-angle of the communication cone [rad]."""
    gamma_los_db: float = _rng(0.1, 0.0, 200.0)
    """Excess loss of a LoS link over free space [dB]."""
    gamma_nlos_db: float = _rng(21.0, 0.0, 200.0)
    """Excess loss of an NLoS link over free space [dB]."""
    rician_k_db: float = _rng(15.0, -50.0, 100.0)
    """Rician K-factor of LoS links [dB]."""
    fading: bool = True
    """Draw small-scale fading each slot; False gives the mean-power (no-fading) channel."""
    bs_m: tuple[float, float, float] = _rng((0.0, 0.0, 25.0), 0.0, 1e5)
    """BS antenna position (x, y, z) [m]; the BS-UAV link is always LoS."""
    footprint: str = "cone"
    """Which reading of the footprints' radius (:data:`FOOTPRINTS`): ``cone`` (z tan(beta),
    the default) or ``disk`` (z / cos(beta), horizontal)."""
    model: str = "paper"
    """The path loss (:data:`RADIO_MODELS`): ``paper`` (free space + gamma_LoS / gamma_NLoS),
    a 3GPP aerial model, whose loss replaces the free space and the gammas, or
    ``raytraced`` (the city's ray-traced path gain, read from a radio map)."""
    map_cell_m: float = _rng(10.0, 1.0, 1000.0)
    """``raytraced``: the radio map's cell edge [m] (the gain is the cell's)."""
    map_layer_m: float = _rng(10.0, 1.0, 1000.0)
    """``raytraced``: the altitude between the map's layers [m], from the band's floor up
    (linear in power between two layers)."""
    map_samples: int = _rng(1_000_000, 1_000, 10**9)
    """``raytraced``: rays Sionna RT shoots per GU for a layer (a GU's links are short and
    steep: the cone keeps them within z / cos(beta_com))."""
    map_bs_samples: int = _rng(10_000_000, 1_000, 10**10)
    """``raytraced``: rays per layer for the BS, whose links run far and flat (fewer rays
    reach a far cell; one BS map serves every GU draw of a city)."""
    map_depth: int = _rng(2, 0, 6)
    """``raytraced``: the ray tracer's interactions per path (reflections, diffraction)."""
    los: str = "geometry"
    """Where a link's LoS comes from (:data:`LOS_MODELS`); ``probability`` needs a 3GPP
    model."""

    def _check(self) -> None:
        for name, allowed in (
            ("footprint", FOOTPRINTS),
            ("model", RADIO_MODELS),
            ("los", LOS_MODELS),
        ):
            if getattr(self, name) not in allowed:
                raise ConfigError(
                    f"radio.{name} = {getattr(self, name)!r} is unknown; allowed: "
                    f"{', '.join(allowed)}"
                )
        if self.los == "probability" and self.model not in FORMULA_MODELS[1:]:
            raise ConfigError(
                "radio.los = 'probability' needs a 3GPP model's LoS probability; set "
                f"radio.model to one of {', '.join(FORMULA_MODELS[1:])}, or radio.los = "
                f"'geometry' (radio.model is {self.model!r})"
            )


@dataclass(frozen=True)
class MissionConfig(Validated):
    """The users and their demand."""

    n_users: int = _rng(10, 1, 1000)
    """Number of ground users K."""
    data_mbit: float = _rng(10.0, 0.0, 1e6, lo_open=True)
    """Data Lambda_k each GU needs [Mbit]."""
    seed_block: int = _rng(0, 0, 999)
    """The block of scenario seeds the evaluation, mission and validation cities come from
    (``skytwin.seeds``): 0 for the ``paper`` suite, a block of its own for every other
    suite, so no two suites share a held-out city."""


@dataclass(frozen=True)
class FleetConfig(Validated):
    """A fleet of UAVs sharing one twin (docs/design.md section 9); 1 UAV = the paper."""

    n_uavs: int = _rng(1, 1, 16)
    """Number of UAVs N; with 1 everything is the single-UAV model."""
    shared_twin: bool = True
    """One twin map fed by every UAV's sensing (False: each UAV keeps its own map)."""
    separation_m: float | None = _rng(None, 0.0, 1e4)
    """Least distance between two UAVs the shield keeps [m]; None: 2 x uav.clearance_m."""
    start_spacing_m: float = _rng(12.0, 0.0, 1e3, lo_open=True)
    """UAV k starts at uav.start_m + (k * spacing, 0, 0) [m]."""
    crash_distance_m: float = _rng(1.0, 0.0, 1e3, lo_open=True)
    """Two UAVs closer than this during a slot collide [m]."""

    def _check(self) -> None:
        if not isinstance(self.shared_twin, bool):
            raise ConfigError(f"FleetConfig.shared_twin = {self.shared_twin!r} must be a bool")


@dataclass(frozen=True)
class SchedulerConfig(Validated):
    """User scheduling (docs/design.md section 4); the paper's Algorithm 1 settings."""

    method: str = "adaptive-sa"
    """Solver name: adaptive-sa, classic-sa, random, greedy, exact (each optionally +ls)."""
    t0: float = _rng(2000.0, 0.0, 1e12, lo_open=True)
    """Initial temperature T0."""
    cooling: float = _rng(0.998, 0.0, 1.0, lo_open=True)
    """Cooling rate C_r per iteration."""
    iterations: int = _rng(4000, 0, 10**8)
    """Iterations I_max."""
    op_bias: tuple[float, float, float] = _rng((3.0, 2.0, 1.0), 0.0, 1e6, lo_open=True)
    """beta_o for swap, insert-move, reverse."""
    op_sensitivity: tuple[float, float, float] = _rng((1.0, 1.1, 1.2), -1e3, 1e3)
    """alpha_o for swap, insert-move, reverse."""


@dataclass(frozen=True)
class RewardConfig(Validated):
    """APF and reward weights (paper section V, docs/design.md section 3)."""

    apf_range_m: float = _rng(50.0, 0.0, 1e4, lo_open=True)
    """APF distance threshold J_dp [m]."""
    w1: float = _rng(100.0, 0.0, 1e6)
    """Collision (averted or crash) penalty."""
    w2: float = _rng(3.0, 0.0, 1e6)
    """Low-speed penalty."""
    j_vr: float = _rng(0.6, 0.0, 1.0, lo_open=True)
    """Low-speed threshold as a fraction of v_max."""
    w3: float = _rng(0.01, 0.0, 1e6)
    """Time penalty per slot index."""
    w4: float = _rng(2.0, 0.0, 1e6)
    """Service reward per Mbit/s of R_uk."""
    b4: float = _rng(1.0, 0.0, 1e6)
    """Service reward bias."""
    w51: float = _rng(3.0, 0.0, 1e6)
    """Distance reward weight outside the +-J_dr band."""
    w52: float = _rng(1.0, 0.0, 1e6)
    """Distance reward weight inside the band."""
    j_dr_m: float = _rng(20.0, 0.0, 1e4)
    """Distance reward band J_dr [m]."""
    w6: float = _rng(0.5, 0.0, 1e6)
    """Exploration reward per newly covered cell."""
    w7: float = _rng(500.0, 0.0, 1e9)
    """Completion reward."""


@dataclass(frozen=True)
class TD3Config(Validated):
    """TD3/DDPG hyper-parameters (paper values plus standard TD3 ones)."""

    lr: float = _rng(1e-4, 0.0, 1.0, lo_open=True)
    """Adam learning rate (actor and critic)."""
    buffer_size: int = _rng(300_000, 1, 10**9)
    """Replay buffer capacity [transitions]."""
    batch_size: int = _rng(256, 1, 10**6)
    """Mini-batch size M_b."""
    gamma: float = _rng(0.99, 0.0, 1.0)
    """Discount factor."""
    policy_delay: int = _rng(2, 1, 1000)
    """Critic updates per actor (and target) update d_e."""
    tau: float = _rng(0.005, 0.0, 1.0, lo_open=True)
    """Soft target update rate."""
    exploration_noise: float = _rng(0.1, 0.0, 10.0)
    """Std of Gaussian exploration noise, in [-1, 1] action units."""
    target_noise: float = _rng(0.2, 0.0, 10.0)
    """Std of target policy smoothing noise; 0 disables smoothing."""
    target_noise_clip: float = _rng(0.5, 0.0, 10.0)
    """Clip of the smoothing noise."""
    n_critics: int = _rng(2, 1, 2)
    """2 for TD3's clipped double Q, 1 for DDPG."""
    learning_starts: int = _rng(5000, 0, 10**9)
    """Uniform-random steps before learning starts."""
    bc_alpha: float = _rng(0.0, 0.0, 1e6)
    """TD3+BC's alpha (Fujimoto and Gu, NeurIPS 2021): the actor maximises
    alpha Q / mean|Q| - (pi(s) - a)^2 over the batch's actions a; 0 is plain TD3. A run with
    a teacher uses ``TEACHER_BC_ALPHA`` (2.5, the paper's value) when this is 0."""
    clone_updates: int = _rng(3000, 0, 10**7)
    """With a teacher (``skytwin.learning.learner.Learner``): when learning starts, this many
    mini-batch steps fit the actor to the teacher's actions in the buffer, then as many
    critic-only updates evaluate it, before the usual TD3 updates; unused without one."""


@dataclass(frozen=True)
class EnergyConfig(Validated):
    """The rotary-wing power model (``skytwin.energy``; docs/design.md section 12).

    Defaults: Zeng, Xu, Zhang, "Energy minimization for wireless communication with
    rotary-wing UAV", IEEE Trans. Wireless Commun., 2019, Table I (P0 = 79.86 W,
    Pi = 88.63 W, hover 168.5 W).
    """

    weight_n: float = _rng(20.0, 0.0, 1e5, lo_open=True)
    """Aircraft weight W [N]."""
    air_density_kgpm3: float = _rng(1.225, 0.0, 10.0, lo_open=True)
    """Air density rho [kg/m^3]."""
    rotor_radius_m: float = _rng(0.4, 0.0, 10.0, lo_open=True)
    """Rotor radius R [m]."""
    rotor_disc_area_m2: float = _rng(0.503, 0.0, 100.0, lo_open=True)
    """Rotor disc area A [m^2] (pi R^2)."""
    blade_angular_velocity_radps: float = _rng(300.0, 0.0, 1e4, lo_open=True)
    """Blade angular velocity Omega [rad/s]."""
    tip_speed_mps: float = _rng(120.0, 0.0, 1e3, lo_open=True)
    """Rotor blade tip speed U_tip [m/s] (Omega R)."""
    rotor_solidity: float = _rng(0.05, 0.0, 1.0, lo_open=True)
    """Rotor solidity s: blade area over disc area."""
    fuselage_drag_ratio: float = _rng(0.6, 0.0, 10.0)
    """Fuselage drag ratio d0."""
    induced_power_correction: float = _rng(0.1, 0.0, 10.0)
    """Incremental correction factor to induced power k."""
    mean_induced_velocity_mps: float = _rng(4.03, 0.0, 100.0, lo_open=True)
    """Mean rotor induced velocity in hover v0 [m/s] (sqrt(W / (2 rho A)))."""
    profile_drag_coefficient: float = _rng(0.012, 0.0, 1.0)
    """Profile drag coefficient delta."""
    comm_power_w: float = _rng(1.01, 0.0, 1e4)
    """Communication power drawn in every slot [W]: the UAV's transmit power 10 dBm
    (0.01 W, ``radio.p_uav_dbm``) plus 1 W of radio circuit power (our assumption; the
    paper gives none). Under 1 % of the propulsion power: kept so that a study can
    raise it."""


SENSING_MODELS = ("none", "isac")


@dataclass(frozen=True)
class SensingConfig(Validated):
    """The ISAC echoes the twin is built from (docs/design.md section 11).

    ``model = "none"``: perfect sensing, every footprint cell revealed with its true
    height (the paper; bit for bit the model before this section existed). ``"isac"``:
    per slot and footprint cell a detection with probability ``detection_probability``
    (occupied cells) or a false alarm with ``false_alarm_probability`` (free ones), with
    Gaussian height and position errors, fused by an occupancy twin
    (``skytwin.twin.occupancy``). Defaults: 3GPP TS 22.137 (Rel-19) sensing service
    categories quote missed detection 1-5 %, false alarm 2-5 % and horizontal accuracy
    1-10 m for UAV and object sensing; the defaults sit inside those ranges.
    """

    model: str = "none"
    """``none`` (perfect twin) or ``isac`` (noisy echoes, occupancy twin)."""
    detection_probability: float = _rng(0.95, 0.0, 1.0, lo_open=True)
    """P_D: an occupied cell in the footprint is detected in a slot (missed: 5 %)."""
    false_alarm_probability: float = _rng(0.03, 0.0, 1.0)
    """P_FA: a free cell in the footprint raises a detection in a slot."""
    height_error_m: float = _rng(2.0, 0.0, 100.0)
    """Standard deviation of a detection's height [m]."""
    position_error_m: float = _rng(1.0, 0.0, 100.0)
    """Standard deviation of a detection's position, per horizontal axis [m]."""
    error_growth_per_100m: float = _rng(0.0, 0.0, 10.0)
    """Both deviations grow by 1 + g * slant range / 100 m (0: constant)."""
    occupied_probability: float = _rng(0.5, 0.0, 1.0, lo_open=True)
    """A cell is occupied above this probability (log-odds threshold)."""
    free_probability: float = _rng(0.1, 0.0, 1.0)
    """A cell is free below this probability; in between it is uncertain."""
    clamp_min_probability: float = _rng(0.01, 0.0, 0.5, lo_open=True)
    """The log-odds never fall below this probability (OctoMap's clamping)."""
    clamp_max_probability: float = _rng(0.999, 0.5, 1.0)
    """The log-odds never rise above this probability."""
    neighbour_support: bool = True
    """Hold a cell looked at twice or more occupied only with its own 3 detections or an
    occupied 8-neighbour with 2 (buildings span several cells, false alarms are single
    cells; a cell looked at once keeps its detection); off without false alarms
    (``false_alarm_probability = 0``: every detection is certain)."""

    @property
    def exact(self) -> bool:
        """True for the perfect sensor (``model = "none"``).

        The twin then holds the true city wherever it has looked. Outside this module
        nothing reads the model's name: ``skytwin.twin.occupancy.make_twin`` builds the
        twin class for it, and the class answers for itself (``TwinMap.exact``).
        """
        return self.model == "none"

    def _check(self) -> None:
        if self.model not in SENSING_MODELS:
            raise ConfigError(
                f"sensing.model = {self.model!r} is unknown; allowed {SENSING_MODELS}"
            )
        if self.false_alarm_probability >= self.detection_probability:
            raise ConfigError(
                f"sensing.false_alarm_probability = {self.false_alarm_probability} must be below "
                f"sensing.detection_probability = {self.detection_probability}"
            )
        if not self.free_probability < self.occupied_probability < self.clamp_max_probability:
            raise ConfigError(
                "sensing: need free_probability < occupied_probability < clamp_max_probability, "
                f"got {self.free_probability}, {self.occupied_probability}, "
                f"{self.clamp_max_probability}"
            )
        if not self.clamp_min_probability < self.free_probability:
            raise ConfigError(
                f"sensing.clamp_min_probability = {self.clamp_min_probability} must be below "
                f"sensing.free_probability = {self.free_probability}"
            )
