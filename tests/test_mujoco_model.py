"""The MJCF model ``models/quad_load.xml`` and its MjSpec builder: each physical element alone."""

from __future__ import annotations

import math
from pathlib import Path

import mujoco
import numpy as np
import pytest

from sledmj.engines.mujoco import ModelIndex, PhysicsSettings, build_spec, compile_model, mjcf_path
from sledmj.model import LEGS, Model


def _forward(m: mujoco.MjModel, qpos: dict[str, float] | None = None, qvel: dict[str, float] | None = None) -> mujoco.MjData:
    d = mujoco.MjData(m)
    for name, v in (qpos or {}).items():
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
    for name, v in (qvel or {}).items():
        d.qvel[m.jnt_dofadr[m.joint(name).id]] = v
    mujoco.mj_forward(m, d)
    return d


def _dof(m: mujoco.MjModel, name: str) -> int:
    return int(m.jnt_dofadr[m.joint(name).id])


def _isolated_leg_model(l: float = 1.2, k_swing: float = 20.0, foot_mass: float = 3e-4, gravity=(0.0, 0.0, 0.0)):
    """The legs on a torso welded to the world, no ground contact."""
    model = Model.default(l=l, **{f"k_pre_{leg}": k_swing for leg in LEGS})
    # the MJCF's hard stop at rest length (the engine's default replaces it in swing by a stiff spring)
    spec = build_spec(model, PhysicsSettings(foot_mass=foot_mass, timestep=1e-4, leg_stop="limit"))
    for name in ("x", "z", "pitch"):  # weld the torso to the world
        spec.delete(spec.joint(name))
    spec.delete(spec.key("apex"))
    spec.option.gravity = list(gravity)
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    spec.actuator("load_friction").biasprm[0] = 0.0
    return model, spec.compile()


class TestStandaloneXML:
    def test_loads_with_table_one_values(self):
        m = mujoco.MjModel.from_xml_path(str(mjcf_path()))
        th = 0.1
        np.testing.assert_allclose(m.opt.gravity, [math.sin(th), 0, -math.cos(th)], atol=1e-7)
        assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
        torso = m.body("torso").id
        assert m.body_mass[torso] + 4 * m.body_mass[m.body("BL_foot").id] == pytest.approx(1.0, abs=1e-6)
        assert m.body_inertia[torso][1] == pytest.approx(1.1)
        assert m.body_mass[m.body("load").id] == pytest.approx(0.1)
        assert m.body_gravcomp[m.body("load").id] == 1.0
        assert m.body_pos[m.body("load").id][2] == pytest.approx(0.7)  # H_L
        for leg, x in zip(LEGS, (-0.5, 0.5, -0.5, 0.5)):
            assert m.body_pos[m.body(f"{leg}_leg").id][0] == pytest.approx(x)  # l_b = 0.5
            assert m.body_pos[m.body(f"{leg}_foot").id][2] == pytest.approx(-1.0)  # l = 1
            spring = m.joint(f"{leg}_spring").id
            assert m.jnt_stiffness[spring] == pytest.approx(10.0)  # k = 10, k_r = 1
            np.testing.assert_allclose(m.jnt_range[spring], [-0.8, 0.0])
            assert m.jnt_limited[spring]
            assert m.jnt_stiffness[m.joint(f"{leg}_swing").id] == pytest.approx(20.0 * 1e-4)  # K = k_swing m_f
        t = m.tendon("tugline").id
        assert m.tendon_stiffness[t] == pytest.approx(10.0)
        np.testing.assert_allclose(m.tendon_lengthspring[t], [0.0, 2.0])
        assert m.actuator_biasprm[0][0] == pytest.approx(-0.1 * math.cos(0.1), rel=1e-6)

    def test_only_feet_collide_and_only_with_the_ground(self):
        m = mujoco.MjModel.from_xml_path(str(mjcf_path()))
        ground = m.geom("ground").id
        feet = {m.geom(f"{leg}_foot").id for leg in LEGS}
        for a in range(m.ngeom):
            for b in range(a + 1, m.ngeom):
                can = (m.geom_contype[a] & m.geom_conaffinity[b]) or (m.geom_contype[b] & m.geom_conaffinity[a])
                expected = ground in (a, b) and bool({a, b} & feet)
                assert bool(can) == expected, (m.geom(a).name, m.geom(b).name)

    def test_builder_reproduces_the_xml_defaults(self):
        m_xml = mujoco.MjModel.from_xml_path(str(mjcf_path()))
        m_py = compile_model(Model.default(), PhysicsSettings())
        for field in ("body_mass", "body_pos", "jnt_stiffness", "jnt_range", "tendon_stiffness", "tendon_lengthspring",
                      "geom_solref", "geom_solimp", "geom_size", "jnt_solref"):
            np.testing.assert_allclose(getattr(m_py, field), getattr(m_xml, field), atol=1e-7, err_msg=field)
        np.testing.assert_allclose(m_py.opt.gravity, m_xml.opt.gravity, atol=1e-7)
        assert m_py.opt.timestep == m_xml.opt.timestep
        assert m_py.opt.iterations == m_xml.opt.iterations
        assert m_py.opt.disableflags == m_xml.opt.disableflags  # refsafe off: contacts at 1.25 steps
        np.testing.assert_allclose(m_py.actuator_biasprm, m_xml.actuator_biasprm, atol=1e-7)


