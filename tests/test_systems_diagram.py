"""The free-fall Diagram: assembly, release state, equilibrium release, linearisation (AutoDiff through every
LeafSystem) against finite differences and against the gravity gradients it must contain."""

import dataclasses

import numpy as np
import pytest

from eptest_drake.config import ConfigError, default_config, load_config, validate
from eptest_drake.systems.diagram import (
    OUTPUT_PORTS,
    build_fall_diagram,
    ellipsoid_integrals,
    equilibrate_proof_masses,
    gravity_bodies,
)


@pytest.fixture(scope="module")
def fd():
    return build_fall_diagram(default_config())


def test_ports_and_sizes(fd):
    names = set(fd.outputs)
    assert names == set(OUTPUT_PORTS)
    assert fd.outputs["gap_changes"].size() == 3 and fd.outputs["capacitances"].size() == 4
    assert fd.outputs["gravity_per_order"].size() == 3 * 5 * 6
    assert fd.diagram.num_input_ports() == 0
    # ω0² against an independent computation: Drake's linearised response of the reading to an acceleration
    # of A along Cy, at rest and far below resonance, is the static compliance 1/ω0²
    from eptest_drake.analysis.simulate import accelerometer_response

    H = accelerometer_response(default_config(), 1e-3, spinning=False)["y"]
    assert 1.0 / fd.omega0_sq == pytest.approx(H.real, rel=1e-4)


def test_release_state_package_cm_at_rest_at_origin(fd):
    ctx = fd.release_context(springs="relaxed")
    plant, pc = fd.plant, fd.plant_context(ctx)
    assert np.abs(plant.CalcCenterOfMassPositionInWorld(pc)).max() < 1e-20
    assert np.abs(plant.CalcCenterOfMassTranslationalVelocityInWorld(pc)).max() < 1e-20
    w = plant.GetVelocities(pc)[:3]
    assert np.allclose(w, [2 * np.pi * 0.3, 1e-2, 0.0], rtol=1e-15)
    assert np.all(np.asarray(fd.outputs["gap_changes"].Eval(ctx)) == 0)   # springs unstretched


def test_ellipsoid_integrals_against_the_textbook_ellipsoid():
    """C's gravity body is the uniform solid ellipsoid with C's mass, CM and principal inertia: its semi-axes
    solve the textbook I_x = m (b² + c²)/5 (and cyclic), and about its centre ∫x² dm = m a²/5,
    ∫x⁴ dm = 3 m a⁴/35, ∫x²y² dm = m a² b²/35, odd moments zero; placed at the CM offset."""
    m, c, I = 3.0, np.array([1e-4, -2e-4, 3e-4]), np.array([0.05, 0.07, 0.09])
    J = ellipsoid_integrals(m, c, I, 4)
    # semi-axes from the textbook inertia of an ellipsoid: [[0,1,1],[1,0,1],[1,1,0]] (a², b², c²) = 5 I / m
    a2 = np.linalg.solve(np.ones((3, 3)) - np.eye(3), 5.0 * I / m)
    Jc = J.translated(-c)
    assert J.mass == pytest.approx(m, rel=1e-14)
    np.testing.assert_allclose(J.com, c, rtol=1e-13)
    np.testing.assert_allclose(Jc.inertia_tensor, np.diag(I), rtol=1e-13, atol=1e-16)
    e = np.eye(3, dtype=int)
    for i in range(3):
        assert Jc.J[tuple(2 * e[i])] == pytest.approx(m * a2[i] / 5, rel=1e-13)
        assert Jc.J[tuple(4 * e[i])] == pytest.approx(3 * m * a2[i] ** 2 / 35, rel=1e-13)
        j = (i + 1) % 3
        assert Jc.J[tuple(2 * e[i] + 2 * e[j])] == pytest.approx(m * a2[i] * a2[j] / 35, rel=1e-13)
    odd = np.add.outer(np.add.outer(np.arange(5), np.arange(5)), np.arange(5)) % 2 == 1
    assert np.abs(Jc.J[odd]).max() < 1e-12 * m * np.sqrt(a2.max()) ** 3
    with pytest.raises(ConfigError, match="no ellipsoid"):
        ellipsoid_integrals(m, c, [0.05, 0.07, 0.2], 4)              # violates the triangle inequality


