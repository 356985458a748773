"""The free-fall Diagram: detector plant + capsule gravity + EP violation + Earth's gravity gradient + sensor
(paper "Detector Dynamics", Figures 10-12).

Lean force path (default)::

    plant state ─┬► DetectorForces (springs, capsule gravity, tidal field, EP force) ─► plant generalized force
                 └► CapacitiveSensor ─► gap_changes, capacitances, bridge, measured_displacement, …
    capsule pose ──► MultipoleGravity ─► gravity_per_order (diagnostics)

Reference force path (``force_path="reference"``, Drake's bushings in the plant)::

    capsule pose ──► MultipoleGravity ─┐          (added by add_capsule_gravity)
    plant body_poses ─┬────────────────┤
                      ├► EarthGravityGradient ─┤► ExternallyAppliedSpatialForceMultiplexer ─► plant
    EpViolation ──────┼────────────────┘
    plant state ──────┴► CapacitiveSensor ─► gap_changes, capacitances, bridge, measured_displacement,
                                             differential_acceleration

Frames: W falls freely with the detector (no uniform g); at release C is aligned with W (Cx = Wx
horizontal spin axis, Cz = Wz up) and the package CM is at Wo (:func:`eptest_drake.systems.plant.release_state`).
The capsule K starts with R_WK = I (its axis Kz vertical) and is placed so that Wo — the detector at release —
sits at ``gravity.p_KB_K_m`` in K (the paper's worst location, 0.5 m below the equator and 0.1 m off axis).  The
capsule stays at rest relative to W during the fall (the paper's case) unless ``simulation.capsule_motion``
moves it (:mod:`eptest_drake.capsule.motion`): a constant acceleration (``simulation.capsule_accel_W_m_s2``)
and a release velocity go through a CapsulePoseSource, a table or ballistic drift or a slow rotation through a
TrajectorySource (:mod:`eptest_drake.systems.capsule_motion_source`); the lattice centres the detector will
cross are then computed in one batch before the fall (:meth:`eptest_drake.capsule.field.CapsuleField.prefetch`).

Gravity integrals of the bodies: A and B are their shapes ``detector.A.shape``/``detector.B.shape``
(:func:`eptest_drake.shapes.body_from_config`) with the bodies' own mass and CM offset (``detector.A/B.mass_kg``,
``p_BoBcm_B_m``, stated once): gravity and inertia describe the same mass distribution at orders 0 and 1; the
plant's moments of inertia are the paper's numerical case, which the configuration states differ from the
shapes' (``detector.A.inertia_differs_from_shape``).
C is a uniform solid ellipsoid with C's mass, CM and principal inertia (all orders in closed form).  The
gravity bodies' mass and CM are checked against the plant's when the Diagram is built.

Every connection uses the systems' port accessors (``get_<name>_input_port()``/``get_<name>_output_port()``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Dict, Optional

import numpy as np
from pydrake.math import RigidTransform
from pydrake.multibody.plant import ExternallyAppliedSpatialForceMultiplexer
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

from eptest_drake.capsule import capsule_lumps
from eptest_drake.capsule.field import CapsuleField
from eptest_drake.capsule.motion import capsule_motion, detector_path
from eptest_drake.config import Config, ConfigError
from eptest_drake.model.noise import accelerometer_omega0_sq, instrument_config
from eptest_drake.shapes import body_from_config, sphere, stretched

from .capacitive_sensor import CapacitiveSensor, readout_noise
from .capsule_gravity import add_capsule_gravity
from .capsule_motion_source import capsule_pose_trajectory
from .case_force import add_case_force
from .detector_forces import DetectorForces, detector_forces_layout, spring_laws, tidal_bodies
from .earth_gradient import EarthGravityGradient, second_moments_about_origin
from .ep_violation import EpViolation, local_gravity
from .instrument_noise import add_thermal_force
from .multipole_gravity import GravityBody
from .plant import build_detector_plant, release_state
from .release_equilibrium import equilibrate_proof_masses

__all__ = ["FallDiagram", "build_fall_diagram", "gravity_bodies", "ellipsoid_integrals", "equilibrate_proof_masses",
           "OUTPUT_PORTS", "FORCE_PATHS"]

#: How the Diagram applies its forces: ``"lean"`` (one DetectorForces system: the springs from the joint
#: coordinates and every source, as generalized forces) or ``"reference"`` (Drake's bushings in the plant and one
#: system per source through a spatial-force multiplexer).
FORCE_PATHS = ("lean", "reference")

#: Diagram output ports (name → source).
OUTPUT_PORTS = ("gap_changes", "capacitances", "bridge", "measured_displacement", "differential_acceleration",
                "plant_state", "gravity_per_order", "body_poses")


def ellipsoid_integrals(mass_kg: float, p_BoBcm_B, inertia_principal, order: int):
    """Inertia integrals about Bo (in B) of a uniform solid ellipsoid with the given mass, CM offset and central
    principal moments (Ix, Iy, Iz) along B's axes: semi-axes a_i = √(5 S_ii / m), S = ½ tr(I) 1 − I.

    ``mass_kg`` m; ``p_BoBcm_B`` (3,) [m] the ellipsoid's centre from Bo; ``inertia_principal`` (3,) [kg m²];
    ``order``: highest order of the integrals.  Returns an :class:`~eptest_drake.model.inertia.InertiaIntegrals`
    (J[p,q,r] [kg m^(p+q+r)]): the unit ball of density m/(a_x a_y a_z), stretched by the semi-axes, then
    translated to the CM.  :class:`~eptest_drake.config.ConfigError` if the moments violate the triangle
    inequality (no ellipsoid has them).

    Source: textbook uniform solid ellipsoid (I_x = m (b² + c²)/5 and cyclic, so S_ii = ∫x_i² dm = m a_i²/5;
    about its centre ∫x⁴ dm = 3 m a⁴/35, ∫x²y² dm = m a² b²/35); higher orders exact by the change of
    variables of :func:`eptest_drake.shapes.stretched`.
    Tested in: tests/test_systems_diagram.py::test_ellipsoid_integrals_against_the_textbook_ellipsoid
    """
    I = np.asarray(inertia_principal, float)
    S = 0.5 * I.sum() - I
    if np.any(S <= 0):
        raise ConfigError(f"detector inertia {I.tolist()}: no ellipsoid has these moments (need Ix < Iy + Iz ...)")
    a = np.sqrt(5.0 * S / mass_kg)
    unit = sphere(mass_kg / float(np.prod(a)), 1.0, order)
    J = stretched(unit, a)
    return J.translated(np.asarray(p_BoBcm_B, float))


def gravity_bodies(cfg: Config, order: int) -> Dict[str, object]:
    """The gravity inertia integrals (to ``order``) of A, B and C about their plant body origins, in their body
    frames, as used in the Diagram (see the module docstring).  Returns ``{"A": J, "B": J, "C": J}``
    (:class:`~eptest_drake.model.inertia.InertiaIntegrals`, J[p,q,r] = ∫x^p y^q z^r dm about Bo in B).

    Source: the paper's "Gravitational Model" (the bodies enter the mutual potential through their inertia
    integrals); A and B from their shapes (:func:`eptest_drake.shapes.body_from_config`), C from
    :func:`ellipsoid_integrals`.
    Tested in: tests/test_systems_diagram.py::test_gravity_bodies_have_the_plant_bodies_mass_and_cm,
    tests/test_systems_gravity.py::test_diagram_gravity_matches_standalone_engine_at_the_same_pose
    """
    out = {}
    for name in ("A", "B"):
        rb = getattr(cfg.detector, name)
        # one description per body: the shape has the body's own mass and CM.  Its integrals are built centred
        # and placed at the body's CM; their mass is the stated one to rounding (the dumbbell's integrates to
        # 1 - 2e-16 of it) and is made exact, while a real mismatch is an error, never a silent rescale.
        J = body_from_config(rb.proof_mass(centred=True), order, name=f"detector.{name}.shape")
        if abs(J.mass - rb.mass_kg) > 1e-12 * rb.mass_kg or np.abs(J.com).max() > 1e-12:
            raise ValueError(f"detector.{name}.shape: its mass {J.mass!r} kg and CM {J.com.tolist()} m differ from "
                             f"the body's {rb.mass_kg!r} kg and its centred origin")
        J = J.scaled_density(float(rb.mass_kg) / J.mass)
        J = J.translated(np.asarray(rb.p_BoBcm_B_m, float) - J.com)
        out[name] = J
    C = cfg.detector.C
    out["C"] = ellipsoid_integrals(C.mass_kg, C.p_BoBcm_B_m, C.inertia_kg_m2, order)
    return out


@dataclass
class FallDiagram:
    """The built free-fall Diagram and handles into it.

    ``diagram``: the Drake Diagram (float); ``detector``: the :class:`~eptest_drake.systems.plant.DetectorPlant`
    (``.plant`` is the MultibodyPlant in the Diagram); ``forces``: the DetectorForces system that applies every
    force of the lean path (None for ``force_path="reference"``); ``gravity``: the MultipoleGravity (the
    reference path's capsule force, the lean path's per-order diagnostics); ``ep``: the system holding η
    (DetectorForces, or EpViolation for the reference path); ``earth``: EarthGravityGradient (reference path
    only); ``sensor``, ``capsule_source``: the LeafSystems (``gravity``/``earth``/``capsule_source`` are None when
    switched off); ``force_path``: ``"lean"`` or ``"reference"``;
    ``outputs``: Diagram output-port names → their OutputPort; ``g_local``: local gravity at the release
    altitude [m/s²]; ``omega0_sq``: the sensor's ω0² [1/s²]; ``static_compliance``: the electrode reading per
    unit acceleration along Cy for A and B [s²]; ``electrodes``: p_PoE_P for A, B [m];
    ``gravity_integrals``: the bodies' InertiaIntegrals; ``cfg``: the configuration it was built from.
    """
    diagram: object
    detector: object
    gravity: Optional[object]
    ep: object
    earth: Optional[object]
    sensor: object
    capsule_source: Optional[object]
    outputs: Dict[str, object]
    g_local: float
    omega0_sq: float
    static_compliance: Dict[str, float]
    electrodes: Dict[str, np.ndarray]
    gravity_integrals: Dict[str, object]
    cfg: Config
    body_indices: Dict[str, object] = field(default_factory=dict)
    forces: Optional[object] = None
    force_path: str = "reference"

    @property
    def plant(self):
        return self.detector.plant

    def plant_context(self, root_context):
        """The plant's sub-context of a Diagram context."""
        return self.plant.GetMyContextFromRoot(root_context)

    def release_context(self, *, springs: Optional[str] = None, eta: Optional[float] = None, context=None,
                        release=None):
        """A Diagram context holding the release state.

        The plant state is :func:`~eptest_drake.systems.plant.release_state` for ``release`` (default
        ``cfg.release``: spin 2π·0.3 rad/s about Cx, angular-rate error ω_y = 1e-2 rad/s in C, zero nutation,
        package CM at Wo at rest); ``springs`` (default ``cfg.simulation.release_springs``): ``"relaxed"`` keeps
        the proof masses at their rest pose in C (springs unstretched, the paper's case) and ``"equilibrium"``
        moves them to their quasi-static equilibrium (:func:`equilibrate_proof_masses`).  ``eta`` overrides the
        EP violation held in the context (default ``cfg.simulation.eta``).  ``context``: a Diagram context to
        fill (default: a new one); time is set to 0.  Returns the Diagram context.

        Source: paper "Numerical cases" (the initial conditions at release).
        Tested in: tests/test_systems_diagram.py::test_release_state_package_cm_at_rest_at_origin,
        tests/test_systems_diagram.py::test_equilibrium_release_zero_relative_acceleration_and_closed_form_rocking
        """
        ctx = self.diagram.CreateDefaultContext() if context is None else context
        ctx.SetTime(0.0)
        x0 = release_state(self.detector, self.cfg.release if release is None else release)
        self.plant.SetPositionsAndVelocities(self.plant.GetMyMutableContextFromRoot(ctx), x0)
        if eta is not None:
            self.ep.set_eta(self.ep.GetMyMutableContextFromRoot(ctx), float(eta))
        springs = self.cfg.simulation.release_springs if springs is None else springs
        if springs == "equilibrium":
            equilibrate_proof_masses(self, ctx)
        elif springs != "relaxed":
            raise ConfigError(f"springs: must be relaxed or equilibrium, got {springs!r}")
        return ctx

    def state(self, root_context) -> np.ndarray:
        """The plant state x = [q; v] in a Diagram context."""
        return np.array(self.plant.GetPositionsAndVelocities(self.plant_context(root_context)))

    def relative_blocks(self):
        """JointBlocks of A and B (relative to C)."""
        return [b for b in self.detector.joint_blocks() if b.detector == 0 and b.body in ("A", "B")]