class TestParametersFromModel:
    def test_every_parameter_reaches_the_mujoco_model(self):
        model = Model.default(k=12.0, k_r=1.5, J=1.4, l=1.1, l_b=0.45, M_L=0.3, k_t=7.0, l_t=2.5, mu=0.2,
                              theta_s=0.05, H_L=0.6, k_pre_FL=30.0)
        s = PhysicsSettings(foot_mass=2e-4, timestep=2.5e-4)
        m = compile_model(model, s)
        k_h, k_f = model.leg_stiffness()
        assert k_h == pytest.approx(2 * 12 / (1 + 1 / 1.5))
        np.testing.assert_allclose(m.opt.gravity, [math.sin(0.05), 0, -math.cos(0.05)])
        assert m.opt.timestep == 2.5e-4
        assert m.body_inertia[m.body("torso").id][1] == pytest.approx(1.4)
        assert m.body_pos[m.body("BL_leg").id][0] == pytest.approx(-0.45)
        assert m.body_pos[m.body("FR_leg").id][0] == pytest.approx(0.55)
        assert m.body_pos[m.body("FL_foot").id][2] == pytest.approx(-1.1)
        assert m.jnt_stiffness[m.joint("BR_spring").id] == pytest.approx(k_h)
        assert m.jnt_stiffness[m.joint("FR_spring").id] == pytest.approx(k_f)
        assert m.jnt_stiffness[m.joint("FL_swing").id] == pytest.approx(30.0 * 2e-4)
        assert m.body_mass[m.body("load").id] == pytest.approx(0.3)
        assert m.body_pos[m.body("load").id][2] == pytest.approx(0.6)
        assert m.tendon_stiffness[m.tendon("tugline").id] == pytest.approx(7.0)
        np.testing.assert_allclose(m.tendon_lengthspring[m.tendon("tugline").id], [0.0, 2.5])
        assert m.actuator_biasprm[0][0] == pytest.approx(-0.2 * math.cos(0.05))
        assert m.geom_solref[m.geom("BL_foot").id][0] == pytest.approx(s.contact_steps * 2.5e-4)  # in steps
        assert m.body_mass[m.body("BL_foot").id] == pytest.approx(2e-4)

    @pytest.mark.parametrize("bad", [dict(foot_mass=0.0), dict(timestep=-1e-3), dict(solver="magic"), dict(contact_steps=0.5)])
    def test_bad_settings_are_refused(self, bad):
        with pytest.raises(ValueError):
            PhysicsSettings(**bad)

    def test_a_contact_under_two_steps_switches_refsafe_off(self):
        """MuJoCo clamps a time constant to 2 steps unless refsafe is off: the default 1.25 steps at
        dt 1.6e-3 is the time constant 2e-3 itself, and 2 steps or more keep refsafe on."""
        refsafe = int(mujoco.mjtDisableBit.mjDSBL_REFSAFE)
        m = compile_model(Model.default())
        assert m.opt.disableflags & refsafe
        np.testing.assert_allclose(m.geom_solref[m.geom("BL_foot").id], [2e-3, 2.0], rtol=1e-12)
        m2 = compile_model(Model.default(), PhysicsSettings(timestep=1e-3, contact_steps=2.0))
        assert not m2.opt.disableflags & refsafe
        np.testing.assert_allclose(m2.geom_solref[m2.geom("BL_foot").id], [2e-3, 2.0], rtol=1e-12)