def test_gravity_bodies_have_the_plant_bodies_mass_and_cm():
    """Orders 0 and 1 of every gravity body are the configuration's mass and CM offset (what the plant holds)."""
    cfg = default_config()
    J = gravity_bodies(cfg, 4)
    for n in "ABC":
        rb = getattr(cfg.detector, n)
        assert J[n].order == 4 and J[n].mass == pytest.approx(rb.mass_kg, rel=1e-15)
        np.testing.assert_allclose(J[n].com, rb.p_BoBcm_B_m, rtol=1e-12, atol=1e-20)


def test_bad_simulation_config_names_the_field_at_load_time():
    """The Diagram's settings are validated with the rest of the configuration, when it is loaded."""
    with pytest.raises(ConfigError, match="simulation.release_springs"):
        load_config(text="simulation: {release_springs: loose}")
    with pytest.raises(ConfigError, match="simulation.simulator.integration_scheme"):
        load_config(text="simulation: {simulator: {integration_scheme: rk9}}")
    with pytest.raises(ConfigError, match="simulation.simulator.use_error_control"):
        load_config(text="simulation: {simulator: {integration_scheme: explicit_euler, use_error_control: true}}")
    with pytest.raises(ConfigError, match="simulation.gravity_lattice_m"):
        load_config(text="simulation: {gravity_lattice_m: 0.0}")
    cfg = default_config()
    bad = dataclasses.replace(cfg, simulation=dataclasses.replace(cfg.simulation, gravity_extra_orders=-1))
    with pytest.raises(ConfigError, match="simulation.gravity_extra_orders"):
        validate(bad)


def test_equilibrium_release_zero_relative_acceleration_and_closed_form_rocking(fd):
    ctx = fd.release_context(springs="relaxed")
    info = equilibrate_proof_masses(fd, ctx)
    assert info["residual_accel"] < 1e-12          # Drake's rounding floor of the relative accelerations ~3e-13
    assert info["residual_jerk"] < 1e-9
    x = fd.state(ctx)
    # the proof masses must turn with the precessing package: torque I_A ω̇ about Cz at release, with
    # ω̇_z = ω_x ω_y (I_x − I_t)/I_t (Euler, axisymmetric package); it bends the suspension by I_A ω̇_z/κ_z,
    # κ_z = kθ_z + Σ k_y x_i² (the springs at x = ±0.05 m resist a yaw)
    cfg = fd.cfg
    pk = dict(I_x=1.29, I_t=1.80)
    wdot = 2 * np.pi * 0.3 * 1e-2 * (pk["I_x"] - pk["I_t"]) / pk["I_t"]
    s = cfg.detector.suspension_A
    kz = s.torsion_stiffness_Nm_per_rad[2] + sum(s.spring_stiffness_N_per_m[1] * p[0] ** 2
                                                 for p in s.attachment_points_m)
    yaw_A = x[7 + 2]
    assert abs(yaw_A) == pytest.approx(0.17 * abs(wdot) / kz, rel=0.02)