def build_fall_diagram(cfg: Config, *, gravity_order: Optional[int] = None, include_capsule_gravity=None,
                       include_earth_gradient=None, proof_mass_joint: str = "rpy", lumps=None,
                       force_path: str = "lean", springs: Optional[str] = None, case_force=None) -> FallDiagram:
    """Assemble plant + MultipoleGravity + EpViolation + EarthGravityGradient + CapacitiveSensor into one Diagram.

    Options default to ``cfg.simulation`` (``gravity_order``, ``include_capsule_gravity``,
    ``include_earth_gradient``); ``proof_mass_joint``: the A–C/B–C joint type (``"rpy"``/``"quaternion"``);
    ``lumps``: capsule lumps to use instead of ``capsule_lumps(cfg.gravity.capsule)``; ``force_path``
    (:data:`FORCE_PATHS`): ``"lean"`` (default: the plant without bushings and one DetectorForces system giving
    the springs from the joint coordinates, capsule gravity, Earth's tidal field and the EP force as generalized
    forces, one Python call per derivative) or ``"reference"`` (Drake's bushings in the plant, MultipoleGravity,
    EpViolation and EarthGravityGradient through a spatial-force multiplexer); ``springs``: ``"joint"`` or
    ``"bushing"`` (default: the path's own; the lean path can keep Drake's bushings, e.g. to compare);
    ``case_force``: ``(t_s (n,), F_W (n, 3))``, an external force on the case C [N] in W at Co (lean path only:
    :func:`~eptest_drake.systems.case_force.add_case_force`, how a common-mode acceleration is injected).  The
    Diagram has no input ports; its output ports are :data:`OUTPUT_PORTS` (``gravity_per_order`` only with capsule
    gravity).
    Every LeafSystem is a TemplateSystem, so ``diagram.ToAutoDiffXd()`` works (linearisation).
    Raises :class:`~eptest_drake.config.ConfigError` naming a bad field (and ``ValueError`` naming the body if a
    gravity body's mass or CM disagreed with the plant's:
    :func:`~eptest_drake.systems.capsule_gravity.check_gravity_bodies`).

    The sensor's ω0² [1/s²] is ``sensor.accel_omega0_rad_s``² when set (> 0), else the inverse of the mean static
    compliance of the two readings, ω0² = 2 / (c_A + c_B) (:func:`static_compliance`, [s²]); the readout noise is
    drawn on ⌈duration · fs⌉ + 2 samples of the output grid.

    Source: the accelerometer's transfer function below resonance (paper "Numerical cases": the differential
    displacement "converted into acceleration through the accelerometer's transfer function"); the Diagram's
    forces as in the modules of its systems.
    Tested in: tests/test_systems_diagram.py::test_ports_and_sizes (1/ω0² against Drake's linearised
    response of the reading to an acceleration, at rest, far below resonance),
    tests/test_systems_diagram.py::test_whole_diagram_linearises_and_contains_the_gravity_gradients,
    tests/test_detector_forces.py::test_lean_and_reference_diagrams_fall_alike
    """
    sim = cfg.simulation
    icfg = instrument_config(cfg)          # cfg itself without noise; else its readout noise and damping
    nsamp = int(np.ceil(sim.duration_s * sim.sample_rate_hz)) + 2
    n = int(sim.gravity_order if gravity_order is None else gravity_order)
    use_grav = bool(sim.include_capsule_gravity if include_capsule_gravity is None else include_capsule_gravity)
    use_earth = bool(sim.include_earth_gradient if include_earth_gradient is None else include_earth_gradient)

    if force_path not in FORCE_PATHS:
        raise ValueError(f"force_path: must be one of {FORCE_PATHS}, got {force_path!r}")
    if case_force is not None and force_path != "lean":
        raise ValueError("case_force: only the lean force path applies a force on the case")
    springs = ("joint" if force_path == "lean" else "bushing") if springs is None else springs
    if force_path == "reference" and springs != "bushing":
        raise ValueError("force_path='reference' applies the springs with Drake's bushings (springs='bushing')")
    builder = DiagramBuilder()
    dp = build_detector_plant(icfg.detector, builder, proof_mass_joint=proof_mass_joint, springs=springs)
    plant = dp.plant
    bodies = dp.bodies
    idx = {k: bodies[k].index() for k in ("A", "B", "C")}

    gravity = capsule_src = None
    J = gravity_bodies(cfg, n)
    if use_grav:
        lumps = capsule_lumps(cfg.gravity.capsule) if lumps is None else lumps
        p0 = np.asarray(cfg.gravity.p_KB_K_m, float)
        fld = CapsuleField(lumps.p_KL_K, lumps.mass_kg, n + 1, extra_orders=sim.gravity_extra_orders,
                           lattice_m=sim.gravity_lattice_m, anchor_K=p0)
        motion = capsule_motion(cfg)
        pose = {"a_WK_W": sim.capsule_accel_W_m_s2}
        if not motion.at_rest:
            if motion.profile == "constant" and not motion.rotates:
                pose["v_WK_W"] = motion.v_WK0_W
            else:
                pose = {"pose_trajectory": capsule_pose_trajectory(motion)}
            fld.prefetch(detector_path(cfg, motion, max_step_m=0.25 * sim.gravity_lattice_m)[1])
        cg = add_capsule_gravity(builder, plant, [GravityBody(idx[k], k, J[k]) for k in ("A", "B", "C")], fld, n,
                                 X_WK=RigidTransform(-p0), connect=False, **pose)
        gravity, capsule_src = cg.gravity, cg.capsule_pose_source

    g_loc = local_gravity(sim.altitude_m)
    A = cfg.detector.A
    tidal = tidal_bodies(cfg, sim.altitude_m) if use_earth else None
    forces = earth = None
    if force_path == "lean":
        # one system, one Python call per derivative: springs (from the joint coordinates), capsule gravity
        # (MultipoleGravity's evaluator; MultipoleGravity itself then only feeds the per-order diagnostics),
        # Earth's tidal field and the EP force, as generalized forces
        # a capsule at rest in W (a constant source) is given as a fixed pose: no input to read per derivative
        fixed = None
        if isinstance(capsule_src, ConstantVectorSource):
            src_ctx = capsule_src.CreateDefaultContext()
            fixed = np.array(capsule_src.get_source_value(src_ctx).CopyToVector())
        forces = builder.AddSystem(DetectorForces(
            detector_forces_layout(dp), spring_laws(icfg.detector) if springs == "joint" else None,
            gravity.evaluator if gravity is not None else None, tidal,
            (A.mass_kg, A.p_BoBcm_B_m, float(sim.eta), g_loc, (0.0, 0.0, -1.0)), capsule_pose=fixed))
        forces.set_name("detector_forces")
        builder.Connect(plant.get_state_output_port(), forces.get_plant_state_input_port())
        if gravity is not None and fixed is None:
            builder.Connect(capsule_src.get_output_port(0), forces.get_capsule_pose_input_port())
        gen = forces.get_generalized_forces_output_port()
        if cfg.noise.active:
            gen = add_thermal_force(builder, dp, icfg, nsamp, sim.sample_rate_hz, icfg.sensor.noise_seed, gen)
        if case_force is not None:
            gen = add_case_force(builder, dp, case_force[0], case_force[1], gen)
        builder.Connect(gen, plant.get_applied_generalized_force_input_port())
        ep = forces
    else:
        sources = [] if gravity is None else [cg.spatial_forces_output_port]
        ep = builder.AddSystem(EpViolation(idx["A"], A.mass_kg, A.p_BoBcm_B_m, float(sim.eta), g_loc))
        ep.set_name("ep_violation")
        sources.append(ep.get_spatial_forces_output_port())
        if tidal is not None:
            eb = []
            for k in ("A", "B", "C"):
                rb = getattr(cfg.detector, k)
                S = second_moments_about_origin(rb.mass_kg, rb.p_BoBcm_B_m, np.diag(rb.inertia_kg_m2))
                eb.append((idx[k], rb.mass_kg, rb.p_BoBcm_B_m, S))
            earth = builder.AddSystem(EarthGravityGradient(tidal.Gamma, eb))
            earth.set_name("earth_gravity_gradient")
            builder.Connect(plant.get_body_poses_output_port(), earth.get_body_poses_input_port())
            sources.append(earth.get_spatial_forces_output_port())
        mux = builder.AddSystem(ExternallyAppliedSpatialForceMultiplexer(len(sources)))
        mux.set_name("force_multiplexer")
        for i, src in enumerate(sources):
            builder.Connect(src, mux.get_input_port(i))
        builder.Connect(mux.get_output_port(), plant.get_applied_spatial_force_input_port())
        if cfg.noise.active:
            builder.Connect(add_thermal_force(builder, dp, icfg, nsamp, sim.sample_rate_hz, icfg.sensor.noise_seed),
                            plant.get_applied_generalized_force_input_port())

    # sensor
    sc = icfg.sensor
    w0sq, electrodes, comp = accelerometer_omega0_sq(icfg)
    blocks = {b.body: b for b in dp.joint_blocks() if b.detector == 0}
    for k in ("A", "B"):
        j = dp.joints[k]
        if j.frame_on_parent().body().name() != "C" or j.frame_on_child().body().name() != k:
            raise RuntimeError(f"plant: joint {j.name()} does not join C to {k}")
    noise = readout_noise(nsamp, sim.sample_rate_hz, sc.white_noise_m_per_rthz, sc.flicker_corner_hz, sc.noise_seed)
    sensor = builder.AddSystem(CapacitiveSensor(
        [(blocks[k].kind, blocks[k].q_start) for k in ("A", "B")], [electrodes["A"], electrodes["B"]],
        sc.gap_m, sc.electrode_area_m2, w0sq, noise if sc.white_noise_m_per_rthz > 0 else None,
        sim.sample_rate_hz, num_states=plant.num_multibody_states()))
    sensor.set_name("capacitive_sensor")
    builder.Connect(plant.get_state_output_port(), sensor.get_plant_state_input_port())

    exported = [(sensor.get_gap_changes_output_port(), "gap_changes"),
                (sensor.get_capacitances_output_port(), "capacitances"),
                (sensor.get_bridge_output_port(), "bridge"),
                (sensor.get_measured_displacement_output_port(), "measured_displacement"),
                (sensor.get_differential_acceleration_output_port(), "differential_acceleration"),
                (plant.get_state_output_port(), "plant_state"),
                (plant.get_body_poses_output_port(), "body_poses")]
    if gravity is not None:
        exported.append((gravity.get_per_order_output_port(), "gravity_per_order"))
    indices = {name: builder.ExportOutput(port, name) for port, name in exported}
    diagram = builder.Build()
    diagram.set_name("free_fall")
    outputs = {name: diagram.get_output_port(i) for name, i in indices.items()}
    return FallDiagram(diagram=diagram, detector=dp, gravity=gravity, ep=ep, earth=earth, sensor=sensor,
                       capsule_source=capsule_src, outputs=outputs, g_local=g_loc, omega0_sq=w0sq,
                       static_compliance=comp, electrodes=electrodes, gravity_integrals=J, cfg=cfg,
                       body_indices=idx, forces=forces, force_path=force_path)