class TestTugline:
    def _model(self):
        model = Model.default(k_t=10.0, l_t=2.0, H_L=0.7)
        return model, compile_model(model)

    def test_no_force_when_slack(self):
        model, m = self._model()
        for d_target in (1.2, 1.9, 2.0):
            # torso at (0, 0.9), hitch at (x_L, 0.7): distance d
            x_l = -math.sqrt(d_target**2 - 0.2**2)
            d = _forward(m, {"z": 0.9, "x_load": x_l})
            assert d.ten_length[0] == pytest.approx(d_target, abs=1e-9)
            assert d.qfrc_spring[_dof(m, "x_load")] == pytest.approx(0.0, abs=1e-12)
            assert d.qfrc_spring[_dof(m, "x")] == pytest.approx(0.0, abs=1e-12)

    def test_spring_force_when_taut(self):
        model, m = self._model()
        for d_target in (2.05, 2.5):
            x_l = -math.sqrt(d_target**2 - 0.2**2)
            d = _forward(m, {"z": 0.9, "x_load": x_l})
            tension = 10.0 * (d_target - 2.0)
            cos_phi, sin_phi = -x_l / d_target, 0.2 / d_target
            # pulls the load forward and the torso back and down, along the line
            assert d.qfrc_spring[_dof(m, "x_load")] == pytest.approx(tension * cos_phi, rel=1e-8)
            assert d.qfrc_spring[_dof(m, "x")] == pytest.approx(-tension * cos_phi, rel=1e-8)
            assert d.qfrc_spring[_dof(m, "z")] == pytest.approx(-tension * sin_phi, rel=1e-8)


class TestLoadFriction:
    @pytest.mark.parametrize("velocity", [2.0, 0.0, -1.0])
    def test_constant_force_against_plus_x(self, velocity):
        """The authors' law: mu cos(theta_s) always against +x, also at rest or backwards; no slope pull."""
        model = Model.default(mu=0.2, theta_s=0.1, M_L=0.25)
        m = compile_model(model)
        d = _forward(m, {"z": 0.9, "x_load": -1.0}, {"x_load": velocity})  # tugline slack
        assert d.qacc[_dof(m, "x_load")] == pytest.approx(-0.2 * math.cos(0.1) / 0.25, rel=1e-9)

    def test_scaled_friction_option(self):
        from sledmj.model import ModelOptions

        model = Model(Model.default(mu=0.2, M_L=0.25).params, ModelOptions(friction="scaled"))
        m = compile_model(model)
        d = _forward(m, {"z": 0.9, "x_load": -1.0})
        assert d.qacc[_dof(m, "x_load")] == pytest.approx(-0.2 * math.cos(0.1), rel=1e-9)  # mu M_L cos / M_L


class TestSwingFrequency:
    @pytest.mark.parametrize("l, k_swing", [(1.0, 20.0), (1.2, 35.0)])
    def test_omega_squared_is_k_swing_over_l_squared(self, l, k_swing):
        """K = k_swing * m_foot on the hinge makes the swinging foot's omega^2 = k_swing / l^2."""
        _, m = _isolated_leg_model(l=l, k_swing=k_swing)
        d = mujoco.MjData(m)
        q = m.jnt_qposadr[m.joint("BL_swing").id]
        d.qpos[q] = 0.02
        angles, times = [], []
        for _ in range(int(4.0 / m.opt.timestep)):
            mujoco.mj_step(m, d)
            angles.append(d.qpos[q])
            times.append(d.time)
        a = np.array(angles)
        up = np.flatnonzero((a[:-1] < 0) & (a[1:] >= 0))
        period = np.mean(np.diff(np.array(times)[up]))
        omega2 = (2 * math.pi / period) ** 2
        assert omega2 == pytest.approx(k_swing / l**2, rel=2e-3)


class TestLegStop:
    """A force on the foot along the leg (torso immovable, no gravity)."""

    def _settle(self, force_z: float) -> float:
        _, m = _isolated_leg_model()
        m.dof_damping[m.jnt_dofadr[m.joint("BL_spring").id]] = 0.2  # settle the spring's oscillation
        m.jnt_stiffness[m.joint("BL_swing").id] = 1e3  # keep the leg vertical
        d = mujoco.MjData(m)
        d.xfrc_applied[m.body("BL_foot").id, 2] = force_z
        mujoco.mj_step(m, d, nstep=20000)
        return float(d.qpos[m.jnt_qposadr[m.joint("BL_spring").id]])

    def test_leg_cannot_extend_beyond_rest_length(self):
        """Pulled away from the hip by 0.02 (~100 x a swinging foot's centrifugal load), the slide stays at the stop."""
        assert 0.0 <= self._settle(-0.02) < 1e-6

    def test_leg_compresses_on_its_spring(self):
        """Pushed toward the hip, the foot settles where the leg spring balances it: q = -F / k."""
        assert self._settle(1.5) == pytest.approx(-1.5 / 10.0, rel=1e-4)