def test_whole_diagram_linearises_and_contains_the_gravity_gradients():
    """Drake's AutoDiff Jacobian of the full Diagram (every LeafSystem converted) agrees with central finite
    differences, and its block ∂v̇_C/∂p_WC is the tidal tensor plus the capsule's force gradient on C over m_C:
    shifting the detector by δp changes the force on each body by (∂F_i/∂p) δp, and at that instant (springs
    unchanged) C's acceleration by (∂F_C/∂p) δp / m_C.  ∂F_C/∂p comes from the standalone engine, every order,
    by central differences (for the big case C its orders 2-4 change it by several per cent over m_C Γ)."""
    from pydrake.systems.framework import InputPortSelection, OutputPortSelection
    from pydrake.systems.primitives import FirstOrderTaylorApproximation

    from eptest_drake.capsule import capsule_lumps
    from eptest_drake.model.multipole import potential_derivatives, wrench_by_order
    from eptest_drake.systems.earth_gradient import tidal_tensor

    cfg = default_config()
    for earth in (True, False):
        fd = build_fall_diagram(cfg, include_earth_gradient=earth)
        ctx = fd.release_context(springs="relaxed", eta=1e-10)
        lin = FirstOrderTaylorApproximation(fd.diagram, ctx, InputPortSelection.kNoInput,
                                            OutputPortSelection.kNoOutput)
        A = np.array(lin.A())
        x0 = fd.state(ctx)
        pc = fd.plant.GetMyMutableContextFromRoot(ctx)
        J = np.zeros_like(A)
        for i in range(x0.size):
            h = 1e-6 * max(1.0, abs(x0[i]))
            xp, xm = x0.copy(), x0.copy()
            xp[i] += h
            xm[i] -= h
            fd.plant.SetPositionsAndVelocities(pc, xp)
            fp = fd.diagram.EvalTimeDerivatives(ctx).CopyToVector()
            fd.plant.SetPositionsAndVelocities(pc, xm)
            fm = fd.diagram.EvalTimeDerivatives(ctx).CopyToVector()
            J[:, i] = (fp - fm) / (2 * h)
        assert np.abs(A - J).max() < 1e-9 * np.abs(A).max()
        nq = fd.plant.num_positions()
        block = A[nq + 3:nq + 6, 4:7]                    # ∂(v̇_WCo)/∂(p_WCo)
        lumps = capsule_lumps(cfg.gravity.capsule)
        p0 = np.asarray(cfg.gravity.p_KB_K_m, float)

        def F_C(p):
            return wrench_by_order(potential_derivatives(lumps.p_KL_K, lumps.mass_kg, p, 5),
                                   fd.gravity_integrals["C"].truncated(4).J, 4)[0].sum(0)

        Gk = np.stack([(F_C(p0 + 1e-4 * e) - F_C(p0 - 1e-4 * e)) / 2e-4 for e in np.eye(3)], axis=1)
        Gk /= cfg.detector.C.mass_kg
        GE = tidal_tensor(cfg.simulation.altitude_m) if earth else np.zeros((3, 3))
        assert np.abs(block - (Gk + GE)).max() < 1e-6 * np.abs(Gk + GE).max(), earth


def _pydrake_system_block(doc: str) -> dict:
    """The YAML of the ``.. pydrake_system::`` block of a docstring (Drake's port documentation format)."""
    import textwrap

    import yaml

    lines = doc.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip() == ".. pydrake_system::")
    body, indent = [], None
    for ln in lines[start + 1:]:
        if not ln.strip():
            if body:
                break
            continue
        lead = len(ln) - len(ln.lstrip())
        indent = lead if indent is None else indent
        if lead < indent:
            break
        body.append(ln)
    return yaml.safe_load(textwrap.dedent("\n".join(body)))


def test_every_system_documents_its_ports_and_has_accessors(fd):
    """Each LeafSystem's ``.. pydrake_system::`` block names exactly its declared ports, in order, and each port
    has its ``get_<name>_input_port()``/``get_<name>_output_port()`` accessor returning that port."""
    from eptest_drake.systems import CapsulePoseSource

    ref = build_fall_diagram(default_config(), force_path="reference")
    systems = [fd.gravity, fd.forces, fd.sensor, ref.ep, ref.earth, CapsulePoseSource(np.eye(3), np.zeros(3))]
    for s in systems:
        block = _pydrake_system_block(type(s).__doc__)
        assert block["name"] + "_" in type(s).__name__, block["name"]
        ins = [s.get_input_port(i).get_name() for i in range(s.num_input_ports())]
        outs = [s.get_output_port(i).get_name() for i in range(s.num_output_ports())]
        assert block.get("input_ports", []) == ins, block["name"]
        assert block.get("output_ports", []) == outs, block["name"]
        for i, name in enumerate(ins):
            assert getattr(s, f"get_{name}_input_port")().get_index() == i, (block["name"], name)
        for i, name in enumerate(outs):
            assert getattr(s, f"get_{name}_output_port")().get_index() == i, (block["name"], name)