class TestStateMapping:
    def test_round_trip(self):
        m = compile_model(Model.default())
        idx = ModelIndex(m)
        rng = np.random.default_rng(0)
        v = rng.normal(size=16)
        qpos, qvel = idx.from_state(v)
        np.testing.assert_allclose(idx.to_state(qpos, qvel), v)
        np.testing.assert_allclose(qpos[idx.q_spring], 0.0)  # legs at rest length
        np.testing.assert_allclose(qvel[idx.v_spring], 0.0)


class TestFindingTheMJCF:
    """``models/quad_load.xml`` is found from the source tree, and from a non-editable install."""

    def test_source_tree_copy_is_the_canonical_file(self, monkeypatch):
        from sledmj.engines.mujoco import spec

        monkeypatch.delenv(spec.MJCF_ENV, raising=False)
        root = Path(spec.__file__).resolve().parents[3]
        assert mjcf_path() == root / "models" / "quad_load.xml"

    def _installed_layout(self, tmp_path: Path, with_xml: bool = True) -> Path:
        """A ``--prefix`` install: <prefix>/lib/python3.X/site-packages/sledmj/... and <prefix>/share/..."""
        from sledmj.engines.mujoco import spec

        module = tmp_path / "lib" / "python3.11" / "site-packages" / "sledmj" / "engines" / "mujoco" / "spec.py"
        module.parent.mkdir(parents=True)
        module.write_text("")
        if with_xml:
            xml = tmp_path / spec.INSTALLED_MJCF
            xml.parent.mkdir(parents=True)
            xml.write_text(Path(mjcf_path()).read_text())
        return module

    def test_an_installed_copy_is_found(self, tmp_path, monkeypatch):
        from sledmj.engines.mujoco import spec

        monkeypatch.delenv(spec.MJCF_ENV, raising=False)
        module = self._installed_layout(tmp_path)
        monkeypatch.setattr(spec, "mjcf_candidates", lambda f=module, _c=spec.mjcf_candidates: _c(f))
        found = spec.mjcf_path()
        assert found == tmp_path / "share" / "sledmj" / "models" / "quad_load.xml"
        assert mujoco.MjModel.from_xml_path(str(found)).nq == compile_model(Model.default()).nq

    def test_environment_variable_comes_first(self, tmp_path, monkeypatch):
        from sledmj.engines.mujoco import spec

        other = tmp_path / "mine.xml"
        other.write_text(Path(mjcf_path()).read_text())
        monkeypatch.setenv(spec.MJCF_ENV, str(other))
        assert spec.mjcf_path() == other

    def test_missing_file_names_every_place_looked(self, tmp_path, monkeypatch):
        from sledmj.engines.mujoco import spec
        from sledmj.errors import SledmjError

        monkeypatch.delenv(spec.MJCF_ENV, raising=False)
        module = self._installed_layout(tmp_path, with_xml=False)
        monkeypatch.setattr(spec, "mjcf_candidates", lambda f=module, _c=spec.mjcf_candidates: _c(f))
        monkeypatch.setattr("sysconfig.get_path", lambda *a, **k: str(tmp_path / "nowhere"))
        with pytest.raises(spec.MjcfNotFoundError) as err:
            spec.mjcf_path()
        assert isinstance(err.value, SledmjError) and isinstance(err.value, FileNotFoundError)
        msg = str(err.value)
        assert str(tmp_path / "share" / "sledmj" / "models" / "quad_load.xml") in msg and spec.MJCF_ENV in msg

    def test_pyproject_installs_the_file_where_it_is_looked_for(self):
        """The wheel's data-files put models/quad_load.xml at <prefix>/share/sledmj/models/."""
        import tomllib

        from sledmj.engines.mujoco import spec

        root = Path(spec.__file__).resolve().parents[3]
        cfg = tomllib.loads((root / "pyproject.toml").read_text())
        data_files = cfg["tool"]["setuptools"]["data-files"]
        assert data_files[str(spec.INSTALLED_MJCF.parent)] == ["models/quad_load.xml"]
        assert (root / "models" / "quad_load.xml").is_file()
